"""Transforms of a batch of the sample contract, for the models' invariance tests."""
from __future__ import annotations

import torch


def translated(batch, shift: torch.Tensor):
    """The same scenes with every position moved by ``shift`` (masked steps stay 0)."""
    moved = batch.clone()
    moved.x = batch.x.clone()
    moved.x[..., :2] = (batch.x[..., :2] + shift) * batch.obs_mask[..., None]
    moved.y = batch.y.clone()
    moved.y[..., :2] += shift
    return moved
