"""Mamba (selective state-space) blocks in plain PyTorch.

The paper's encoder (eq. 11-13) runs Mamba over each agent's sequence of graph
features. This module provides

* :func:`selective_scan` — the selective scan ``h_t = exp(Δ_t A) h_{t-1} +
  Δ_t B_t u_t``, ``y_t = C_t h_t + D u_t``: on the CPU the fused C kernel of
  :mod:`~trajpred.models.cpu_kernels` where it builds, else
  :func:`selective_scan_ops`, torch ops vectorised over batch and channels
  (loop over time only, ``T_obs <= 15``) with a hand-written backward that
  stores one state tensor instead of autograd's per-step intermediates. On
  CUDA, if ``mamba_ssm`` is importable, its fused ``selective_scan_fn`` is
  used instead (same inputs, same result).
* :func:`selective_scan_reference` — the plain sequential loop under autograd,
  for tests and benchmarks.
* :class:`MambaBlock` — in-projection, causal depthwise conv, SiLU, selective
  SSM with input-dependent ``Δ`` (softplus, low rank), ``B``, ``C``, SiLU gate,
  out-projection (Gu & Dao, 2023).
* :class:`MambaStack` — pre-norm residual stack of blocks with a final norm.

Discretisation: ``Ā = exp(Δ A)`` exactly (zero-order hold, eq. 12), and
``B̄ u ≈ Δ B u`` as in Mamba's reference and fused kernels (the exact ZOH
``(ΔA)^-1 (exp(ΔA) - I) ΔB`` of eq. 12 differs at O(Δ²)); keeping Mamba's form
makes the CPU path and the fused CUDA kernel the same function.

Masked steps (an agent entering late starts with masked steps; gaps are
possible): inputs are zeroed there *and* ``Δ`` is set to 0, so ``Ā = I`` and
``Δ B u = 0``: the state is carried unchanged through a masked step and
receives no input, i.e. masked steps take zero time. Leading masked steps
therefore leave the state exactly 0, and the causal conv sees the same zeros as
its own left padding, so the outputs at observed steps equal those of the
sequence trimmed to start at the first observed step. Outputs at masked steps
are zeroed so the residual stream stays 0 there.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from trajpred.models import cpu_kernels
from trajpred.models.softplus import inv_softplus

try:  # optional fused CUDA kernel; not needed (and not installed) on CPU
    from mamba_ssm.ops.selective_scan_interface import selective_scan_fn as _fused_selective_scan
except ImportError:  # pragma: no cover - depends on the environment
    _fused_selective_scan = None


def _scan_input(delta: Tensor, delta_softplus: bool, delta_mask: Tensor | None) -> Tensor:
    """``softplus(delta)`` (if asked) times the step mask: the Δ the scan runs on. Shapes: [b, d, L]; mask [b, L]."""
    delta = F.softplus(delta) if delta_softplus else delta
    return delta if delta_mask is None else delta * delta_mask.to(delta.dtype).unsqueeze(1)


def _gated(y: Tensor, z: Tensor | None) -> Tensor:
    return y if z is None else y * F.silu(z)


def selective_scan_reference(u: Tensor, delta: Tensor, A: Tensor, B: Tensor, C: Tensor, D: Tensor | None = None, *,
                             z: Tensor | None = None, delta_softplus: bool = False,
                             delta_mask: Tensor | None = None) -> Tensor:
    r"""Selective scan as a plain sequential loop (autograd does the backward).

    .. math::
        \Delta_t = \mathrm{softplus}(\delta_t)\, m_t, \quad
        h_t = \exp(\Delta_t A)\, h_{t-1} + \Delta_t B_t u_t, \quad
        y_t = (C_t h_t + D u_t) \odot \mathrm{silu}(z_t), \quad h_{-1} = 0

    (softplus only with ``delta_softplus``, ``m`` only with ``delta_mask``,
    the gate only with ``z``). Layout and options follow
    ``mamba_ssm.selective_scan_fn`` (``delta_mask`` is ours).

    Shapes:
        u, delta, z: [b, d, L]. A: [d, N] (negative real). B, C: [b, N, L].
        D: [d] or None. delta_mask: [b, L] or None. returns: [b, d, L]
    """
    delta = _scan_input(delta, delta_softplus, delta_mask)
    b, d, length = u.shape
    h = u.new_zeros(b, d, A.shape[1])
    ys = []
    for t in range(length):
        dA = torch.exp(delta[:, :, t, None] * A)
        h = dA * h + (delta[:, :, t] * u[:, :, t])[:, :, None] * B[:, None, :, t]
        ys.append((h * C[:, None, :, t]).sum(-1))
    y = torch.stack(ys, dim=-1)
    if D is not None:
        y = y + D[:, None] * u
    return _gated(y, z)


class _SelectiveScan(torch.autograd.Function):
    """Selective scan with a manual backward, on time-major inputs.

    Inputs are time-major (``u``, ``delta`` [L, b, d]; ``B``, ``C`` [L, b, N])
    so every per-step slice is contiguous, and the state is laid out
    [b, N, d] so the long channel axis is innermost (vectorises; the
    reductions over N are batched mat-vecs). Forward keeps only the states
    ``h`` [L, b, N, d]; ``exp(Δ_t A)`` is recomputed per step in the backward.
    Autograd on the reference loop would keep ~4 tensors of that size and
    launch several times more kernels.
    """

    @staticmethod
    def forward(ctx, u: Tensor, delta: Tensor, A: Tensor, B: Tensor, C: Tensor, D: Tensor | None) -> Tensor:
        length, b, d = u.shape
        At = A.T.contiguous()  # [N, d]
        hs = u.new_empty(length, b, At.shape[0], d)
        y = u.new_empty(length, b, d)
        dA = u.new_empty(b, At.shape[0], d)  # reused: fresh large allocations page-fault on every step
        du = delta * u
        for t in range(length):
            h = hs[t]
            if t == 0:
                torch.mul(B[0].unsqueeze(-1), du[0].unsqueeze(1), out=h)
            else:
                torch.mul(delta[t].unsqueeze(1), At, out=dA).exp_()
                torch.mul(hs[t - 1], dA, out=h)
                h.addcmul_(B[t].unsqueeze(-1), du[t].unsqueeze(1))
            torch.bmm(C[t].unsqueeze(1), h, out=y[t].unsqueeze(1))
        if D is not None:
            y.addcmul_(u, D)
        ctx.save_for_backward(u, delta, A, B, C, D, hs)
        ctx.has_d = D is not None
        return y

    @staticmethod
    def backward(ctx, gy: Tensor):  # type: ignore[override]
        u, delta, A, B, C, D, hs = ctx.saved_tensors
        length = u.shape[0]
        At = A.T.contiguous()
        gy = gy.contiguous()
        gu = gy * D if ctx.has_d else torch.zeros_like(u)
        gD = (gy * u).sum(dim=(0, 1)) if ctx.has_d else None
        du = delta * u
        gdelta = torch.empty_like(delta)
        gB = torch.empty_like(B)
        gC = torch.empty_like(C)
        gA_acc = torch.zeros_like(hs[0])  # sum_t dLoss/d(Δ_t A) * Δ_t, reduced over b at the end
        gh = torch.zeros_like(hs[0])  # dLoss/dh_t [b, N, d], accumulated backwards in time
        dA = torch.empty_like(hs[0])  # work buffers, reused across steps
        g_pre = torch.empty_like(hs[0])
        gh_b = torch.empty_like(u[0])
        for t in range(length - 1, -1, -1):
            torch.bmm(hs[t], gy[t].unsqueeze(-1), out=gC[t].unsqueeze(-1))  # y_t = C_t h_t
            gh.addcmul_(C[t].unsqueeze(-1), gy[t].unsqueeze(1))
            # input term Δ_t u_t B_t
            torch.bmm(B[t].unsqueeze(1), gh, out=gh_b.unsqueeze(1))  # [b, d]
            torch.bmm(gh, du[t].unsqueeze(-1), out=gB[t].unsqueeze(-1))
            gu[t].addcmul_(gh_b, delta[t])
            gd_t = gdelta[t]
            torch.mul(gh_b, u[t], out=gd_t)
            if t > 0:  # decay term exp(Δ_t A) h_{t-1}; h_{-1} = 0 has no gradient
                torch.mul(delta[t].unsqueeze(1), At, out=dA).exp_()
                torch.mul(gh, hs[t - 1], out=g_pre).mul_(dA)  # dLoss / d(Δ_t A)
                gA_acc.addcmul_(g_pre, delta[t].unsqueeze(1))
                gh.mul_(dA)
                # sum_n g_pre[b, n, d] * A[d, n], reusing dA's buffer
                gd_t += torch.mul(g_pre, At, out=dA).sum(1)
        return gu, gdelta, gA_acc.sum(0).T, gB, gC, gD


class _SelectiveScanKernel(torch.autograd.Function):
    """Selective scan through the fused C kernel (:mod:`~trajpred.models.cpu_kernels`), channel-last inputs,
    with Δ's softplus and mask and the output gate inside the kernel.

    Saves only its inputs: the backward kernel recomputes Δ, the decays and the states.
    """

    @staticmethod
    def forward(ctx, u: Tensor, delta: Tensor, A: Tensor, B: Tensor, C: Tensor, D: Tensor | None,
                z: Tensor | None, mask: Tensor | None, softplus: bool) -> Tensor:
        At = A.T.contiguous()
        ctx.save_for_backward(u, delta, At, B, C, D, z, mask)
        ctx.softplus = softplus
        return cpu_kernels.scan_forward(u, delta, At, B, C, D, z=z, mask=mask, softplus=softplus)

    @staticmethod
    def backward(ctx, gy: Tensor):  # type: ignore[override]
        u, delta, At, B, C, D, z, mask = ctx.saved_tensors
        gu, gdelta, gA, gB, gC, gD, gz = cpu_kernels.scan_backward(u, delta, At, B, C, D, gy.contiguous(), z=z,
                                                                    mask=mask, softplus=ctx.softplus)
        return gu, gdelta, gA, gB, gC, gD, gz, None, None


class _NarrowLinear(torch.autograd.Function):
    """``x W^T + b`` for a narrow input (Δ's rank, 2 here) with the backward's matmuls in the wide orientation.

    Autograd's linear computes the weight gradient as ``g^T x``, a [d, b L] x [b L, r] product that runs
    about 10x slower on the CPU than its transpose ``(x^T g)^T`` (4.9 against 0.5 ms at 14080 x 128 x 2);
    likewise the input gradient. Same function, same values up to float summation order.
    """

    @staticmethod
    def forward(ctx, x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
        ctx.save_for_backward(x, weight)
        x2 = x.reshape(-1, x.shape[-1])
        return torch.addmm(bias, x2, weight.t()).view(*x.shape[:-1], weight.shape[0])

    @staticmethod
    def backward(ctx, g: Tensor):  # type: ignore[override]
        x, weight = ctx.saved_tensors
        g2 = g.reshape(-1, g.shape[-1])
        x2 = x.reshape(-1, x.shape[-1])
        gx = (weight.t() @ g2.t()).t().reshape(x.shape)
        return gx, (x2.t() @ g2).t(), g2.sum(0)


class _CausalConvSiluKernel(torch.autograd.Function):
    """``silu(causal depthwise conv)`` through the fused C kernel, channel-last; saves only its inputs."""

    @staticmethod
    def forward(ctx, x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
        wT = weight.T.contiguous()  # [K, d]
        ctx.save_for_backward(x, wT, bias)
        return cpu_kernels.conv_silu_forward(x, wT, bias)

    @staticmethod
    def backward(ctx, go: Tensor):  # type: ignore[override]
        x, wT, bias = ctx.saved_tensors
        gx, gwT, gbias = cpu_kernels.conv_silu_backward(x, wT, bias, go.contiguous())
        return gx, gwT.T, gbias


def selective_scan(u: Tensor, delta: Tensor, A: Tensor, B: Tensor, C: Tensor, D: Tensor | None = None, *,
                   z: Tensor | None = None, delta_softplus: bool = False, delta_mask: Tensor | None = None) -> Tensor:
    r"""Selective scan (Mamba's S6 recurrence), eq. 12-13 of the paper.

    Same function as :func:`selective_scan_reference` (its formula and
    options): on the CPU the fused C kernel of
    :mod:`~trajpred.models.cpu_kernels` where it builds, Δ's softplus and
    mask and the ``silu(z)`` gate included; else torch ops vectorised over
    batch and channels with a time loop and a memory-lean manual backward; on
    CUDA with ``mamba_ssm`` installed, its fused kernel.

    Shapes:
        u, delta, z: [b, d, L]. A: [d, N]. B, C: [b, N, L]. D: [d] or None.
        delta_mask: [b, L] (bool or 0/1) or None. returns: [b, d, L]
    """
    b, d, length = u.shape
    n = A.shape[-1]
    cpu_kernels.check_shapes("selective_scan", delta=(delta, (b, d, length)), A=(A, (d, n)), B=(B, (b, n, length)),
                             C=(C, (b, n, length)), D=(D, (d,)), z=(z, (b, d, length)),
                             delta_mask=(delta_mask, (b, length)))
    if _fused_selective_scan is not None and u.is_cuda:  # pragma: no cover - needs CUDA + mamba_ssm
        softplus_inside = delta_softplus and delta_mask is None
        delta = delta if softplus_inside else _scan_input(delta, delta_softplus, delta_mask)
        return _fused_selective_scan(
            u.contiguous(), delta.contiguous(), A.contiguous(), B.contiguous(), C.contiguous(),
            None if D is None else D.contiguous(), z=None if z is None else z.contiguous(),
            delta_softplus=softplus_inside,
        )
    mask = None if delta_mask is None else delta_mask.to(u.dtype)
    if cpu_kernels.supports(u, delta, A, B, C, *(t for t in (D, z, mask) if t is not None)):
        # [b, d, L] views of channel-last tensors (as MambaBlock passes them) transpose back without a copy
        y = _SelectiveScanKernel.apply(
            u.transpose(1, 2).contiguous(),
            delta.transpose(1, 2).contiguous(),
            A.contiguous(),
            B.transpose(1, 2).contiguous(),
            C.transpose(1, 2).contiguous(),
            None if D is None else D.contiguous(),
            None if z is None else z.transpose(1, 2).contiguous(),
            None if mask is None else mask.contiguous(),
            bool(delta_softplus),
        )
        return y.transpose(1, 2)
    return selective_scan_ops(u, delta, A, B, C, D, z=z, delta_softplus=delta_softplus, delta_mask=delta_mask)


def selective_scan_ops(u: Tensor, delta: Tensor, A: Tensor, B: Tensor, C: Tensor, D: Tensor | None = None, *,
                       z: Tensor | None = None, delta_softplus: bool = False,
                       delta_mask: Tensor | None = None) -> Tensor:
    """:func:`selective_scan` as torch ops (time loop, manual backward): the fallback without the C kernel.

    Shapes: as :func:`selective_scan`.
    """
    delta = _scan_input(delta, delta_softplus, delta_mask)
    tm = _SelectiveScan.apply(
        u.permute(2, 0, 1).contiguous(),
        delta.permute(2, 0, 1).contiguous(),
        A.contiguous(),
        B.permute(2, 0, 1).contiguous(),
        C.permute(2, 0, 1).contiguous(),
        None if D is None else D.contiguous(),
    )
    return _gated(tm.permute(1, 2, 0), z)  # [L, b, d] -> [b, d, L] (view)


class MambaBlock(nn.Module):
    r"""One Mamba block (Gu & Dao, 2023), the sequence model of eq. 11-13.

    ``x -> in_proj -> (x', z)``; ``x' -> causal depthwise conv -> SiLU ->
    selective SSM`` with ``Δ = softplus(W_Δ (W_r x') + b_Δ)`` (rank ``dt_rank``),
    ``B = W_B x'``, ``C = W_C x'``, ``A = -exp(A_log)`` (S4D-real init
    ``A_n = -(n+1)``), skip ``D``; gated by ``SiLU(z)``; ``out_proj``.

    Args:
        d_model: input/output width.
        d_state: SSM state size N (paper: 10).
        d_conv: causal conv width (paper: 4).
        expand: inner width factor (paper: 4).
        dt_rank: rank of the Δ projection; ``None`` -> ``ceil(d_model / 16)``.
        dt_min, dt_max: range of the initial Δ (log-uniform).
        dt_init_floor: lower bound of the initial Δ.

    Shapes:
        x: [b, L, d_model]; mask: [b, L] bool or None.
        returns: [b, L, d_model], zero at masked steps.
    """

    def __init__(
        self,
        *,
        d_model: int,
        d_state: int = 10,
        d_conv: int = 4,
        expand: int = 4,
        dt_rank: int | None = None,
        dt_min: float = 1e-3,
        dt_max: float = 1e-1,
        dt_init_floor: float = 1e-4,
    ) -> None:
        super().__init__()
        self.d_model = d_model
        self.d_state = d_state
        self.d_inner = expand * d_model
        self.dt_rank = math.ceil(d_model / 16) if dt_rank is None else dt_rank
        self.d_conv = d_conv
        self.in_proj = nn.Linear(d_model, 2 * self.d_inner, bias=False)
        self.conv1d = nn.Conv1d(self.d_inner, self.d_inner, kernel_size=d_conv, groups=self.d_inner, padding=d_conv - 1)
        self.x_proj = nn.Linear(self.d_inner, self.dt_rank + 2 * d_state, bias=False)
        self.dt_proj = nn.Linear(self.dt_rank, self.d_inner, bias=True)
        self.out_proj = nn.Linear(self.d_inner, d_model, bias=False)

        # Mamba's Δ init: bias = softplus^-1(dt), dt log-uniform in [dt_min, dt_max].
        nn.init.uniform_(self.dt_proj.weight, -self.dt_rank**-0.5, self.dt_rank**-0.5)
        dt = torch.exp(torch.rand(self.d_inner) * (math.log(dt_max) - math.log(dt_min)) + math.log(dt_min))
        dt = dt.clamp(min=dt_init_floor)
        with torch.no_grad():
            self.dt_proj.bias.copy_(inv_softplus(dt))
        # S4D-real: A_n = -(n + 1), shared by all channels.
        a = torch.arange(1, d_state + 1, dtype=torch.float32).repeat(self.d_inner, 1)
        self.A_log = nn.Parameter(torch.log(a))
        self.D = nn.Parameter(torch.ones(self.d_inner))

    @property
    def A(self) -> Tensor:
        """The (negative real, diagonal) state matrix ``-exp(A_log)`` [d_inner, N]."""
        return -torch.exp(self.A_log)

    def _causal_conv(self, x: Tensor) -> Tensor:
        """Causal depthwise conv of ``conv1d``'s weights as K shifted multiply-adds.

        Same result as ``conv1d(x.transpose(1, 2))[..., :L]`` with left zero
        padding, but channel-last and without mkldnn's slow depthwise
        backward on CPU (it dominated the encoder's backward).
        Shapes: x [b, L, d_inner] -> [b, L, d_inner].
        """
        length, k = x.shape[1], self.d_conv
        w = self.conv1d.weight[:, 0, :]  # [d_inner, K]; tap K-1 multiplies x_t, tap 0 x_{t-K+1}
        xp = F.pad(x, (0, 0, k - 1, 0))
        out = self.conv1d.bias + xp[:, k - 1 : k - 1 + length] * w[:, k - 1]
        for j in range(k - 1):
            out = out + xp[:, j : j + length] * w[:, j]
        return out

    def _dt_proj(self, dt: Tensor) -> Tensor:
        """``dt_proj(dt)`` [b, L, d_inner] from the rank-``dt_rank`` input; on the CPU with a faster backward."""
        if dt.is_cuda:
            return self.dt_proj(dt)
        return _NarrowLinear.apply(dt, self.dt_proj.weight, self.dt_proj.bias)

    def _conv_silu(self, x: Tensor) -> Tensor:
        """``silu(_causal_conv(x))``, fused on the CPU where the kernel builds. Shapes: [b, L, d_inner]."""
        w, bias = self.conv1d.weight[:, 0, :], self.conv1d.bias  # [d_inner, K], [d_inner]
        if cpu_kernels.supports(x, w, bias):
            return _CausalConvSiluKernel.apply(x.contiguous(), w, bias)
        return F.silu(self._causal_conv(x))

    def forward(self, x: Tensor, mask: Tensor | None = None) -> Tensor:
        xi, z = self.in_proj(x).chunk(2, dim=-1)  # [b, L, d_inner] each
        m = None if mask is None else mask.unsqueeze(-1).to(x.dtype)
        if m is not None:
            xi = xi * m  # masked steps enter the conv as zeros (= its own left padding)
        xc = self._conv_silu(xi)  # [b, L, d_inner]
        dbc = self.x_proj(xc)  # [b, L, dt_rank + 2N]
        dt, b_sel, c_sel = dbc.split([self.dt_rank, self.d_state, self.d_state], dim=-1)
        # Δ = softplus(dt_proj(dt)), 0 at masked steps (the state is carried through them untouched), and
        # the silu(z) gate: inside the scan (fused on the CPU, as mamba_ssm's delta_softplus and z on CUDA)
        y = selective_scan(
            xc.transpose(1, 2), self._dt_proj(dt).transpose(1, 2), self.A, b_sel.transpose(1, 2),
            c_sel.transpose(1, 2), self.D, z=z.transpose(1, 2), delta_softplus=True, delta_mask=mask,
        )  # [b, d_inner, L]
        out = self.out_proj(y.transpose(1, 2))
        return out if m is None else out * m


class MambaStack(nn.Module):
    """Pre-norm residual stack of :class:`MambaBlock` with a final LayerNorm.

    ``h <- h + Block(LayerNorm(h))`` per layer, then ``LayerNorm(h)``; masked
    steps stay exactly 0 (the residual input is 0 there and each block zeroes
    its output).

    Args:
        d_model: width.
        n_layers: number of blocks.
        d_state, d_conv, expand, dt_rank: see :class:`MambaBlock`.

    Shapes:
        x: [b, L, d_model]; mask: [b, L] bool or None. returns: [b, L, d_model].
    """

    def __init__(
        self,
        *,
        d_model: int,
        n_layers: int = 1,
        d_state: int = 10,
        d_conv: int = 4,
        expand: int = 4,
        dt_rank: int | None = None,
    ) -> None:
        super().__init__()
        if n_layers < 1:
            raise ValueError(f"n_layers must be >= 1, got {n_layers}")
        self.norms = nn.ModuleList(nn.LayerNorm(d_model) for _ in range(n_layers))
        self.blocks = nn.ModuleList(
            MambaBlock(d_model=d_model, d_state=d_state, d_conv=d_conv, expand=expand, dt_rank=dt_rank)
            for _ in range(n_layers)
        )
        self.norm_out = nn.LayerNorm(d_model)

    def forward(self, x: Tensor, mask: Tensor | None = None) -> Tensor:
        h = x
        for norm, block in zip(self.norms, self.blocks):
            h = h + block(norm(h), mask)
        h = self.norm_out(h)
        return h if mask is None else h * mask.unsqueeze(-1).to(h.dtype)
