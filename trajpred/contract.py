"""The contract that flows data -> model -> metrics: sample fields, ``Prediction``, ``TrajectoryModel``.

A batch of the sample contract (:mod:`trajpred.data.sample` documents every
field) goes into a :class:`TrajectoryModel`; its :class:`Prediction` is what
the loss and the metrics read. Nothing downstream of a model takes a
prediction apart.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from trajpred.errors import DataError

#: Names of the node features in ``Data.x``, in order.
NODE_FEATURES: tuple[str, ...] = ("x", "y", "vx", "vy", "ax", "ay", "heading", "ctx0", "ctx1")
#: Names of the future channels in ``Data.y``, in order.
FUTURE_FEATURES: tuple[str, ...] = ("x", "y", "vx", "vy", "ax", "ay")
#: The 2-vector features (position, velocity, acceleration) as (x, y) index pairs, which turn with the frame.
NODE_VECTOR_PAIRS: tuple[tuple[int, int], ...] = tuple(
    (NODE_FEATURES.index(a), NODE_FEATURES.index(b)) for a, b in (("x", "y"), ("vx", "vy"), ("ax", "ay")))
FUTURE_VECTOR_PAIRS: tuple[tuple[int, int], ...] = tuple(
    (FUTURE_FEATURES.index(a), FUTURE_FEATURES.index(b)) for a, b in (("x", "y"), ("vx", "vy"), ("ax", "ay")))
#: The agent state ``s`` the proposed model's dynamics roll out (position, velocity): the first node features.
STATE_FEATURES: tuple[str, ...] = NODE_FEATURES[:4]
STATE_DIM = len(STATE_FEATURES)


def check_current_state(obs_mask: Tensor) -> None:
    """Raise :class:`DataError` unless every node is present at the last observed step.

    Models start their roll-outs from ``x[:, -1]``, which the contract
    guarantees to be a real state for every node.
    """
    if not bool(obs_mask[:, -1].all()):
        raise DataError("sample contract: every node must be present at the last observed step (obs_mask[:, -1])")


def _best_mode(per_mode: Tensor, mode_prob: Tensor) -> Tensor:
    # [A, K, ...] -> [A, ...] at each agent's most probable mode
    best = mode_prob.argmax(dim=1)
    return per_mode[torch.arange(per_mode.shape[0], device=per_mode.device), best]


@dataclass
class Prediction:
    """Predicted future positions for every node of a batch.

    ``mean``/``cov`` are what the metrics score. A multi-modal model also fills
    ``mode_mean``/``mode_cov``/``mode_prob``; ``mean``/``cov`` are then its most
    probable mode (see :meth:`from_modes`).

    Shapes (A agents = all nodes of the batch, T future steps, K modes):
        mean: [A, T, 2] positions in the sample frame (m).
        cov: [A, T, 2, 2] position covariance, or None for a point predictor.
        mode_mean: [A, K, T, 2] or None.
        mode_cov: [A, K, T, 2, 2] or None.
        mode_prob: [A, K] or None, rows sum to one.
        samples: [A, S, T, 2] or None: S draws from the full predictive
            distribution of a sampling-based model (Trajectron++). When set,
            ANLL/FNLL score a Gaussian kernel density estimate over them
            instead of ``cov`` (the seed paper's protocol for such models).
        extras: model-specific tensors for interpretability (e.g. controls
            ``u`` [A, T, d_u]); never scored.
    """

    mean: Tensor
    cov: Tensor | None = None
    mode_mean: Tensor | None = None
    mode_cov: Tensor | None = None
    mode_prob: Tensor | None = None
    samples: Tensor | None = None
    extras: dict[str, Tensor] | None = None

    @property
    def mixture(self) -> tuple[Tensor, Tensor, Tensor] | None:
        """``(mode_mean, mode_cov, mode_prob)`` of a multi-modal Gaussian prediction, else None."""
        if self.mode_mean is None or self.mode_cov is None or self.mode_prob is None:
            return None
        return self.mode_mean, self.mode_cov, self.mode_prob

    def most_probable(self, per_mode: Tensor) -> Tensor:
        """The most probable mode's slice of a per-mode tensor: [A, K, ...] -> [A, ...]."""
        if self.mode_prob is None:
            raise ValueError("most_probable needs a multi-modal prediction (mode_prob [A, K])")
        return _best_mode(per_mode, self.mode_prob)

    def detach(self) -> Prediction:
        """The scored fields, detached from the graph (what metrics keep); no loss, no extras."""
        fields = ("mean", "cov", "mode_mean", "mode_cov", "mode_prob", "samples")
        return Prediction(**{f: None if getattr(self, f) is None else getattr(self, f).detach() for f in fields})

    @classmethod
    def from_modes(
        cls,
        mode_mean: Tensor,
        mode_prob: Tensor,
        mode_cov: Tensor | None = None,
        *,
        samples: Tensor | None = None,
        extras: dict[str, Tensor] | None = None,
    ) -> Prediction:
        """Build a prediction whose point estimate is the most probable mode."""
        return cls(
            mean=_best_mode(mode_mean, mode_prob),
            cov=None if mode_cov is None else _best_mode(mode_cov, mode_prob),
            mode_mean=mode_mean,
            mode_cov=mode_cov,
            mode_prob=mode_prob,
            samples=samples,
            extras=extras,
        )


class TrajectoryModel(nn.Module, ABC):
    """What every model of the house is: a batch of the sample contract in, a :class:`Prediction` out.

    ``forward`` must not read the ground-truth future (``y``, ``fut_mask``).
    A model with no trainable parameters (CV, CA) may fit what it needs from
    the training split in :meth:`fit_offline` instead of being trained.
    """

    @abstractmethod
    def forward(self, batch) -> Prediction:
        """Predict every node of a PyG ``Batch``/``Data`` of the sample contract."""

    def loss(self, pred: Prediction, batch) -> Tensor | None:
        """The model's own training objective, or ``None`` for the house's
        (:func:`~trajpred.models.losses.prediction_loss`, chosen by the
        prediction's form). For a model whose objective is not a function of
        its prediction alone: a CVAE's ELBO reads the posterior over its
        latent, which ``forward`` leaves in ``pred.extras`` in training mode.
        """
        return None

    def fit_offline(self, batches: Iterable) -> None:
        """Fit a model without trainable parameters on the training batches (default: nothing to fit)."""
