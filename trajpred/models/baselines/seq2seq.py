"""LSTM encoder-decoder baseline (Table 1, row Seq2Seq).

Each agent's own history only: no interaction between agents.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from trajpred.contract import TrajectoryModel, check_current_state
from trajpred.models.arguments import require_positive_int, require_positive
from trajpred.models.graph_encoder import NodeFeatureScaler, relative_history
from trajpred.contract import Prediction

#: Velocity unit (m/s) of the decoder's input and output: highway speeds
#: (~30 m/s) map to ~3, deviations from the last velocity to O(1).
VELOCITY_SCALE: float = 10.0


class Seq2Seq(TrajectoryModel):
    r"""LSTM encoder-decoder over each agent's own history, point predictor.

    The Seq2Seq baseline of MTP-GO (Westny et al., "MTP-GO: Graph-Based
    Probabilistic Multi-Agent Trajectory Prediction with Neural ODEs", IEEE
    T-IV 2023), after Park et al. ("Sequence-to-Sequence Prediction of Vehicle
    Trajectory via LSTM Encoder-Decoder Architecture", IV 2018): an LSTM encodes
    the embedded observed features of one agent, a second LSTM, started from the
    encoder's state, rolls out the future one step at a time, fed its own
    previous output (never the ground truth).

    Adapted to this data:

    - inputs are the scaled contract features (``NodeFeatureScaler``: heading as
      cos/sin, static class/size appended) with positions relative to the
      agent's last observed position ``p_0 = x[:, -1, :2]``; a late-entering
      agent's encoder state is held (not updated) at its masked steps, so it
      starts exactly at its first observed step;
    - the decoder outputs the velocity of each step as a deviation from the last
      observed velocity ``v_0``: :math:`v_k = v_0 + s\,o_k`,
      :math:`p_k = p_0 + \Delta t \sum_{j \le k} v_j` (``s`` = 10 m/s), so an
      untrained model starts near constant velocity and all targets are O(1).

    Args:
        pred_len: future steps ``T``.
        dt: step length (s).
        node_features: node features per observed step (9).
        static_features: static features per agent (8).
        hidden: LSTM width (MTP-GO's RNN hidden size, 64).
        embedding: width of the input embedding (64).
        feature_scale: per-feature divisors of the node features (``None``: the
            graph encoder's defaults).
        read_heading: ``False``: the heading feature is left out of the inputs
            (see :class:`~trajpred.models.graph_encoder.NodeFeatureScaler`).

    Shapes (A = batch.num_nodes):
        forward(batch) -> Prediction with ``mean`` [A, T, 2], ``cov`` None.
    """

    def __init__(
        self,
        *,
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        hidden: int = 64,
        embedding: int = 64,
        feature_scale: Sequence[float] | None = None,
        read_heading: bool = True,
    ) -> None:
        super().__init__()
        require_positive_int(pred_len=pred_len, hidden=hidden, embedding=embedding)
        require_positive(dt=dt)
        self.pred_len, self.dt = int(pred_len), float(dt)
        self.scaler = NodeFeatureScaler(
            in_features=node_features, static_features=static_features, feature_scale=feature_scale,
            read_heading=read_heading,
        )
        self.enc_embed = nn.Sequential(nn.Linear(self.scaler.out_features, embedding), nn.ReLU())
        self.encoder = nn.LSTMCell(embedding, hidden)
        self.dec_embed = nn.Sequential(nn.Linear(2, embedding), nn.ReLU())
        self.decoder = nn.LSTMCell(embedding, hidden)
        self.head = nn.Linear(hidden, 2)
        # start at constant velocity: the decoder only has to learn deviations
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def encode(self, x: Tensor, obs_mask: Tensor, static: Tensor) -> tuple[Tensor, Tensor]:
        """Final encoder state ``(h, c)``, each [A, hidden]."""
        feats = self.enc_embed(self.scaler(relative_history(x, obs_mask), obs_mask, static))
        n = x.shape[0]
        h = feats.new_zeros(n, self.encoder.hidden_size)
        c = torch.zeros_like(h)
        for t in range(x.shape[1]):
            h_new, c_new = self.encoder(feats[:, t], (h, c))
            present = obs_mask[:, t, None]
            h, c = torch.where(present, h_new, h), torch.where(present, c_new, c)
        return h, c

    def forward(self, batch) -> Prediction:
        x, obs_mask = batch.x, batch.obs_mask
        check_current_state(obs_mask)
        h, c = self.encode(x, obs_mask, batch.static)
        v0 = x[:, -1, 2:4] / VELOCITY_SCALE
        v = v0
        velocities = []
        for _ in range(self.pred_len):
            h, c = self.decoder(self.dec_embed(v), (h, c))
            v = v0 + self.head(h)
            velocities.append(v)
        vel = torch.stack(velocities, dim=1) * VELOCITY_SCALE  # [A, T, 2] m/s
        mean = x[:, -1, None, :2] + self.dt * vel.cumsum(dim=1)
        return Prediction(mean=mean)
