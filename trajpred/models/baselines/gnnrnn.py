"""GNN-RNN: GRU dynamics encoder, graph-attention interaction encoder, LSTM decoder (Table 1, row GNN-RNN)."""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import GATConv

from trajpred.errors import ConfigError
from trajpred.models.arguments import require_positive_int, require_positive
from trajpred.models.baselines.cslstm import lstm_constant_input
from trajpred.models.baselines.kinematic import constant_velocity
from trajpred.models.graph_encoder import DEFAULT_FEATURE_SCALE, NodeFeatureScaler
from trajpred.contract import Prediction, TrajectoryModel


class GNNRNN(TrajectoryModel):
    r"""Two-channel encoder-decoder: per-agent GRU + graph attention, LSTM decoder; a point predictor.

    From *Graph and Recurrent Neural Network-based Vehicle Trajectory
    Prediction For Highway Driving* (Mo, Xing & Lv, IEEE ITSC 2021; the seed
    paper's GNN-RNN, also MTP-GO's). Dynamics channel: each agent's history
    passes an input embedding, a GRU and a dynamics embedding,
    :math:`e_i = \mathrm{lrelu}(W_d\,\mathrm{lrelu}(\mathrm{GRU}(\mathrm{lrelu}(W_{in} s_{i,1:T}))))`.
    Interaction channel: two multi-head GAT layers (heads concatenated, no
    activation between them, as in the authors' code) over the directed graph of
    agents at the last observed step, then a linear layer:
    :math:`g_i = \mathrm{lrelu}(W_g\,\mathrm{GAT}_2(\mathrm{GAT}_1(e)))_i`. The
    decoder, a two-layer LSTM, gets :math:`[e_i, g_i]` at every future step and
    a linear layer maps its state to the position. Trained on the squared error;
    no covariance (ANLL/FNLL are blank in the paper). Defaults are the authors'
    code (input embedding 16, GRU 32, dynamics embedding 32, 3 heads, decoder
    64, leaky ReLU slope 0.1).

    Adapted to this data:

    - Every node is predicted (the paper's multi-target variant): each agent
      attends over all agents of its sample present at the last observed step
      (edges with ``edge_time == T_obs - 1``, plus GATConv's self loop), not only
      the target's neighbours; agents of different samples share no edge.
    - Inputs: every node feature of the sample contract per observed step
      (position, velocity, acceleration, heading, the two context features)
      and the static class/size features, scaled by
      :class:`~trajpred.models.graph_encoder.NodeFeatureScaler` (positions by
      ``pos_scale``, velocities by ``vel_scale``), as every learned model here
      gets them; the paper feeds positions only (in feet, in a frame centred
      on the target). The sample frame is shared by all agents of a sample
      (target-centred on the highway, scene-centred on the roundabout), so the
      GRU encodings carry where each agent is and the GAT can relate them, as
      in the paper. Masked (not yet observed) steps leave the GRU state
      untouched.
    - Outputs are velocity residuals (times ``vel_scale``), integrated and
      added to the constant-velocity extrapolation of the agent's last
      observed state (the paper regresses positions directly; here, as for
      every learned baseline, an untrained model starts near CV, and
      integrated residuals trained clearly faster than position offsets).

    Args:
        pred_len: future steps ``T``.
        dt: step length (s); kept for the common constructor, the network is
            discrete-time.
        node_features: node features per observed step (at least x, y, vx, vy).
        static_features: static features per agent (class one-hot, width, length).
        input_embedding: input embedding width (paper code: 16).
        encoder_hidden: GRU width (paper code: 32).
        dyn_embedding: dynamics embedding width, also the GAT input and output
            width per head (paper code: 32, = ``encoder_size``).
        heads: GAT heads, concatenated (paper code: 3).
        decoder_hidden: LSTM decoder width (paper code: 64).
        decoder_layers: LSTM decoder layers (paper code: 2).
        pos_scale: metres per unit of the input positions.
        vel_scale: m/s per unit of the input velocities and of the output velocity residuals.

    Shapes (A = batch.num_nodes):
        forward(batch) -> Prediction with ``mean`` [A, T, 2] in the sample
        frame and ``cov`` None.
    """

    def __init__(
        self,
        *,
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        input_embedding: int = 16,
        encoder_hidden: int = 32,
        dyn_embedding: int = 32,
        heads: int = 3,
        decoder_hidden: int = 64,
        decoder_layers: int = 2,
        pos_scale: float = 50.0,
        vel_scale: float = 10.0,
    ) -> None:
        super().__init__()
        require_positive_int(
            pred_len=pred_len,
            input_embedding=input_embedding,
            encoder_hidden=encoder_hidden,
            dyn_embedding=dyn_embedding,
            heads=heads,
            decoder_hidden=decoder_hidden,
            decoder_layers=decoder_layers,
        )
        require_positive(dt=dt, pos_scale=pos_scale, vel_scale=vel_scale)
        if node_features < 4:
            raise ConfigError(f"model.node_features={node_features}: GNN-RNN needs x, y, vx, vy")
        self.pred_len, self.dt = int(pred_len), float(dt)
        self.pos_scale, self.vel_scale = float(pos_scale), float(vel_scale)

        # Every node feature of the contract (and the static ones), as the other models here get.
        self.scaler = NodeFeatureScaler(
            in_features=node_features,
            static_features=static_features,
            feature_scale=(pos_scale, pos_scale, vel_scale, vel_scale, *DEFAULT_FEATURE_SCALE[4:node_features]),
        )
        self.ip_emb = nn.Linear(self.scaler.out_features, input_embedding)
        self.encoder = nn.GRUCell(input_embedding, encoder_hidden)
        self.dyn_emb = nn.Linear(encoder_hidden, dyn_embedding)
        self.gat1 = GATConv(dyn_embedding, dyn_embedding, heads=heads, concat=True)
        self.gat2 = GATConv(heads * dyn_embedding, dyn_embedding, heads=heads, concat=True)
        self.nbrs_fc = nn.Linear(heads * dyn_embedding, dyn_embedding)
        # layer 1 sees the same encoding at every step (cheap constant-input loop), the rest its outputs
        self.decoder_in = nn.LSTMCell(2 * dyn_embedding, decoder_hidden)
        self.decoder_rest = (
            nn.LSTM(decoder_hidden, decoder_hidden, num_layers=decoder_layers - 1, batch_first=True)
            if decoder_layers > 1
            else None
        )
        self.op = nn.Linear(decoder_hidden, 2)

    def encode(self, x: Tensor, obs_mask: Tensor, static: Tensor) -> Tensor:
        """Dynamics channel ``e`` at the last observed step, ``[A, dyn_embedding]``."""
        feats = self.scaler(x, obs_mask, static)
        mask = obs_mask.unsqueeze(-1)
        # where, not multiply: a NaN at a masked step must not reach the gradients
        emb = F.leaky_relu(self.ip_emb(torch.where(mask, feats, 0.0)), 0.1)
        h = x.new_zeros(x.shape[0], self.encoder.hidden_size)
        for t in range(x.shape[1]):
            # agents that enter late keep the zero state until their first observed step
            h = torch.where(mask[:, t], self.encoder(emb[:, t], h), h)
        return F.leaky_relu(self.dyn_emb(F.leaky_relu(h, 0.1)), 0.1)

    def interact(self, enc: Tensor, edge_index: Tensor) -> Tensor:
        """Interaction channel ``g`` over the graph ``edge_index`` (src -> dst), ``[A, dyn_embedding]``."""
        g = self.gat2(self.gat1(enc, edge_index), edge_index)
        return F.leaky_relu(self.nbrs_fc(g), 0.1)

    def forward(self, batch) -> Prediction:
        """Predict all nodes of a PyG ``Batch``/``Data`` following the sample contract."""
        x = batch.x
        enc = self.encode(x, batch.obs_mask, batch.static)
        last_edges = batch.edge_index[:, batch.edge_time == x.shape[1] - 1]
        z = torch.cat([enc, self.interact(enc, last_edges)], dim=-1)
        h = lstm_constant_input(self.decoder_in, z, self.pred_len)
        if self.decoder_rest is not None:
            h, _ = self.decoder_rest(h)
        # Integrated velocity residuals: offsets that grow smoothly with the horizon from a bounded LSTM output.
        residual = self.dt * (self.op(h) * self.vel_scale).cumsum(dim=1)
        mean = constant_velocity(x, pred_len=self.pred_len, dt=self.dt) + residual
        return Prediction(mean=mean)
