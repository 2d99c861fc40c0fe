"""EKF time update for the state covariance (paper eq. 15-18).

``P_{t+1} = F_t P_t F_t^T + Q_t`` with ``F_t = d psi / d s`` at the current
estimate. The paper prints ``F^T P F``; for ``s_{t+1} = psi(s_t) + w`` the
linearised covariance propagation is ``F P F^T`` (DESIGN §3.5). ``P_0`` is a
small multiple of the identity (1e-5 I), not the paper's exact 0, so that
``P`` is positive definite from the first step even before ``Q`` is added.
There is no measurement update: the future is not observed.
"""
from __future__ import annotations

import torch
from torch import Tensor

from trajpred.models import cpu_kernels


def initial_covariance(
    num: int, *, p0: float = 1e-5, state_dim: int = 4, dtype: torch.dtype | None = None, device: torch.device | None = None
) -> Tensor:
    """``P_0 = p0 * I``. Returns [num, state_dim, state_dim]."""
    eye = torch.eye(state_dim, dtype=dtype, device=device)
    return (p0 * eye).expand(num, state_dim, state_dim).clone()


def ekf_predict(P: Tensor, F: Tensor, Q: Tensor) -> Tensor:
    r"""One EKF time update ``F P F^T + Q``, symmetrised.

    The product ``F P F^T`` of a symmetric ``P`` is symmetric in exact
    arithmetic only; averaging with the transpose removes the round-off
    asymmetry that would otherwise accumulate over the horizon. With ``Q``
    positive definite the result is positive definite.

    Shapes:
        P, F, Q: [A, n, n]. returns: [A, n, n].
    """
    P_next = F @ P @ F.transpose(-1, -2) + Q
    return 0.5 * (P_next + P_next.transpose(-1, -2))


def position_covariance(P: Tensor) -> Tensor:
    """Position block ``P[..., :2, :2]`` of a state covariance over ``(px, py, vx, vy)``."""
    return P[..., :2, :2]


class _CovarianceKernel(torch.autograd.Function):
    """:func:`covariance_rollout` through the fused C kernel; saves ``F`` and its output for the adjoint."""

    @staticmethod
    def forward(ctx, F: Tensor, Q: Tensor, p0: float) -> Tensor:
        P = cpu_kernels.covariance_forward(F, Q, p0)
        ctx.save_for_backward(F, P)
        ctx.p0 = p0
        return P

    @staticmethod
    def backward(ctx, G: Tensor):  # type: ignore[override]
        F, P = ctx.saved_tensors
        gF, gQ = cpu_kernels.covariance_backward(F, P, ctx.p0, G.contiguous())
        return gF, gQ, None


def covariance_rollout(F: Tensor, Q: Tensor, *, p0: float) -> Tensor:
    r"""The EKF time updates of a whole horizon: ``P_{k+1} =`` :func:`ekf_predict` ``(P_k, F_k, Q_k)`` from
    ``P_0 = p0 I``, for ``k = 0 .. T-1``.

    On the CPU one fused kernel (:mod:`~trajpred.models.cpu_kernels`) for all steps, its backward the
    adjoint recursion (``H = sym(Λ_{k+1})``, ``∂Q_k = H``, ``∂F_k = 2 H F_k P_k``,
    ``Λ_k = ∂P_k + F_k^T H F_k``); else the step loop.

    Shapes:
        F, Q: [A, T, n, n]. returns: P_1 .. P_T [A, T, n, n].
    """
    if cpu_kernels.supports(F, Q):
        return _CovarianceKernel.apply(F.contiguous(), Q.contiguous(), float(p0))
    P = initial_covariance(F.shape[0], p0=p0, state_dim=F.shape[-1], dtype=F.dtype, device=F.device)
    covs = []
    for F_k, Q_k in zip(F.unbind(1), Q.unbind(1)):  # unbind: one gradient buffer, not one per step
        P = ekf_predict(P, F_k, Q_k)
        covs.append(P)
    return torch.stack(covs, dim=1)
