"""Functional core of the paper's metrics (DESIGN §4, paper eqs. 18-22).

Every metric is split torchmetrics-style into

* ``_<name>_update(...) -> (sum, count)``: the sum of a per-agent quantity over
  the *scored* agents of one batch and the number of scored agents, and
* ``_<name>_compute(sum, count)``: ``sum / count`` (NaN when ``count == 0``),

so that the classes in :mod:`trajpred.metrics.displacement` and
:mod:`trajpred.metrics.nll` only hold sums and counts, which are exact under
accumulation over many batches and under distributed ``sum`` reduction. The
public one-shot functions (:func:`ade`, :func:`fde`, ...) are
``_compute(*_update(...))``.

Conventions shared by all metrics:

* An agent is *scored* iff it has at least one valid future step
  (``mask[a].any()``); an agent with no valid step contributes nothing, neither
  to the sum nor to the count.
* The *last valid step* of an agent is the largest ``k`` with ``mask[a, k]``
  (agents may enter late and leave early; gaps are allowed).
* Per-agent averages run over that agent's valid steps only, then agents are
  averaged with equal weight.
* Values at masked steps are never read: they may be NaN/inf/garbage (e.g. a
  zero covariance at a padded step) without affecting the result or gradients.
* Per-agent quantities are computed in float64; sums are float64, counts int64.

Shapes:
    pred: [A, T, 2] predicted positions (m).
    target: [A, T, 2] ground-truth positions (m).
    mask: [A, T] bool, True where the ground truth at that step is valid.
    cov: [A, T, 2, 2] position covariance of ``pred`` (m^2), symmetric
        positive definite at valid steps.
"""
from __future__ import annotations

import math

import torch
from torch import Tensor

from trajpred.distributions import gaussian_nll_2d, kde_nll_2d, mixture_nll_2d

__all__ = [
    "ade",
    "fde",
    "miss_rate",
    "apde",
    "anll",
    "fnll",
]


# --------------------------------------------------------------------------- #
# input checks and shared helpers
# --------------------------------------------------------------------------- #
def _check_inputs(name: str, pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None = None,
                  need_cov: bool = False) -> None:
    """Raise ``ValueError`` with a message naming ``name`` if shapes/dtypes are wrong."""
    for arg, val in (("pred", pred), ("target", target), ("mask", mask)):
        if not isinstance(val, Tensor):
            raise ValueError(f"{name}: `{arg}` must be a torch.Tensor, got {type(val).__name__}")
    if pred.dim() != 3 or pred.shape[-1] != 2:
        raise ValueError(f"{name}: `pred` must have shape [A, T, 2], got {list(pred.shape)}")
    if not pred.is_floating_point():
        raise ValueError(f"{name}: `pred` must be a floating-point tensor, got {pred.dtype}")
    if target.shape != pred.shape:
        raise ValueError(
            f"{name}: `target` must have the shape of `pred` [A, T, 2] = {list(pred.shape)}, "
            f"got {list(target.shape)}"
        )
    if not target.is_floating_point():
        raise ValueError(f"{name}: `target` must be a floating-point tensor, got {target.dtype}")
    if mask.shape != pred.shape[:2]:
        raise ValueError(
            f"{name}: `mask` must have shape [A, T] = {list(pred.shape[:2])}, got {list(mask.shape)}"
        )
    if mask.dtype != torch.bool:
        raise ValueError(f"{name}: `mask` must be a bool tensor (True = valid step), got {mask.dtype}")
    if cov is None:
        if need_cov:
            raise ValueError(
                f"{name} needs a covariance [A, T, 2, 2]; the model returned none (cov=None). "
                "A point predictor can only be scored with the point metrics ADE, FDE, MR, APDE "
                "(see trajpred.metrics.POINT_METRICS)."
            )
        return
    if not isinstance(cov, Tensor):
        raise ValueError(f"{name}: `cov` must be a torch.Tensor or None, got {type(cov).__name__}")
    want = (*pred.shape[:2], 2, 2)
    if tuple(cov.shape) != want:
        raise ValueError(f"{name}: `cov` must have shape [A, T, 2, 2] = {list(want)}, got {list(cov.shape)}")
    if not cov.is_floating_point():
        raise ValueError(f"{name}: `cov` must be a floating-point tensor, got {cov.dtype}")


def _masked_errors(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """``pred - target`` in float64, set to 0 at masked steps (so NaN padding cannot leak). [A, T, 2]"""
    m = mask.unsqueeze(-1)
    p = torch.where(m, pred.to(torch.float64), 0.0)
    t = torch.where(m, target.to(torch.float64), 0.0)
    return p - t


def _norm2(v: Tensor) -> Tensor:
    """Euclidean norm over the last dim, float64. Gradient is finite at 0 (subgradient 0)."""
    return torch.linalg.vector_norm(v, dim=-1)


def _last_valid(mask: Tensor) -> tuple[Tensor, Tensor]:
    """Index of each agent's last valid step and which agents are scored.

    Returns:
        last: [A] long, last valid step (0 for unscored agents; never read for them).
        scored: [A] bool, ``mask.any(dim=1)``.
    """
    steps = torch.arange(mask.shape[1], device=mask.device)
    last = torch.where(mask, steps, -1).amax(dim=1) if mask.shape[1] > 0 else \
        torch.full((mask.shape[0],), -1, dtype=torch.long, device=mask.device)
    scored = last >= 0
    return last.clamp(min=0), scored


def _per_agent_mean(values: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    """Mean of ``values`` [A, T] over each agent's valid steps, summed over scored agents.

    Returns ``(sum over scored agents of the per-agent mean, number of scored agents)``.
    """
    n_valid = mask.sum(dim=1)
    scored = n_valid > 0
    per_step = torch.where(mask, values, 0.0)
    per_agent = per_step.sum(dim=1) / n_valid.clamp(min=1).to(torch.float64)
    total = torch.where(scored, per_agent, 0.0).sum()
    return total, scored.sum()


def _at_last(values: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    """``values`` [A, T] at each agent's last valid step: ``(per-agent values [A], scored [A])``."""
    last, scored = _last_valid(mask)
    if values.shape[1] == 0:
        return values.new_zeros(values.shape[0]), scored
    picked = values.gather(1, last.unsqueeze(1)).squeeze(1)
    return torch.where(scored, picked, 0.0), scored


def _mean_compute(total: Tensor, count: Tensor) -> Tensor:
    """``total / count``; NaN (float64) when ``count == 0`` (nothing scored)."""
    # torch.where instead of ``if count == 0`` keeps compute free of a host sync.
    total = total.to(torch.float64)
    count = count.to(device=total.device, dtype=torch.float64)
    return torch.where(count > 0, total / count.clamp(min=1.0), math.nan)


def _nll_steps(pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor) -> Tensor:
    """Per-step 2-D Gaussian NLL in float64 [A, T]; masked steps use a unit covariance (value unused)."""
    err = _masked_errors(pred, target, mask)
    eye = torch.eye(2, dtype=torch.float64, device=cov.device)
    cov64 = torch.where(mask[..., None, None], cov.to(torch.float64), eye)
    return gaussian_nll_2d(err, cov64)


# --------------------------------------------------------------------------- #
# ADE (eq. 18)
# --------------------------------------------------------------------------- #
def _ade_update(pred: Tensor, target: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    """Sum over scored agents of the mean valid-step displacement, and the number of scored agents."""
    _check_inputs("ADE", pred, target, mask)
    dist = _norm2(_masked_errors(pred, target, mask))
    return _per_agent_mean(dist, mask)


def _ade_compute(sum_ade: Tensor, count_ade: Tensor) -> Tensor:
    return _mean_compute(sum_ade, count_ade)


def ade(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Average displacement error (DESIGN §4, eq. 18); NaN if no agent is scored."""
    return _ade_compute(*_ade_update(pred, target, mask))


# --------------------------------------------------------------------------- #
# FDE (eq. 19) and MR
# --------------------------------------------------------------------------- #
def _fde_per_agent(pred: Tensor, target: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    dist = _norm2(_masked_errors(pred, target, mask))
    return _at_last(dist, mask)


def _fde_update(pred: Tensor, target: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    """Sum over scored agents of the displacement at the last valid step, and the number of scored agents."""
    _check_inputs("FDE", pred, target, mask)
    fde_a, scored = _fde_per_agent(pred, target, mask)
    return fde_a.sum(), scored.sum()


def _fde_compute(sum_fde: Tensor, count_fde: Tensor) -> Tensor:
    return _mean_compute(sum_fde, count_fde)


def fde(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Final displacement error (DESIGN §4, eq. 19); NaN if no agent is scored."""
    return _fde_compute(*_fde_update(pred, target, mask))


def _check_threshold(threshold: float) -> float:
    try:
        thr = float(threshold)
    except (TypeError, ValueError):
        raise ValueError(f"MR: `threshold` must be a positive number of metres, got {threshold!r}") from None
    if not math.isfinite(thr) or thr <= 0.0:
        raise ValueError(f"MR: `threshold` must be a positive finite number of metres, got {threshold!r}")
    return thr


def _miss_rate_update(pred: Tensor, target: Tensor, mask: Tensor, threshold: float = 2.0) -> tuple[Tensor, Tensor]:
    """Number of scored agents with FDE > ``threshold``, and the number of scored agents."""
    _check_inputs("MR", pred, target, mask)
    thr = _check_threshold(threshold)
    fde_a, scored = _fde_per_agent(pred, target, mask)
    misses = (scored & (fde_a > thr)).sum()
    return misses, scored.sum()


def _miss_rate_compute(sum_mr: Tensor, count_mr: Tensor) -> Tensor:
    return _mean_compute(sum_mr, count_mr)


def miss_rate(pred: Tensor, target: Tensor, mask: Tensor, threshold: float = 2.0) -> Tensor:
    """Miss rate: fraction of scored agents with FDE > ``threshold`` m (DESIGN §4); NaN if none scored."""
    return _miss_rate_compute(*_miss_rate_update(pred, target, mask, threshold))


# --------------------------------------------------------------------------- #
# APDE (eq. 20)
# --------------------------------------------------------------------------- #
def _apde_update(pred: Tensor, target: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    """Sum over scored agents of the mean distance from each valid predicted point to the
    nearest *valid* ground-truth point of the same agent, and the number of scored agents.

    Memory is O(A * T^2) (all pairwise distances within an agent's horizon).
    """
    _check_inputs("APDE", pred, target, mask)
    m = mask.unsqueeze(-1)
    p = torch.where(m, pred.to(torch.float64), 0.0)
    t = torch.where(m, target.to(torch.float64), 0.0)
    pair = _norm2(p.unsqueeze(2) - t.unsqueeze(1))  # [A, T_pred, T_gt]
    pair = torch.where(mask.unsqueeze(1), pair, math.inf)  # invalid GT points are never the nearest
    if pair.shape[-1] == 0:
        nearest = pair.new_zeros(pair.shape[:2])
    else:
        nearest = pair.amin(dim=-1)  # [A, T]; inf only for unscored agents, removed below
    return _per_agent_mean(torch.where(mask, nearest, 0.0), mask)


def _apde_compute(sum_apde: Tensor, count_apde: Tensor) -> Tensor:
    return _mean_compute(sum_apde, count_apde)


def apde(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Average path displacement error (DESIGN §4, eq. 20); NaN if no agent is scored."""
    return _apde_compute(*_apde_update(pred, target, mask))


# --------------------------------------------------------------------------- #
# ANLL (eq. 21) and FNLL (eq. 22)
# --------------------------------------------------------------------------- #
def _check_samples(name: str, pred: Tensor, samples: Tensor) -> None:
    if not isinstance(samples, Tensor) or not samples.is_floating_point():
        raise ValueError(f"{name}: `samples` must be a floating-point torch.Tensor [A, S, T, 2] or None")
    a, t = pred.shape[:2]
    if samples.dim() != 4 or samples.shape[0] != a or samples.shape[2:] != (t, 2) or samples.shape[1] < 2:
        raise ValueError(
            f"{name}: `samples` must have shape [A, S, T, 2] = [{a}, S, {t}, 2] with S >= 2, got {list(samples.shape)}"
        )


def _check_mixture(name: str, pred: Tensor, mixture: tuple[Tensor, Tensor, Tensor]) -> None:
    try:
        mean, cov, prob = mixture
    except (TypeError, ValueError):
        raise ValueError(f"{name}: `mixture` must be (mode_mean, mode_cov, mode_prob) or None") from None
    a, t = pred.shape[:2]
    k = prob.shape[-1] if isinstance(prob, Tensor) and prob.dim() == 2 else -1
    if (not all(isinstance(v, Tensor) for v in mixture) or prob.shape[0] != a or tuple(mean.shape) != (a, k, t, 2)
            or tuple(cov.shape) != (a, k, t, 2, 2)):
        raise ValueError(
            f"{name}: `mixture` must be (mode_mean [A, K, T, 2], mode_cov [A, K, T, 2, 2], mode_prob [A, K]) with "
            f"A, T = {a}, {t}; got {[list(v.shape) if isinstance(v, Tensor) else type(v).__name__ for v in mixture]}"
        )


def _density_nll_steps(name: str, pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None,
                       samples: Tensor | None, mixture: tuple[Tensor, Tensor, Tensor] | None = None) -> Tensor:
    """Per-step NLL [A, T]: a KDE over ``samples`` when given, else the Gaussian ``mixture``
    when given, else the Gaussian of ``(pred, cov)``."""
    if samples is None and mixture is None:
        _check_inputs(name, pred, target, mask, cov, need_cov=True)
        return _nll_steps(pred, target, mask, cov)
    if samples is None:
        _check_inputs(name, pred, target, mask, cov)
        _check_mixture(name, pred, mixture)
        mean, mcov, prob = mixture
        valid = mask[:, None, :, None]
        eye = torch.eye(2, dtype=torch.float64, device=mcov.device)
        safe_mean = torch.where(valid, mean.to(torch.float64), 0.0)  # masked steps: finite, never read
        safe_cov = torch.where(valid[..., None], mcov.to(torch.float64), eye)
        gt = torch.where(mask[..., None], target.to(torch.float64), 0.0)
        return mixture_nll_2d(safe_mean, safe_cov, prob, gt)
    _check_inputs(name, pred, target, mask, cov)
    _check_samples(name, pred, samples)
    m = mask[:, None, :, None]
    safe = torch.where(m, samples.to(torch.float64), 0.0)  # masked steps: finite, never read
    gt = torch.where(mask[..., None], target.to(torch.float64), 0.0)
    return kde_nll_2d(safe, gt)


def _anll_update(pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None,
                 samples: Tensor | None = None, mixture: tuple[Tensor, Tensor, Tensor] | None = None
                 ) -> tuple[Tensor, Tensor]:
    """Sum over scored agents of the mean valid-step NLL (Gaussian, mixture, or KDE over
    ``samples``), and the number of scored agents."""
    return _per_agent_mean(_density_nll_steps("ANLL", pred, target, mask, cov, samples, mixture), mask)


def _anll_compute(sum_anll: Tensor, count_anll: Tensor) -> Tensor:
    return _mean_compute(sum_anll, count_anll)


def anll(pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None, samples: Tensor | None = None,
         mixture: tuple[Tensor, Tensor, Tensor] | None = None) -> Tensor:
    """Average negative log-likelihood in nats (DESIGN §4, eq. 21); NaN if no agent is scored."""
    return _anll_compute(*_anll_update(pred, target, mask, cov, samples, mixture))


def _fnll_update(pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None,
                 samples: Tensor | None = None, mixture: tuple[Tensor, Tensor, Tensor] | None = None
                 ) -> tuple[Tensor, Tensor]:
    """Sum over scored agents of the NLL (Gaussian, mixture, or KDE over ``samples``) at the
    last valid step, and the number of scored agents."""
    nll_a, scored = _at_last(_density_nll_steps("FNLL", pred, target, mask, cov, samples, mixture), mask)
    return nll_a.sum(), scored.sum()


def _fnll_compute(sum_fnll: Tensor, count_fnll: Tensor) -> Tensor:
    return _mean_compute(sum_fnll, count_fnll)


def fnll(pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None, samples: Tensor | None = None,
         mixture: tuple[Tensor, Tensor, Tensor] | None = None) -> Tensor:
    """Final negative log-likelihood in nats (DESIGN §4, eq. 22); NaN if no agent is scored."""
    return _fnll_compute(*_fnll_update(pred, target, mask, cov, samples, mixture))
