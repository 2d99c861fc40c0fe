"""Masked training losses on predicted positions (DESIGN §3.6).

Each loss averages over the valid (agent, step) points only. Invalid points
are *selected out* before the loss is computed (not multiplied by 0), so a
degenerate covariance or a NaN at a masked point cannot leak into the loss or
its gradient. With no valid point the loss is 0 and still differentiable (zero
gradient), never ``0/0``.
"""
from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor

from trajpred.metrics.functional import gaussian_nll_2d
from trajpred.models.prediction import Prediction


def _mean_valid(values: Tensor) -> Tensor:
    # values holds the valid points only; sum() of an empty selection is a 0 with grad_fn.
    return values.sum() / max(values.numel(), 1)


def _positions(target: Tensor) -> Tensor:
    # ``target`` may be the contract's ``y`` [A, T, 6]; its first two channels are x, y.
    return target[..., :2]


def masked_gaussian_nll(pred: Prediction, target: Tensor, mask: Tensor) -> Tensor:
    """Mean 2-D Gaussian NLL ``-log N(p | mean, cov)`` over valid points (nats).

    Args:
        pred: prediction with ``mean`` [A, T, 2] and ``cov`` [A, T, 2, 2].
        target: ground truth [A, T, >=2] (channels 0, 1 = x, y), e.g. ``batch.y``.
        mask: [A, T] bool, True where the ground truth exists (``fut_mask``).

    Returns:
        scalar.
    """
    if pred.cov is None:
        raise ValueError("masked_gaussian_nll needs a prediction with a covariance")
    m = mask.bool()
    err = _positions(target)[m] - pred.mean[m]
    return _mean_valid(gaussian_nll_2d(err, pred.cov[m]))


def masked_mse(pred: Prediction | Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean squared Euclidean position error ``||p_hat - p||^2`` over valid points (m^2).

    Args:
        pred: a prediction, or predicted positions [A, T, 2].
        target: [A, T, >=2]; mask: [A, T] bool.
    """
    mean = pred.mean if isinstance(pred, Prediction) else pred
    m = mask.bool()
    return _mean_valid((mean[m] - _positions(target)[m]).pow(2).sum(-1))


def masked_huber(pred: Prediction | Tensor, target: Tensor, mask: Tensor, *, delta: float = 1.0) -> Tensor:
    """Mean Huber loss of the position error over valid points, summed over x and y.

    Args:
        pred: a prediction, or predicted positions [A, T, 2].
        target: [A, T, >=2]; mask: [A, T] bool.
        delta: quadratic-to-linear threshold (m).
    """
    mean = pred.mean if isinstance(pred, Prediction) else pred
    m = mask.bool()
    h = F.huber_loss(mean[m], _positions(target)[m], reduction="none", delta=delta)
    return _mean_valid(h.sum(-1))
