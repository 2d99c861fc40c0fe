"""Probabilistic metrics of the paper: ANLL, FNLL (DESIGN §4, paper eqs. 21-22), in nats."""
from __future__ import annotations

from torch import Tensor

from trajpred.metrics._base import _AgentMeanMetric
from trajpred.metrics.functional import _anll_update, _fnll_update


class ANLL(_AgentMeanMetric):
    r"""Average negative log-likelihood (DESIGN §4, paper eq. 21), in nats.

    With the 2-D Gaussian NLL
    :math:`\ell(e, P) = \log 2\pi + \tfrac12 \log\det P + \tfrac12 e^\top P^{-1} e`
    (:func:`~trajpred.metrics.functional.gaussian_nll_2d`, evaluated in float64):

    .. math::
        \mathrm{ANLL}_a = \frac{1}{|K_a|} \sum_{k \in K_a}
        \ell(p_{a,k} - \hat p_{a,k},\, P_{a,k}),
        \qquad \mathrm{ANLL} = \frac{1}{|S|} \sum_{a \in S} \mathrm{ANLL}_a

    over scored agents :math:`S` (at least one valid step). Lower is better; it can
    be negative. States ``sum_anll``, ``count_anll`` (``dist_reduce_fx="sum"``).

    Args:
        **kwargs: forwarded to :class:`torchmetrics.Metric`.

    Raises:
        ValueError: in ``update`` if both ``cov`` and ``samples`` are None or any shape is wrong.

    Shapes:
        - ``pred``: [A, T, 2] predicted mean positions (m).
        - ``target``: [A, T, 2] ground-truth positions (m).
        - ``mask``: [A, T] bool, True where the ground truth is valid; values of
          ``pred``/``target``/``cov`` at masked steps are never read (a zero or NaN
          covariance there is harmless).
        - ``cov``: [A, T, 2, 2] position covariance (m^2), symmetric positive definite
          at valid steps. Required: ``None`` raises ``ValueError``. A covariance that
          is not positive definite at a valid step gives NaN/inf (not clipped).
        - ``samples``: [A, S, T, 2] or None: draws from a sampling-based model's
          predictive distribution; when given, :math:`\ell` is the NLL of a Gaussian
          kernel density estimate over them
          (:func:`~trajpred.metrics.functional.kde_nll_2d`) and ``cov`` is not needed.
        - ``mixture``: ``(mode_mean [A, K, T, 2], mode_cov [A, K, T, 2, 2], mode_prob [A, K])``
          or None: a multi-modal model's Gaussian mixture; when given (and no
          ``samples``), :math:`\ell` is its per-step mixture NLL
          (:func:`~trajpred.metrics.functional.mixture_nll_2d`, MTP-GO's protocol).
        - ``compute()``: float64 scalar; NaN when no agent was scored.
    """

    _key = "anll"
    needs_density = True
    is_differentiable = True
    plot_lower_bound = None

    def _batch(self, pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None,
               samples: Tensor | None, mixture: tuple[Tensor, Tensor, Tensor] | None) -> tuple[Tensor, Tensor]:
        return _anll_update(pred, target, mask, cov, samples, mixture)


class FNLL(_AgentMeanMetric):
    r"""Final negative log-likelihood (DESIGN §4, paper eq. 22), in nats.

    The 2-D Gaussian NLL at each scored agent's *last valid* step :math:`k_a`:

    .. math::
        \mathrm{FNLL} = \frac{1}{|S|} \sum_{a \in S} \ell(p_{a,k_a} - \hat p_{a,k_a},\, P_{a,k_a})

    States ``sum_fnll``, ``count_fnll`` (``dist_reduce_fx="sum"``).

    Args:
        **kwargs: forwarded to :class:`torchmetrics.Metric`.

    Raises:
        ValueError: in ``update`` if both ``cov`` and ``samples`` are None or any shape is wrong.

    Shapes:
        - ``pred``: [A, T, 2] predicted mean positions (m).
        - ``target``: [A, T, 2] ground-truth positions (m).
        - ``mask``: [A, T] bool, True where the ground truth is valid; values of
          ``pred``/``target``/``cov`` at masked steps are never read (a zero or NaN
          covariance there is harmless).
        - ``cov``: [A, T, 2, 2] position covariance (m^2), symmetric positive definite
          at valid steps. Required: ``None`` raises ``ValueError``. A covariance that
          is not positive definite at a valid step gives NaN/inf (not clipped).
        - ``samples``: [A, S, T, 2] or None: draws from a sampling-based model's
          predictive distribution; when given, :math:`\ell` is the NLL of a Gaussian
          kernel density estimate over them
          (:func:`~trajpred.metrics.functional.kde_nll_2d`) and ``cov`` is not needed.
        - ``mixture``: ``(mode_mean [A, K, T, 2], mode_cov [A, K, T, 2, 2], mode_prob [A, K])``
          or None: a multi-modal model's Gaussian mixture; when given (and no
          ``samples``), :math:`\ell` is its per-step mixture NLL
          (:func:`~trajpred.metrics.functional.mixture_nll_2d`, MTP-GO's protocol).
        - ``compute()``: float64 scalar; NaN when no agent was scored.
    """

    _key = "fnll"
    needs_density = True
    is_differentiable = True
    plot_lower_bound = None

    def _batch(self, pred: Tensor, target: Tensor, mask: Tensor, cov: Tensor | None,
               samples: Tensor | None, mixture: tuple[Tensor, Tensor, Tensor] | None) -> tuple[Tensor, Tensor]:
        return _fnll_update(pred, target, mask, cov, samples, mixture)
