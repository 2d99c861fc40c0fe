"""The names of the paper's six metrics, in its column order (torch-free, so reports import it cheaply).

All are lower-is-better. :mod:`trajpred.metrics` builds the torchmetrics under
these keys; tables, records and the paper's printed values use the same keys.
"""
from __future__ import annotations

#: Metrics that need positions only.
POINT_METRICS: tuple[str, ...] = ("ADE", "FDE", "MR", "APDE")
#: Metrics that need a predictive density (covariance, mixture or samples).
NLL_METRICS: tuple[str, ...] = ("ANLL", "FNLL")
#: All six, in the paper's column order.
METRICS: tuple[str, ...] = POINT_METRICS + NLL_METRICS
