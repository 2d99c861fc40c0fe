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
