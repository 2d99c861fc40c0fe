"""Shared machinery of the paper's metrics: a per-agent mean held as (sum, count)."""
from __future__ import annotations

from typing import Any, ClassVar

import torch
from torch import Tensor
from torchmetrics import Metric

from trajpred.contract import Prediction
from trajpred.metrics.functional import _mean_compute


class _AgentMeanMetric(Metric):
    """Mean over scored agents of a per-agent quantity, kept as two summed states.

    Subclasses set ``_key`` (state names become ``sum_<key>`` / ``count_<key>``, unique
    per metric so a :class:`~torchmetrics.MetricCollection` never merges two metrics
    into one compute group) and implement :meth:`_batch` returning ``(sum, count)``.

    ``compute()`` returns a float64 scalar, NaN when no agent was scored.
    """

    _key: ClassVar[str]
    _sum_dtype: ClassVar[torch.dtype] = torch.float64

    #: ANLL/FNLL: a prediction without a density is not scored by it (point predictors).
    needs_density: ClassVar[bool] = False
    full_state_update: bool = False
    higher_is_better: bool = False
    plot_lower_bound: float | None = 0.0

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.add_state(self._sum_name, default=torch.tensor(0, dtype=self._sum_dtype), dist_reduce_fx="sum")
        self.add_state(self._count_name, default=torch.tensor(0, dtype=torch.long), dist_reduce_fx="sum")

    @property
    def _sum_name(self) -> str:
        return f"sum_{self._key}"

    @property
    def _count_name(self) -> str:
        return f"count_{self._key}"

    def _batch(self, pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None,
               samples: Tensor | None, mixture: tuple[Tensor, Tensor, Tensor] | None) -> tuple[Tensor, Tensor]:
        raise NotImplementedError

    def update(self, pred: Prediction | Tensor, target: Tensor, mask: Tensor, cov: Tensor | None = None,
               samples: Tensor | None = None, mixture: tuple[Tensor, Tensor, Tensor] | None = None) -> None:
        """Accumulate one batch (see the class docstring for shapes).

        ``pred`` is a model's :class:`~trajpred.contract.Prediction` (each metric
        reads what it needs: the mean, and for ANLL/FNLL the samples, else the
        mixture, else the covariance), or the predicted positions with the
        density given as ``cov``/``samples``/``mixture``. A density metric given
        a prediction without any density skips the batch (``compute`` stays NaN).
        """
        if isinstance(pred, Prediction):
            pred, cov, samples, mixture = pred.mean, pred.cov, pred.samples, pred.mixture
            if self.needs_density and cov is None and samples is None and mixture is None:
                return
        total, count = self._batch(pred, target, mask, cov, samples, mixture)
        s, c = getattr(self, self._sum_name), getattr(self, self._count_name)
        # torchmetrics runs update under ``set_grad_enabled(self._enable_grad)``, so no detach here.
        setattr(self, self._sum_name, s + total.to(device=s.device, dtype=s.dtype))
        setattr(self, self._count_name, c + count.to(device=c.device, dtype=c.dtype))

    def compute(self) -> Tensor:
        """Mean over all scored agents seen since the last reset; NaN if none was scored."""
        return _mean_compute(getattr(self, self._sum_name), getattr(self, self._count_name))
