"""Inverse of ``softplus``, for initialising a parameter that passes a softplus to stay positive."""
from __future__ import annotations

import torch
from torch import Tensor


def inv_softplus(y: Tensor) -> Tensor:
    """``x`` with ``softplus(x) = y`` for ``y > 0``: ``y + log(-expm1(-y))``, exact also for small ``y``."""
    return y + torch.log(-torch.expm1(-y))
