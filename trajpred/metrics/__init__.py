"""The paper's six metrics as torchmetrics (DESIGN §4, paper eqs. 18-22).

Point metrics (positions only): :class:`ADE`, :class:`FDE`, :class:`MissRate`,
:class:`APDE`. Probabilistic metrics (need ``cov``): :class:`ANLL`, :class:`FNLL`.
Every metric's ``update(pred, target, mask)`` takes a model's
:class:`~trajpred.contract.Prediction` (or its mean [A, T, 2] with
``cov``/``samples``/``mixture`` keywords), ``target`` [A, T, 2] and ``mask``
[A, T] bool, and reads what it needs; ``compute()`` returns a float64 scalar,
NaN when nothing was scored. The functional forms live in
:mod:`trajpred.metrics.functional`, the densities in :mod:`trajpred.distributions`.

Example::

    metrics = paper_metrics()              # MetricCollection, keys ADE FDE MR APDE ANLL FNLL
    metrics.update(pred, target, mask)     # pred: the model's Prediction
    metrics.compute()                      # {"ADE": tensor(...), ...}
"""
from __future__ import annotations

from torchmetrics import MetricCollection

from trajpred.metric_names import METRICS, NLL_METRICS, POINT_METRICS
from trajpred.metrics.displacement import ADE, APDE, FDE, MissRate
from trajpred.distributions import gaussian_nll_2d, kde_nll_2d, mixture_nll_2d
from trajpred.metrics.nll import ANLL, FNLL



def paper_metrics(miss_threshold: float = 2.0, *, include_nll: bool = True) -> MetricCollection:
    """The paper's metric set (Table 1 columns) as one :class:`~torchmetrics.MetricCollection`.

    Built with ``compute_groups=False`` (and every metric has state names of its own),
    so torchmetrics never merges two metrics whose states happen to look equal.

    Args:
        miss_threshold: MR threshold in metres (default 2 m, as in the paper).
        include_nll: include ANLL/FNLL (default). Pass ``False`` for a point
            predictor that returns no covariance; the collection then holds
            :data:`POINT_METRICS` only.

    Returns:
        A collection with keys ``"ADE", "FDE", "MR", "APDE"`` (+ ``"ANLL", "FNLL"``);
        call ``update(pred, target, mask, cov=cov)``.
    """
    build = {"ADE": ADE, "FDE": FDE, "MR": lambda: MissRate(threshold=miss_threshold), "APDE": APDE,
             "ANLL": ANLL, "FNLL": FNLL}
    names = METRICS if include_nll else POINT_METRICS
    return MetricCollection({name: build[name]() for name in names}, compute_groups=False)


__all__ = [
    "ADE",
    "FDE",
    "MissRate",
    "APDE",
    "ANLL",
    "FNLL",
    "METRICS",
    "POINT_METRICS",
    "NLL_METRICS",
    "paper_metrics",
    "gaussian_nll_2d",
    "kde_nll_2d",
    "mixture_nll_2d",
]
