"""Control evolution (paper eq. 14, Fig. 3) and process noise for the EKF.

``u_{t+1} = A3 u_t + B3 g(s_t, u_t)`` with learned constant ``A3`` [d_u, d_u]
(initialised to the identity: controls persist unless ``g`` changes them — the
paper's "control variables should exhibit minimal variation") and ``B3``
(small random init, so the rollout starts near constant control).

* :class:`GraphControlDecoder`: ``g = [GNN(s_t) || MLP(s_t)] * MLP(u_t)``; the
  GNN runs on the LAST OBSERVED graph (future graphs are unknown at prediction
  time, and using the true future presence would leak ground truth), with node
  and edge features computed from the current *estimated* states.
* :class:`NoGraphControlDecoder`: ``g = MLP(s_t) * MLP(u_t)``.

Both also map ``u_t`` to the process noise ``Q_t = L L^T + q_floor I`` [A, 4, 4]
(``L`` lower triangular with softplus diagonal), positive definite by
construction.

State features (why relative): the sample frame's origin is arbitrary (highD:
the target's first position), so the per-agent MLP sees the displacement since
the last observation ``(p_t - p_ref) / pos_scale`` and the velocity
``v_t / vel_scale``; the GNN's edges carry the neighbour's relative position
and velocity and the distance weight ``exp(-(d/bw)^2)``.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import GATv2Conv

from trajpred.contract import STATE_DIM
from trajpred.errors import ConfigError
from trajpred.geometry import rotate
from trajpred.models.arguments import require_non_negative, require_positive_int
from trajpred.models.dense_gat import DenseBlocks, gatv2_dense
from trajpred.models.softplus import inv_softplus



def _to_frame(v: Tensor, frame: Tensor) -> Tensor:
    """``R^T v``: 2-vectors [..., 2] into the frames ``(cos, sin)`` [..., 2] (broadcast)."""
    return rotate(v, frame[..., 0], -frame[..., 1])


def _mlp(d_in: int, hidden: int, d_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, hidden), nn.SiLU(), nn.Linear(hidden, d_out))


class _ControlDecoder(nn.Module, ABC):
    """A3, B3, process noise and state scaling shared by both decoders."""

    def __init__(
        self,
        *,
        control_dim: int,
        g_dim: int,
        pos_scale: float,
        vel_scale: float,
        b3_init_scale: float,
        noise_init_std: float,
        q_floor: float,
        stable: bool = False,
        context_dim: int = 0,
    ) -> None:
        super().__init__()
        self.stable = bool(stable)
        require_non_negative(context_dim=context_dim)  # set by the model: model.context_dim
        self.context_dim = int(context_dim)
        if q_floor <= 0 or noise_init_std <= 0:
            raise ConfigError(f"decoder: q_floor ({q_floor}) and noise_init_std ({noise_init_std}) must be > 0")
        self.control_dim = control_dim
        self.pos_scale = float(pos_scale)
        self.vel_scale = float(vel_scale)
        self.q_floor = float(q_floor)
        self.A3 = nn.Parameter(torch.eye(control_dim))
        self.B3 = nn.Parameter(torch.randn(control_dim, g_dim) * (b3_init_scale / math.sqrt(g_dim)))
        # Process noise head: u -> the 10 entries of a lower-triangular 4x4 L.
        rows, cols = torch.tril_indices(STATE_DIM, STATE_DIM)
        self.register_buffer("_is_diag", rows == cols, persistent=False)
        # L's entries placed by a 0/1 matmul rather than an index_put: exactly the same values (one 1 per
        # column), 13x faster for the rollout's 35k matrices at once, and so is its backward.
        place = torch.zeros(rows.numel(), STATE_DIM * STATE_DIM)
        place[torch.arange(rows.numel()), rows * STATE_DIM + cols] = 1.0
        self.register_buffer("_tril_place", place, persistent=False)
        self.noise = nn.Linear(control_dim, rows.numel())
        with torch.no_grad():
            # start near L = noise_init_std * I: small weights, softplus^-1 bias on the diagonal
            self.noise.weight.mul_(0.01)
            self.noise.bias.zero_()
            s = torch.tensor(noise_init_std)
            self.noise.bias[rows == cols] = inv_softplus(s)

    def state_features(self, s: Tensor, s_ref: Tensor, frame: Tensor | None = None) -> Tensor:
        """``[(p - p_ref)/pos_scale, v/vel_scale]``, both turned into each agent's own frame when ``frame``
        (its ``(cos, sin)`` [A, 2]) is given. Shapes: s, s_ref [A, 4] -> [A, 4]."""
        dp, v = s[:, :2] - s_ref[:, :2], s[:, 2:]
        if frame is not None:
            dp, v = _to_frame(dp, frame), _to_frame(v, frame)
        return torch.cat([dp / self.pos_scale, v / self.vel_scale], dim=-1)

    def process_noise(self, u: Tensor) -> Tensor:
        """Process noise ``Q_t = L L^T + q_floor I`` from the control. Shapes: u [A, d_u] -> [A, 4, 4]."""
        raw = self.noise(u)
        vals = torch.where(self._is_diag, F.softplus(raw), raw)
        L = (vals @ self._tril_place).view(u.shape[0], STATE_DIM, STATE_DIM)
        eye = torch.eye(STATE_DIM, dtype=u.dtype, device=u.device)
        return L @ L.transpose(-1, -2) + self.q_floor * eye

    def control_features(self, u: Tensor, context: Tensor | None) -> Tensor:
        """What ``MLP(u_t)`` reads: ``u_t``, or ``[u_t || c]`` with a context. Shapes: u [A, d_u], c [A, d_c]."""
        if (context is None) != (self.context_dim == 0):
            raise ValueError(f"decoder built with context_dim={self.context_dim} got context "
                             f"{None if context is None else tuple(context.shape)}")
        return u if context is None else torch.cat([u, context], dim=-1)

    @abstractmethod
    def g(self, s: Tensor, u: Tensor, s_ref: Tensor, edge_index: Tensor,
          blocks: DenseBlocks | None = None, context: Tensor | None = None,
          frame: Tensor | None = None) -> Tensor:
        """The control-evolution input ``g(s_t, u_t)`` [A, g_dim] of eq. 14."""

    def forward(self, s: Tensor, u: Tensor, *, s_ref: Tensor, edge_index: Tensor,
                blocks: DenseBlocks | None = None, a3: Tensor | None = None,
                context: Tensor | None = None, frame: Tensor | None = None) -> Tensor:
        """One control step, eq. 14.

        Args:
            s: current estimated states ``(px, py, vx, vy)`` [A, 4].
            u: current controls [A, d_u].
            s_ref: states at the last observed step [A, 4] (reference for the
                displacement features).
            edge_index: the last observed graph [2, E] (ignored without GNN).
            blocks: the samples' dense layout, given when ``edge_index`` is
                their complete graphs (the graph decoder then attends on
                dense blocks, the same function); None: the edge list.
            a3: :meth:`transition`'s value, when the caller steps many times
                with the same weights (with ``stable`` it is a spectral
                norm, an SVD); None: computed here.
            context: the encoder's per-agent context ``c`` [A, context_dim],
                constant over the rollout, read by ``MLP(u_t)`` beside
                ``u_t``; required exactly when built with ``context_dim > 0``.
            frame: each agent's heading frame ``(cos, sin)`` [A, 2]
                (:class:`~trajpred.models.agent_frame.AgentFrame`): the node
                features are then the agent's own displacement and velocity in
                its frame, and an edge's offsets are turned into its target's
                frame, so ``g`` is invariant to turning the scene. None: the
                sample frame.

        Returns:
            ``u_{t+1}`` [A, d_u].
        """
        g = self.g(s, u, s_ref, edge_index, blocks, context, frame)
        if self.stable:
            g = torch.tanh(g)
        a3 = self.transition() if a3 is None else a3
        return u @ a3.T + g @ self.B3.T

    def transition(self) -> Tensor:
        """``A3`` [d_u, d_u]; with ``stable``, ``W / max(1, ||W||_2)``: spectral norm, hence radius, <= 1."""
        if not self.stable:
            return self.A3
        return self.A3 / torch.clamp(torch.linalg.matrix_norm(self.A3, ord=2), min=1.0)

    def matrices(self) -> dict[str, Tensor]:
        """The learned constant matrices of eq. 14 (for interpretability export)."""
        return {"A3": self.transition(), "B3": self.B3}


class NoGraphControlDecoder(_ControlDecoder):
    """Control evolution without graph information: ``g = MLP(s_t) * MLP(u_t)`` (eq. 14).

    Args:
        control_dim: ``d_u``.
        hidden: width of the MLPs and of ``g``.
        pos_scale: divisor of the displacement since the last observation (m).
        vel_scale: divisor of the velocity (m/s).
        b3_init_scale: std of ``B3``'s init times ``sqrt(g_dim)``.
        noise_init_std: initial per-step process-noise std (diagonal of ``L``).
        q_floor: added to ``Q``'s diagonal (m^2, (m/s)^2): keeps ``Q`` well
            conditioned, hence ``P`` SPD.
        stable: bound the rollout by construction: ``A3`` is used as
            ``W / max(1, ||W||_2)`` (spectral radius <= 1 whatever the
            weights) and ``g`` passes ``tanh``, so ``|u_t|`` grows at most
            linearly in ``t``. ``False``: the paper's free ``A3`` and ``g``
            (a trained one reached rho(A3) = 1.05 and diverged past ~55 steps).
        context_dim: width of the encoder's constant per-agent context ``c``
            that ``MLP(u_t)`` reads beside ``u_t`` (``MLP([u_t || c])``), so
            the rollout keeps a memory of the history that ``u_t`` need not
            carry; 0: the paper's ``MLP(u_t)``. Set by the model
            (``model.context_dim``).

    Shapes:
        s: [A, 4]; u: [A, d_u]; returns u_next [A, d_u]; process_noise -> [A, 4, 4].
    """

    def __init__(
        self,
        *,
        control_dim: int,
        hidden: int = 32,
        pos_scale: float = 50.0,
        vel_scale: float = 10.0,
        b3_init_scale: float = 0.1,
        noise_init_std: float = 0.1,
        q_floor: float = 1e-4,
        stable: bool = False,
        context_dim: int = 0,
    ) -> None:
        require_positive_int(group="decoder", hidden=hidden)
        super().__init__(
            stable=stable,
            context_dim=context_dim,
            control_dim=control_dim,
            g_dim=hidden,
            pos_scale=pos_scale,
            vel_scale=vel_scale,
            b3_init_scale=b3_init_scale,
            noise_init_std=noise_init_std,
            q_floor=q_floor,
        )
        self.mlp_s = _mlp(STATE_DIM, hidden, hidden)
        self.mlp_u = _mlp(control_dim + context_dim, hidden, hidden)

    def g(self, s: Tensor, u: Tensor, s_ref: Tensor, edge_index: Tensor,
          blocks: DenseBlocks | None = None, context: Tensor | None = None,
          frame: Tensor | None = None) -> Tensor:
        return self.mlp_s(self.state_features(s, s_ref, frame)) * self.mlp_u(self.control_features(u, context))


class GraphControlDecoder(_ControlDecoder):
    """Control evolution with graph information: ``g = [GNN(s_t) || MLP(s_t)] * MLP(u_t)`` (eq. 14).

    The GNN is a GATv2 layer over the last observed graph plus explicit self
    loops, applied to the current estimated states. Node features: see
    :meth:`state_features`; edge features (source j -> target i):
    ``((p_j - p_i)/pos_scale, (v_j - v_i)/vel_scale, exp(-(|p_j - p_i|/bw)^2))``
    from the estimated states (self loop: ``(0, 0, 0, 0, 1)``), ``bw``
    learnable, initially ``edge_bandwidth``.

    Args:
        control_dim: ``d_u``.
        hidden: width of the MLPs and of the GNN output; ``g`` has ``2*hidden``.
        heads: GATv2 heads (``hidden`` must be divisible by it).
        edge_bandwidth: initial bandwidth of the distance weight (m).
        pos_scale, vel_scale, b3_init_scale, noise_init_std, q_floor, stable, context_dim:
            as in :class:`NoGraphControlDecoder`.
        dense_attention: where the model passes dense blocks (complete
            graphs, little padding), attend on them
            (:func:`~trajpred.models.dense_gat.gatv2_dense`, the same function,
            fewer gathers and scatters); ``False``: always the PyG edge list.

    Shapes:
        s: [A, 4]; u: [A, d_u]; edge_index: [2, E]; returns u_next [A, d_u].
    """

    def __init__(
        self,
        *,
        control_dim: int,
        hidden: int = 32,
        heads: int = 4,
        edge_bandwidth: float = 20.0,
        pos_scale: float = 50.0,
        vel_scale: float = 10.0,
        b3_init_scale: float = 0.1,
        noise_init_std: float = 0.1,
        q_floor: float = 1e-4,
        stable: bool = False,
        dense_attention: bool = True,
        context_dim: int = 0,
    ) -> None:
        require_positive_int(group="decoder", hidden=hidden, heads=heads)
        if hidden % heads:
            raise ConfigError(f"decoder: hidden={hidden} must be divisible by heads={heads}")
        super().__init__(
            stable=stable,
            context_dim=context_dim,
            control_dim=control_dim,
            g_dim=2 * hidden,
            pos_scale=pos_scale,
            vel_scale=vel_scale,
            b3_init_scale=b3_init_scale,
            noise_init_std=noise_init_std,
            q_floor=q_floor,
        )
        bw = torch.tensor(float(edge_bandwidth))
        self.raw_bandwidth = nn.Parameter(inv_softplus(bw))
        # Self loops are added explicitly with their exact edge feature.
        self.gnn = GATv2Conv(STATE_DIM, hidden // heads, heads=heads, edge_dim=5, add_self_loops=False, residual=True)
        self.dense_attention = bool(dense_attention)
        self.mlp_s = _mlp(STATE_DIM, hidden, hidden)
        self.mlp_u = _mlp(control_dim + context_dim, hidden, 2 * hidden)

    @property
    def bandwidth(self) -> Tensor:
        return F.softplus(self.raw_bandwidth)

    def _distance_weight(self, dp: Tensor) -> Tensor:
        """``exp(-(|dp| / bw)^2)`` [..., 1] of position offsets ``dp`` [..., 2]."""
        return torch.exp(-(dp.pow(2).sum(-1, keepdim=True) / self.bandwidth**2))

    def _edge_features(self, dp: Tensor, dv: Tensor) -> Tensor:
        """``(dp / pos_scale, dv / vel_scale, exp(-(|dp| / bw)^2))`` [..., 5] of source-minus-target offsets."""
        return torch.cat([dp / self.pos_scale, dv / self.vel_scale, self._distance_weight(dp)], dim=-1)

    def _dense_edge_terms(self, sd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``gnn.lin_edge`` of :meth:`_edge_features` on every pair of the dense blocks, as
        ``q_j - q_i + w_ij e`` (:func:`~trajpred.models.dense_gat.gatv2_dense`'s ``edge_terms``).

        The features are linear in the offsets ``s_j - s_i`` except the distance weight, so the
        offsets' part is a difference of per-node projections ``q``: no ``[S, n, n, 5]`` features and
        no matmul over the pairs (it was the decoder's costliest backward). Same function.
        Shapes: sd [S, n, 4] -> q [S, n, heads * out_channels], w [S, n (target i), n (source j)],
        e [heads * out_channels].
        """
        W = self.gnn.lin_edge.weight  # [H C, 5]; GATv2Conv's lin_edge has no bias
        scale = sd.new_tensor([1 / self.pos_scale] * 2 + [1 / self.vel_scale] * 2)
        q = sd @ (W[:, :4] * scale).T
        dp = sd[..., :2].unsqueeze(1) - sd[..., :2].unsqueeze(2)  # [S, i, j, 2] = p_j - p_i
        return q, self._distance_weight(dp).squeeze(-1), W[:, 4]

    def g(self, s: Tensor, u: Tensor, s_ref: Tensor, edge_index: Tensor,
          blocks: DenseBlocks | None = None, context: Tensor | None = None,
          frame: Tensor | None = None) -> Tensor:
        feat = self.state_features(s, s_ref, frame)
        gate = self.mlp_u(self.control_features(u, context))
        if blocks is not None and self.dense_attention:
            sd, valid = blocks.to_dense(s), blocks.valid
            if frame is None:
                h = gatv2_dense(self.gnn, blocks.to_dense(feat), None, valid, edge_terms=self._dense_edge_terms(sd))
            else:  # offsets turned into each target's frame: no longer a difference of per-node projections
                fd = blocks.to_dense(frame).unsqueeze(2)  # [S, i, 1, 2]
                dp = _to_frame(sd[..., :2].unsqueeze(1) - sd[..., :2].unsqueeze(2), fd)  # [S, i, j, 2]
                dv = _to_frame(sd[..., 2:].unsqueeze(1) - sd[..., 2:].unsqueeze(2), fd)
                h = gatv2_dense(self.gnn, blocks.to_dense(feat), self._edge_features(dp, dv), valid)
            return torch.cat([F.silu(blocks.to_nodes(h)), self.mlp_s(feat)], dim=-1) * gate
        n = s.shape[0]
        loops = torch.arange(n, device=s.device).expand(2, n)
        ei = torch.cat([edge_index, loops], dim=1)
        src, dst = ei
        dp, dv = s[src, :2] - s[dst, :2], s[src, 2:] - s[dst, 2:]
        if frame is not None:
            dp, dv = _to_frame(dp, frame[dst]), _to_frame(dv, frame[dst])
        edge_feat = self._edge_features(dp, dv)
        h_graph = F.silu(self.gnn(feat, ei, edge_feat))
        return torch.cat([h_graph, self.mlp_s(feat)], dim=-1) * gate
