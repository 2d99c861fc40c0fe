"""2-D rotations of the sample contract's vectors: one definition for the data layer and the models."""
from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import Tensor


def rotate(v: Tensor, cos: Tensor, sin: Tensor) -> Tensor:
    """``R(theta) v`` of 2-vectors ``v`` [..., 2], with ``cos``/``sin`` broadcast against ``v[..., 0]``."""
    return torch.stack([cos * v[..., 0] - sin * v[..., 1], sin * v[..., 0] + cos * v[..., 1]], dim=-1)


def rotate_pairs(t: Tensor, pairs: Iterable[tuple[int, int]], cos: Tensor, sin: Tensor) -> Tensor:
    """A copy of feature tensor ``t`` [..., F] with each ``(x, y)`` channel pair turned by ``R(theta)``.

    The other channels are copied unchanged; ``pairs`` are channel indices,
    e.g. :data:`~trajpred.contract.NODE_VECTOR_PAIRS`.
    """
    out = t.clone()
    for i, j in pairs:
        out[..., [i, j]] = rotate(t[..., [i, j]], cos, sin)
    return out
