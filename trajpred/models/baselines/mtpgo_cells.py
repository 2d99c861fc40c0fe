"""Building blocks of MTP-GO (Westny et al., IEEE T-IV 2023): GRU-GNN cell and neural-ODE motion model.

* :class:`NeighbourAttention`: MTP-GO's "natt" graph layer, a linear map of
  the node itself plus GATv2 attention over its neighbours (no self loop),
  optionally with the Gaussian edge weight ``exp(-(d / b)^2)`` (learnable
  bandwidth ``b``) as the attention's edge feature.
* :class:`GRUGNNCell`: a GRU cell whose input and hidden transforms are
  graph networks, so every gate mixes the agent's neighbours in.
* :class:`SecondOrderNeuralODE`: MTP-GO's second-order neural-ODE motion model
  ``d/dt (p, v) = (v, f(v, u))`` integrated with RK4, with the exact Jacobian of
  the RK4 step (analytic, so it also works under ``torch.inference_mode``).
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import GATv2Conv

from trajpred.errors import ConfigError


class NeighbourAttention(nn.Module):
    r"""``h'_v = W x_v + L sum_{u in N(v)} alpha_vu W' x_u`` (GATv2 attention, no self loop).

    Args:
        in_channels, out_channels: widths.
        heads: attention heads (averaged, not concatenated, as in MTP-GO).
        bias: bias of the root linear map.
        edge_bandwidth: initial bandwidth ``b`` (m) of the edge weight
            ``exp(-(d / b)^2)`` fed to the attention; ``None``: no edge feature.
        message_channels: width of the attention and of the neighbour
            messages, lifted to ``out_channels`` by the linear ``L``; ``None``:
            ``out_channels`` (no ``L``). The per-edge work scales with it.

    Shapes:
        x: [N, in]; edge_index: [2, E]; dist: [E, 1] (m) or None -> [N, out].
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        *,
        heads: int = 1,
        bias: bool = True,
        edge_bandwidth: float | None = None,
        message_channels: int | None = None,
    ) -> None:
        super().__init__()
        msg = out_channels if message_channels is None else message_channels
        self.root = nn.Linear(in_channels, out_channels, bias=bias)
        self.gat = GATv2Conv(
            in_channels,
            msg,
            heads=heads,
            concat=False,
            add_self_loops=False,  # the node itself enters through ``root`` only
            bias=False,
            edge_dim=None if edge_bandwidth is None else 1,
        )
        self.lift = None if msg == out_channels else nn.Linear(msg, out_channels, bias=False)
        self.log_bandwidth = (
            None if edge_bandwidth is None else nn.Parameter(torch.tensor([math.log(float(edge_bandwidth))]))
        )

    @property
    def bandwidth(self) -> Tensor | None:
        """Edge-weight bandwidth ``b`` (m), or None without edge features."""
        return None if self.log_bandwidth is None else self.log_bandwidth.exp()

    def forward(self, x: Tensor, edge_index: Tensor, dist: Tensor | None = None) -> Tensor:
        if self.log_bandwidth is None:
            m = self.gat(x, edge_index)
        else:
            w = torch.exp(-((dist.reshape(-1, 1) / self.bandwidth) ** 2)).to(x.dtype)
            m = self.gat(x, edge_index, w)
        return self.root(x) + (m if self.lift is None else self.lift(m))


class GraphStack(nn.Module):
    """``n_layers`` :class:`NeighbourAttention` layers with ELU between (MTP-GO's sequential GNN).

    One layer maps ``in -> out`` without bias; more layers go ``in -> hidden ->
    ... -> out``, biased except the last (the GRU cell adds its own bias).
    Each edge-weighted layer has its own bandwidth, as in the original.
    ``message_channels`` applies to the last layer (see :class:`NeighbourAttention`).

    Shapes:
        x: [N, in]; edge_index: [2, E]; dist: [E, 1] or None -> [N, out].
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        *,
        hidden: int,
        n_layers: int = 1,
        heads: int = 1,
        edge_bandwidth: float | None = None,
        message_channels: int | None = None,
    ) -> None:
        super().__init__()
        widths = [in_channels] + [hidden] * (n_layers - 1) + [out_channels]
        self.layers = nn.ModuleList(
            NeighbourAttention(
                a,
                b,
                heads=heads,
                bias=i < n_layers - 1,
                edge_bandwidth=edge_bandwidth,
                message_channels=message_channels if i == n_layers - 1 else None,
            )
            for i, (a, b) in enumerate(zip(widths[:-1], widths[1:]))
        )

    def forward(self, x: Tensor, edge_index: Tensor, dist: Tensor | None = None) -> Tensor:
        for i, layer in enumerate(self.layers):
            if i:
                x = F.elu(x)
            x = layer(x, edge_index, dist)
        return x


class GRUGNNCell(nn.Module):
    r"""GRU cell with graph-network gates (MTP-GO eq. 1-4).

    .. math::
        r = \sigma(G^x_r(x) + G^h_r(h) + b_r), \quad
        z = \sigma(G^x_z(x) + G^h_z(h) + b_z), \\
        q = \tanh(G^x_q(x) + r \odot G^h_q(h) + b_q), \quad
        h' = (1 - z) \odot q + z \odot h

    ``G^x``/``G^h`` are :class:`GraphStack` s on the current graph. Their
    neighbour messages are ``hidden_size`` wide, lifted to the ``3 H`` gates by
    a linear map: the original attends with ``3 H``-wide messages, three times
    the per-edge work; the aggregate is linear in the messages, so this only
    bounds the rank of the message map by ``H``. The input transform does not
    depend on ``h``, so a caller can evaluate it for every step at once
    (:meth:`input_gates`) and pass the result to :meth:`step`.

    Args:
        input_size, hidden_size: widths.
        n_layers: GNN layers per transform.
        heads: attention heads.
        edge_bandwidth: initial edge-weight bandwidth (m); None: unweighted edges.

    Shapes:
        x: [N, input_size]; h: [N, hidden_size]; edge_index: [2, E];
        dist: [E, 1] or None -> h' [N, hidden_size].
    """

    def __init__(
        self,
        input_size: int,
        hidden_size: int,
        *,
        n_layers: int = 1,
        heads: int = 1,
        edge_bandwidth: float | None = None,
    ) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        gates = 3 * hidden_size
        kw = dict(hidden=hidden_size, n_layers=n_layers, heads=heads, edge_bandwidth=edge_bandwidth)
        kw["message_channels"] = hidden_size
        self.wx = GraphStack(input_size, gates, **kw)
        self.wh = GraphStack(hidden_size, gates, **kw)
        self.bias = nn.Parameter(torch.empty(gates))
        # MTP-GO's init: Xavier matrices, U(+-1/sqrt(H)) vectors; the bandwidths keep their 20 m.
        std = 1.0 / math.sqrt(hidden_size)
        for name, p in self.named_parameters():
            if name.endswith("log_bandwidth"):
                continue
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)
            else:
                nn.init.uniform_(p, -std, std)

    def input_gates(self, x: Tensor, edge_index: Tensor, dist: Tensor | None = None) -> Tensor:
        """``G^x(x)`` [N, 3H]."""
        return self.wx(x, edge_index, dist)

    def step(self, gx: Tensor, h: Tensor, edge_index: Tensor, dist: Tensor | None = None) -> Tensor:
        """One update from precomputed input gates ``gx`` [N, 3H]."""
        gh = self.wh(h, edge_index, dist)
        xr, xz, xq = gx.chunk(3, dim=-1)
        hr, hz, hq = gh.chunk(3, dim=-1)
        br, bz, bq = self.bias.chunk(3)
        r = torch.sigmoid(xr + hr + br)
        z = torch.sigmoid(xz + hz + bz)
        q = torch.tanh(xq + r * hq + bq)
        return (1 - z) * q + z * h

    def forward(self, x: Tensor, edge_index: Tensor, h: Tensor, dist: Tensor | None = None) -> Tensor:
        return self.step(self.input_gates(x, edge_index, dist), h, edge_index, dist)


def _elu_grad(z: Tensor) -> Tensor:
    # clamp: exp of a large positive z would be inf, and where() would turn its zero gradient into NaN
    return torch.where(z > 0, torch.ones_like(z), torch.exp(z.clamp(max=0.0)))


class SecondOrderNeuralODE(nn.Module):
    r"""MTP-GO's second-order neural ODE ("2Xnode"), integrated with RK4.

    State ``s = (p_x, p_y, v_x, v_y)``, input ``u = (u_x, u_y)``:

    .. math::
        \dot p = v, \qquad \dot v_c = f_c(v / v_s, u_c), \quad c \in \{x, y\}

    with one small ELU MLP ``f_c`` per axis (MTP-GO: 1 hidden layer of 16).
    The input is clamped to ``[-u_limit, u_limit]`` (MTP-GO: 10). Velocities
    enter divided by ``vel_scale`` (conditioning; the original fed raw m/s).
    ``f`` never sees the position, so the model is translation invariant.

    The two axis networks run as one MLP with block-diagonal weights. :meth:`step_and_jacobian` returns the RK4
    step and its exact Jacobian ``F = d s_{k+1} / d s_k`` by the chain rule
    through the four stages (MTP-GO linearised a forward-Euler step instead).

    Args:
        hidden: MLP width.
        n_layers: hidden layers of each MLP.
        vel_scale: velocity divisor (m/s).
        u_limit: input bound.
        out_gain: the last layer's weights and biases start at ``out_gain`` x
            ``nn.Linear``'s default init (small: ``f`` starts near 0, a constant velocity).

    Shapes:
        s: [N, 4]; u: [N, 2]; returns s_next [N, 4], F [N, 4, 4].
    """

    def __init__(self, *, hidden: int = 16, n_layers: int = 1, vel_scale: float = 10.0, u_limit: float = 10.0,
                 out_gain: float = 1.0) -> None:
        super().__init__()
        if hidden < 1 or n_layers < 0 or vel_scale <= 0 or u_limit <= 0:
            raise ConfigError(
                f"ode_hidden ({hidden}) >= 1, ode_layers ({n_layers}) >= 0, vel_scale ({vel_scale}) > 0 "
                f"and u_limit ({u_limit}) > 0 are required"
            )
        self.vel_scale = float(vel_scale)
        self.u_limit = float(u_limit)
        widths = [3] + [hidden] * n_layers + [1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for a, b in zip(widths[:-1], widths[1:]):
            bound = 1.0 / math.sqrt(a)  # nn.Linear's default init, per axis
            self.weights.append(nn.Parameter(torch.empty(2, a, b).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(2, b).uniform_(-bound, bound)))
        with torch.no_grad():
            self.weights[-1].mul_(out_gain)
            self.biases[-1].mul_(out_gain)

    def clamp_input(self, u: Tensor) -> Tensor:
        return u.clamp(-self.u_limit, self.u_limit)

    def _plan(self, u: Tensor) -> dict:
        """Per-step constants: both axis MLPs as one MLP with block-diagonal weights
        (plain matmuls), and the input's share of the first layer (``u`` is held
        over the RK4 step, so it is computed once, not per stage)."""
        w0 = self.weights[0]  # [2, 3, H1]: rows (vx, vy, u_c)
        wv = torch.cat([w0[0, :2], w0[1, :2]], dim=1)  # [2, 2 H1]: both axes see both velocities
        wu = torch.block_diag(w0[0, 2:], w0[1, 2:])  # [2, 2 H1]: u_c feeds axis c only
        plan = {
            "wv": wv / self.vel_scale,
            "cu": torch.addmm(self.biases[0].reshape(-1), u, wu),
            "rest": [(torch.block_diag(*w), b.reshape(-1)) for w, b in list(zip(self.weights, self.biases))[1:]],
        }
        if plan["rest"]:
            # d z1 / d v, arranged so that (g @ jac_in)[:, 2 c + j] = d f_c / d v_j
            plan["jac_in"] = torch.block_diag(w0[0, :2].T, w0[1, :2].T) / self.vel_scale  # [2 H1, 4]
            plan["w_out"] = plan["rest"][-1][0].sum(1)  # [2 H_L]: each row has one non-zero (its axis)
        else:
            plan["jac_const"] = w0[:, :2, 0] / self.vel_scale  # [axis, v_j]: f is linear
        return plan

    def _acc(self, v: Tensor, plan: dict, jacobian: bool) -> tuple[Tensor, Tensor | None]:
        """``f`` [N, 2] and ``D = d f / d v`` [N, 2, 2] (row c: d f_c / d v) at velocity ``v``."""
        z = torch.addmm(plan["cu"], v, plan["wv"])
        act_grads = []
        for w, b in plan["rest"]:
            h = F.elu(z)
            if jacobian:
                act_grads.append((h + 1).clamp(max=1.0))  # elu'(z) = min(elu(z) + 1, 1)
            z = torch.addmm(b, h, w)
        if not jacobian:
            return z, None
        if not plan["rest"]:
            return z, plan["jac_const"].expand(v.shape[0], 2, 2)
        # reverse pass; the axis blocks stay disjoint, so one row carries both axes
        g = act_grads[-1] * plan["w_out"]
        for (w, _), e in zip(reversed(plan["rest"][:-1]), reversed(act_grads[:-1])):
            g = (g @ w.T) * e
        return z, (g @ plan["jac_in"]).reshape(-1, 2, 2)

    def acceleration(self, v: Tensor, u: Tensor) -> tuple[Tensor, Tensor]:
        """``f(v, u)`` [N, 2] and ``D = d f / d v`` [N, 2, 2] (row c: d f_c / d v)."""
        return self._acc(v, self._plan(u), True)

    def _rk4(self, s: Tensor, u: Tensor, dt: float, jacobian: bool) -> tuple[Tensor, Tensor | None]:
        plan = self._plan(u)
        p, v = s[:, :2], s[:, 2:]
        acc, d = self._acc(v, plan, jacobian)
        v_sum, acc_sum = v, acc
        if jacobian:
            eye2 = torch.eye(2, dtype=s.dtype, device=s.device)
            a_sum, b, b_sum = eye2, d, d
        for c, w in ((0.5 * dt, 2.0), (0.5 * dt, 2.0), (dt, 1.0)):
            v_stage = torch.add(v, acc, alpha=c)  # p' = v: the stage's position slope is its velocity
            acc, d = self._acc(v_stage, plan, jacobian)
            v_sum = torch.add(v_sum, v_stage, alpha=w)
            acc_sum = torch.add(acc_sum, acc, alpha=w)
            if jacobian:
                a = torch.add(eye2, b, alpha=c)
                b = d @ a
                a_sum = torch.add(a_sum, a, alpha=w)
                b_sum = torch.add(b_sum, b, alpha=w)
        h6 = dt / 6.0
        s_next = torch.cat([torch.add(p, v_sum, alpha=h6), torch.add(v, acc_sum, alpha=h6)], dim=-1)
        if not jacobian:
            return s_next, None
        jac = torch.eye(4, dtype=s.dtype, device=s.device).repeat(s.shape[0], 1, 1)
        jac[:, :2, 2:] = h6 * a_sum
        jac[:, 2:, 2:] = torch.add(eye2, b_sum, alpha=h6)
        return s_next, jac

    def step(self, s: Tensor, u: Tensor, dt: float) -> Tensor:
        """One RK4 step (``u`` held over the step), without the Jacobian."""
        return self._rk4(s, u, dt, False)[0]

    def step_and_jacobian(self, s: Tensor, u: Tensor, dt: float) -> tuple[Tensor, Tensor]:
        r"""One RK4 step and ``F = d s_next / d s``.

        ``f`` ignores the position, so RK4 runs on the velocity (each stage's
        position slope is the stage velocity), and every stage's Jacobian
        ``d k_i / d s`` has the form ``[[0, A_i], [0, B_i]]``: the chain rule
        runs on 2x2 blocks, ``A_1 = I, B_1 = D_1``; ``A_i = I + c_i B_{i-1}``,
        ``B_i = D_i A_i`` with ``c = (h/2, h/2, h)`` and ``D_i = df/dv`` at stage
        ``i``; ``F = I + h/6 [[0, sum w A], [0, sum w B]]``, ``w = (1, 2, 2, 1)``.
        """
        return self._rk4(s, u, dt, True)
