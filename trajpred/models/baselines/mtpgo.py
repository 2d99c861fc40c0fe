"""MTP-GO: GRU-GNN encoder-decoder, neural-ODE motion model, EKF, Gaussian mixture (Table 1, row MTP-GO)."""
from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from trajpred.contract import TrajectoryModel, check_current_state
from trajpred.models.arguments import require_dropout, require_positive_int, require_positive
from trajpred.models.baselines.mtpgo_cells import GRUGNNCell, SecondOrderNeuralODE
from trajpred.models.ekf import covariance_rollout, position_covariance
from trajpred.models.graph_encoder import NodeFeatureScaler
from trajpred.contract import Prediction


class MTPGO(TrajectoryModel):
    r"""MTP-GO (Westny, Oskarsson, Olofsson, Frisk, "MTP-GO: Graph-Based
    Probabilistic Multi-Agent Trajectory Prediction with Neural ODEs", IEEE
    T-IV 2023; reference code github.com/westny/mtp-go).

    * **Encoder**: a :class:`~trajpred.models.baselines.mtpgo_cells.GRUGNNCell`
      run over the observed steps, each on that step's presence graph (edges
      with ``edge_time == t``), edge weight ``exp(-(d/b)^2)`` with a learnable
      bandwidth ``b`` (initially 20 m). The mode probabilities are a softmax of
      a linear map of the last hidden state.
    * **Decoder**: a second GRU-GNN cell (unweighted edges, as the original),
      initialised with the last encoder state, with temporal attention over
      the encoder states. At each future step it outputs, per mode, the input
      ``u`` of the motion model and the 2x2 process noise ``q`` (``sigma_x,
      sigma_y, rho``).
    * **Motion model**: the second-order neural ODE ``p' = v, v' = f(v, u)``,
      one RK4 step per future step
      (:class:`~trajpred.models.baselines.mtpgo_cells.SecondOrderNeuralODE`).
    * **EKF**: ``P_{k+1} = F_k P_k F_k^T + G q_k G^T``, ``P_0 = p0 I``, ``F_k`` the
      exact Jacobian of the RK4 step, for every mode.

    Training is MTP-GO's schedule without extra code: the output has
    ``mode_mean``/``mode_prob``/``mode_cov``, so
    :func:`~trajpred.models.losses.prediction_loss` applies the winner-takes-all
    loss during ``system.warmup_epochs``, then the per-step mixture NLL (plus
    ``system.mode_point_weight`` x the winner's ADE, as every learned row here
    trains on ADE beside its NLL). The metrics score the most probable mode.

    Adapted to this data / framework:

    * The decoder's graph is the LAST OBSERVED graph (``edge_time == T_obs-1``)
      for every future step. The original used the true future presence graph
      (which agents exist at each future step), which leaks ground truth.
    * No teacher forcing (the original fed ground-truth states to the decoder
      in early epochs); the model never reads ``y``/``fut_mask``.
    * Temporal attention is content-based (scaled dot product of a query from
      the decoder input and hidden state against the encoder states), not the
      original's linear map to a fixed number of positions, so one model serves
      any ``T_obs``; not-yet-observed steps are masked out of it.
    * Late entries: the encoder state of an agent is held (not updated) at
      steps where it is unobserved, and unobserved steps carry no edges.
    * Inputs: the contract's 9 features and static features through the
      shared fixed :class:`~trajpred.models.graph_encoder.NodeFeatureScaler`,
      plus the displacement from the agent's last observed position / ``pos_scale``.
      The roll-out is in displacements from the last observed position, and
      the decoder is fed the (detached, as in the original) per-mode states
      as displacement / ``pos_scale`` and velocity / ``vel_scale``. The roll-out
      itself is not detached between steps (the original detached it, so a
      step's position error could train only that step's input, through a
      ``dt^2``-small term): gradients flow through the whole integration.
    * The graph layers' attention and neighbour messages are ``hidden`` wide,
      lifted to the three gates by a linear map (the original: ``3 hidden``
      wide, three times the per-edge work; see
      :class:`~trajpred.models.baselines.mtpgo_cells.GRUGNNCell`).
    * Process noise enters as white acceleration over the step, ``G = [dt^2/2 I;
      dt I]``; the original's ``G = [0; dt I]`` leaves the first step's position
      variance at ``p0`` = 1e-5 m^2, which makes the NLL of noisy data blow up
      at step 1. The 2x2 ``q`` uses separate heads for ``sigma_x``/``sigma_y``
      (the original reused the first head for both).
    * The EKF Jacobian is that of the RK4 step actually taken (the original
      linearised a forward-Euler step).
    * The last layer of ``f`` starts at ``ode_init_gain`` x its default init, so
      an untrained model rolls out (nearly) constant velocity, as the other
      learned rows start (at the default init ``f`` of a 37 m/s vehicle's
      velocity put an untrained model's 5 s mean about 16 m off constant
      velocity, a handicap on 8-epoch schedules that no other row had).

    Args:
        pred_len: future steps ``T``.
        dt: step length (s), 0.2 at 5 Hz.
        node_features: node features per observed step (9).
        static_features: static features per agent (8).
        hidden: GRU hidden size (paper / reference code: 64).
        n_modes: mixture components (paper: 8).
        n_gnn_layers: graph layers per GRU transform (reference code: 1).
        heads: attention heads of each graph layer (reference code: 1).
        ode_hidden: width of the neural ODE's MLPs (reference code: 16).
        ode_layers: hidden layers of those MLPs (reference code: 1).
        u_limit: bound of the motion-model inputs (reference code: 10).
        ode_init_gain: scale of the ODE MLPs' last layer at init (1: the
            reference code's default init).
        edge_bandwidth: initial bandwidth ``b`` of the encoder's edge weights (m, 20).
        dropout: dropout of the mixture head, decoder embedding and output
            generator (reference code: 0.1).
        p0: initial state covariance scale (reference code: 1e-5).
        pos_scale: displacement divisor (m).
        vel_scale: velocity divisor (m/s).
        feature_scale: per-feature divisors of the node features (see
            :class:`~trajpred.models.graph_encoder.NodeFeatureScaler`; None: its defaults).

    Shapes (A = batch.num_nodes, K = n_modes, T = pred_len):
        forward(batch) -> Prediction with ``mode_mean`` [A, K, T, 2],
        ``mode_cov`` [A, K, T, 2, 2], ``mode_prob`` [A, K], ``mean``/``cov``
        of the most probable mode, and extras ``u`` [A, K, T, 2] (the clamped
        motion-model inputs) and ``state`` [A, K, T, 4] (sample frame).
    """

    def __init__(
        self,
        *,
        pred_len: int,
        dt: float,
        node_features: int = 9,
        static_features: int = 8,
        hidden: int = 64,
        n_modes: int = 8,
        n_gnn_layers: int = 1,
        heads: int = 1,
        ode_hidden: int = 16,
        ode_layers: int = 1,
        u_limit: float = 10.0,
        ode_init_gain: float = 0.01,
        edge_bandwidth: float = 20.0,
        dropout: float = 0.1,
        p0: float = 1e-5,
        pos_scale: float = 50.0,
        vel_scale: float = 10.0,
        feature_scale: Sequence[float] | None = None,
    ) -> None:
        super().__init__()
        require_positive_int(pred_len=pred_len, hidden=hidden, n_modes=n_modes, n_gnn_layers=n_gnn_layers, heads=heads)
        require_positive(dt=dt, edge_bandwidth=edge_bandwidth, p0=p0, pos_scale=pos_scale, vel_scale=vel_scale,
                         ode_init_gain=ode_init_gain)
        require_dropout(dropout=dropout)
        self.pred_len, self.dt, self.n_modes, self.hidden = int(pred_len), float(dt), int(n_modes), int(hidden)
        self.p0, self.pos_scale, self.vel_scale = float(p0), float(pos_scale), float(vel_scale)

        self.scaler = NodeFeatureScaler(
            in_features=node_features, static_features=static_features, feature_scale=feature_scale
        )
        gnn = dict(n_layers=n_gnn_layers, heads=heads)
        self.encoder_cell = GRUGNNCell(self.scaler.out_features + 2, hidden, edge_bandwidth=edge_bandwidth, **gnn)
        self.init_hidden = nn.Parameter(torch.empty(hidden).uniform_(-1e-2, 1e-2))
        self.mixture = nn.Linear(hidden, n_modes)
        self.dropout = nn.Dropout(dropout)

        self.embedding = nn.Linear(4 * n_modes, hidden)
        self.attn_query = nn.Linear(2 * hidden, hidden)
        self.attn_key = nn.Linear(hidden, hidden)
        self.attn_combine = nn.Linear(2 * hidden, hidden)
        self.decoder_cell = GRUGNNCell(hidden, hidden, **gnn)
        self.generator = nn.Linear(hidden, 4 * hidden)
        self.sigma_x = nn.Linear(hidden, n_modes)
        self.sigma_y = nn.Linear(hidden, n_modes)
        self.rho = nn.Linear(hidden, n_modes)
        self.controller = nn.Linear(hidden, 2 * n_modes)
        self.motion = SecondOrderNeuralODE(hidden=ode_hidden, n_layers=ode_layers, vel_scale=vel_scale, u_limit=u_limit,
                                           out_gain=ode_init_gain)

        g = torch.zeros(4, 2)
        g[0, 0] = g[1, 1] = 0.5 * self.dt**2
        g[2, 0] = g[3, 1] = self.dt
        self.register_buffer("noise_gain", g, persistent=False)

    def encode(self, batch) -> tuple[Tensor, Tensor, Tensor]:
        """Encoder states ``[A, T_obs + 1, H]`` (index 0: the initial state), their
        validity ``[A, T_obs + 1]`` and the mode logits ``[A, K]``."""
        x, obs_mask = batch.x, batch.obs_mask
        n_agents, n_steps = obs_mask.shape
        valid = obs_mask.unsqueeze(-1)
        # Zero the masked steps before any arithmetic: garbage there must not reach the graph (or NaN * 0).
        x = torch.where(valid, x, torch.zeros((), dtype=x.dtype, device=x.device))
        disp = torch.where(valid, (x[..., :2] - x[:, -1:, :2]) / self.pos_scale, 0.0)
        feats = torch.cat([self.scaler(x, obs_mask, batch.static), disp], dim=-1)  # [A, T, F]

        # G^x does not depend on h: all steps in one call on the flattened (step, node) graph, id t * A + n.
        flat = feats.transpose(0, 1).reshape(n_steps * n_agents, -1)
        ei_all = batch.edge_index + batch.edge_time.unsqueeze(0) * n_agents
        dist_all = batch.edge_attr.reshape(-1, 1)
        gx = self.encoder_cell.input_gates(flat, ei_all, dist_all).reshape(n_steps, n_agents, -1)

        h = self.init_hidden.expand(n_agents, -1)
        states = [h]
        for t in range(n_steps):
            at_t = batch.edge_time == t
            h_new = self.encoder_cell.step(gx[t], h, batch.edge_index[:, at_t], dist_all[at_t])
            h = torch.where(obs_mask[:, t, None], h_new, h)
            states.append(h)
        enc = torch.stack(states, dim=1)
        enc_valid = torch.cat([obs_mask.new_ones(n_agents, 1), obs_mask], dim=1)
        logits = self.mixture(self.dropout(F.elu(h)))
        return enc, enc_valid, logits

    def process_noise(self, o: Tensor) -> Tensor:
        """State process noise ``G q G^T`` [A, K, 4, 4] from the generator chunks ``o`` (3 x [A, H])."""
        sx = F.softplus(self.sigma_x(o[0]))
        sy = F.softplus(self.sigma_y(o[1]))
        rho = F.softsign(self.rho(o[2]))
        cxy = sx * sy * rho
        q = torch.stack([torch.stack([sx * sx, cxy], -1), torch.stack([cxy, sy * sy], -1)], -2)  # [A, K, 2, 2]
        return self.noise_gain @ q @ self.noise_gain.T

    def forward(self, batch) -> Prediction:
        """Predict all nodes of a PyG ``Batch``/``Data`` following the sample contract."""
        x, obs_mask = batch.x, batch.obs_mask
        check_current_state(obs_mask)
        n_agents, n_steps = obs_mask.shape
        k = self.n_modes
        enc, enc_valid, logits = self.encode(batch)
        keys = self.attn_key(enc)  # [A, T_obs + 1, H]
        neg = torch.finfo(enc.dtype).min
        # Decoder graph: the last observed one, from the observed edges only (never y / fut_mask).
        last_edges = batch.edge_index[:, batch.edge_time == n_steps - 1]

        # Roll-out in displacement from the last observed position, modes folded into the batch: [A * K, 4].
        p_last = x[:, -1, :2]
        s = torch.cat([torch.zeros_like(p_last), x[:, -1, 2:4]], dim=-1).repeat_interleave(k, dim=0)
        h = enc[:, -1]
        scale = s.new_tensor([self.pos_scale, self.pos_scale, self.vel_scale, self.vel_scale])
        states, jacobians, noises, inputs = [], [], [], []
        for _ in range(self.pred_len):
            feed = (s.detach() / scale).reshape(n_agents, 4 * k)
            emb = self.dropout(self.embedding(feed))
            query = self.attn_query(torch.cat([emb, h], dim=-1))
            score = torch.einsum("ath,ah->at", keys, query) / math.sqrt(self.hidden)
            attn = torch.softmax(score.masked_fill(~enc_valid, neg), dim=1)
            context = torch.einsum("at,ath->ah", attn, enc)
            dec_in = F.leaky_relu(self.attn_combine(torch.cat([emb, context], dim=-1)), 0.2)
            h = self.decoder_cell(dec_in, last_edges, h)
            o = self.dropout(F.elu(self.generator(F.elu(h)))).chunk(4, dim=-1)
            Q = self.process_noise(o).reshape(n_agents * k, 4, 4)
            u = self.motion.clamp_input(self.controller(o[3])).reshape(n_agents * k, 2)
            s_next, F_k = self.motion.step_and_jacobian(s, u, self.dt)
            states.append(s_next)
            jacobians.append(F_k)
            noises.append(Q)
            inputs.append(u)
            s = s_next
        state = torch.stack(states, dim=1).reshape(n_agents, k, self.pred_len, 4)
        state = torch.cat([state[..., :2] + p_last[:, None, None], state[..., 2:]], dim=-1)
        # the covariance never feeds back into the mean: its recursion runs after the mean's, all steps at once
        P_all = covariance_rollout(torch.stack(jacobians, dim=1), torch.stack(noises, dim=1), p0=self.p0)
        P_all = P_all.reshape(n_agents, k, self.pred_len, 4, 4)
        pred = Prediction.from_modes(state[..., :2], torch.softmax(logits, dim=-1), position_covariance(P_all))
        pred.extras = {"u": torch.stack(inputs, dim=1).reshape(n_agents, k, self.pred_len, 2), "state": state}
        return pred
