"""Functional core of the paper's metrics (DESIGN §4)."""
from __future__ import annotations

import math

import torch
from torch import Tensor

_LOG_2PI = math.log(2.0 * math.pi)


def gaussian_nll_2d(err: Tensor, cov: Tensor) -> Tensor:
    """Negative log density of a 2-D Gaussian at ``err = x - mean``.

    ``-log N(x | mean, P) = log(2 pi) + 0.5 log det P + 0.5 err^T P^-1 err``

    Computed in closed form for 2x2 matrices (no batched ``inverse`` call).

    Shapes:
        err: [..., 2]; cov: [..., 2, 2] symmetric positive definite.
        returns: [...]
    """
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = a * c - b * b
    ex, ey = err[..., 0], err[..., 1]
    maha = (c * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / det
    return _LOG_2PI + 0.5 * torch.log(det) + 0.5 * maha
