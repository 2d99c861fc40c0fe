"""Masked training losses on predicted positions (DESIGN §3.6).

:func:`prediction_loss` picks the objective from the form of a
:class:`~trajpred.contract.Prediction` (point, Gaussian, mixture, or
the model's own); the others are its parts.

Each loss averages over the valid (agent, step) points only. Invalid points
are *selected out* before the loss is computed (not multiplied by 0), so a
degenerate covariance or a NaN at a masked point cannot leak into the loss or
its gradient. With no valid point the loss is 0 and still differentiable (zero
gradient), never ``0/0``.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import Tensor

from trajpred.distributions import det_2x2, gaussian_nll_2d
from trajpred.contract import Prediction, TrajectoryModel
from trajpred.errors import ConfigError


def _mean_valid(values: Tensor) -> Tensor:
    # values holds the valid points only; sum() of an empty selection is a 0 with grad_fn.
    return values.sum() / max(values.numel(), 1)


def _positions(target: Tensor) -> Tensor:
    # ``target`` may be the contract's ``y`` [A, T, 6]; its first two channels are x, y.
    return target[..., :2]


def beta_weights(cov: Tensor, beta: float) -> Tensor:
    r"""β-NLL's per-point weights of a 2-D Gaussian NLL, detached and normalised to mean 1.

    Seitzer et al., "On the Pitfalls of Heteroscedastic Uncertainty Estimation
    with Probabilistic Neural Networks" (ICLR 2022): each point's NLL is scaled
    by :math:`\operatorname{sg}(\sigma^{2\beta})`, so the mean's gradient
    :math:`w_i \Sigma_i^{-1}(\mu_i - y_i)` no longer falls with the variance
    (:math:`\beta = 1`: as MSE's for an isotropic :math:`\Sigma`). For a
    2x2 covariance :math:`\sigma^2` is the geometric mean variance
    :math:`\sqrt{\det \Sigma}`:

    .. math::
        w_i = \frac{\det(\Sigma_i)^{\beta/2}}{\frac1n \sum_j \det(\Sigma_j)^{\beta/2}}

    Normalised to mean 1 (a departure from the paper) so that β moves the
    weight between points only, not the NLL's weight against a point loss
    added to it.

    Shapes:
        cov: [P, 2, 2] (the valid points); returns: [P].
    """
    if beta == 0 or cov.shape[0] == 0:
        return cov.new_ones(cov.shape[:-2])
    w = det_2x2(cov.detach()).pow(beta / 2)
    return w / w.mean()


def masked_gaussian_nll(pred: Prediction, target: Tensor, mask: Tensor, *, beta: float = 0.0) -> Tensor:
    """Mean 2-D Gaussian NLL ``-log N(p | mean, cov)`` over valid points (nats).

    Args:
        pred: prediction with ``mean`` [A, T, 2] and ``cov`` [A, T, 2, 2].
        target: ground truth [A, T, >=2] (channels 0, 1 = x, y), e.g. ``batch.y``.
        mask: [A, T] bool, True where the ground truth exists (``fut_mask``).
        beta: > 0: each point's NLL weighted by :func:`beta_weights` (β-NLL);
            0: the plain mean.

    Returns:
        scalar.
    """
    if pred.cov is None:
        raise ValueError("masked_gaussian_nll needs a prediction with a covariance")
    m = mask.bool()
    err = _positions(target)[m] - pred.mean[m]
    cov = pred.cov[m]
    nll = gaussian_nll_2d(err, cov)
    return _mean_valid(beta_weights(cov, beta) * nll if beta else nll)


def masked_mse(pred: Prediction | Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean squared Euclidean position error ``||p_hat - p||^2`` over valid points (m^2).

    Args:
        pred: a prediction, or predicted positions [A, T, 2].
        target: [A, T, >=2]; mask: [A, T] bool.
    """
    mean = pred.mean if isinstance(pred, Prediction) else pred
    m = mask.bool()
    return _mean_valid((mean[m] - _positions(target)[m]).pow(2).sum(-1))


def masked_displacement(pred: Prediction | Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean Euclidean position error ``||p_hat - p||`` over valid points (m): ADE as a loss.

    MSE's minimiser is the conditional mean, ADE's the spatial median; on
    multi-modal futures (a pedestrian that may turn either way) the two differ,
    and a model scored by ADE is better trained on it. The gradient at a zero
    error is 0 (a subgradient), not NaN.

    Args:
        pred: a prediction, or predicted positions [A, T, 2].
        target: [A, T, >=2]; mask: [A, T] bool.
    """
    mean = pred.mean if isinstance(pred, Prediction) else pred
    m = mask.bool()
    return _mean_valid(torch.linalg.vector_norm(mean[m] - _positions(target)[m], dim=-1))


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


def _mode_fields(pred: Prediction, name: str) -> tuple[Tensor, Tensor]:
    if pred.mode_mean is None or pred.mode_prob is None:
        raise ValueError(f"{name} needs a multi-modal prediction (mode_mean [A, K, T, 2] and mode_prob [A, K])")
    return pred.mode_mean, pred.mode_prob


def _log_prob(mode_prob: Tensor) -> Tensor:
    # A mode whose probability underflowed to 0 must not give -inf (and NaN gradients).
    return mode_prob.clamp_min(1e-12).log()


def masked_wta(pred: Prediction, target: Tensor, mask: Tensor, *, squared: bool = True) -> Tensor:
    r"""Winner-takes-all loss of a multi-modal prediction (MTP-GO's warm-up; mmTransformer).

    For each agent ``a`` with a valid future step, the mode closest to the ground
    truth ``k* = argmin_k e_{a,k}``, ``e_{a,k} = mean over valid steps of
    ||mu_{a,k,t} - p_{a,t}||^2`` (``squared=False``: of ``||mu_{a,k,t} - p_{a,t}||``,
    the mode's ADE), is regressed and its probability is raised:

    .. math::
        \ell_a = e_{a,k^*} - \log \pi_{a,k^*}

    averaged over agents. Only the winning mode receives a regression gradient.

    Args:
        pred: prediction with ``mode_mean`` [A, K, T, 2] and ``mode_prob`` [A, K].
        target: [A, T, >=2]; mask: [A, T] bool.
        squared: the squared or the plain Euclidean error per point.

    Returns:
        scalar (m^2 + nats, or m + nats).
    """
    mode_mean, mode_prob = _mode_fields(pred, "masked_wta")
    m = mask.bool()
    agents = m.any(dim=1)
    m, mu, prob = m[agents], mode_mean[agents], mode_prob[agents]
    err = torch.where(m[:, None, :, None], mu - _positions(target)[agents][:, None], 0.0)  # masked points selected out
    dist = err.pow(2).sum(-1) if squared else torch.linalg.vector_norm(err, dim=-1)  # [A', K, T]; grad 0 at 0
    per_mode = dist.sum(-1) / m.sum(-1, keepdim=True)
    best = per_mode.detach().argmin(dim=1, keepdim=True)
    per_agent = per_mode.gather(1, best) - _log_prob(prob).gather(1, best)
    return _mean_valid(per_agent)


def masked_mixture_nll(pred: Prediction, target: Tensor, mask: Tensor) -> Tensor:
    r"""Per-step Gaussian-mixture NLL with weights fixed over the horizon (MTP-GO's objective).

    .. math::
        \ell_{a,t} = -\log \sum_k \pi_{a,k}\,
        \mathcal N(p_{a,t} \mid \mu_{a,k,t}, \Sigma_{a,k,t})

    averaged over the valid points, as :func:`masked_gaussian_nll` (with one
    mode the two are equal). MTP-GO's code (``losses.NLLMDNLoss``) scores each
    step's mixture, not the joint density of whole trajectories; a joint,
    trajectory-level mixture makes the mode posteriors nearly one-hot and its
    most probable mode over-confident.

    Args:
        pred: prediction with ``mode_mean`` [A, K, T, 2], ``mode_cov`` [A, K, T, 2, 2]
            and ``mode_prob`` [A, K].
        target: [A, T, >=2]; mask: [A, T] bool.

    Returns:
        scalar (nats per point).
    """
    mode_mean, mode_prob = _mode_fields(pred, "masked_mixture_nll")
    if pred.mode_cov is None:
        raise ValueError("masked_mixture_nll needs mode_cov [A, K, T, 2, 2]")
    m = mask.bool()
    # [A, T] valid points -> [P, K, ...]: masked points are selected out before any arithmetic
    agent, step = m.nonzero(as_tuple=True)
    mu = mode_mean[agent, :, step]  # [P, K, 2]
    cov = pred.mode_cov[agent, :, step]  # [P, K, 2, 2]
    err = mu - _positions(target)[agent, step][:, None]
    log_lik = _log_prob(mode_prob[agent]) - gaussian_nll_2d(err, cov)  # [P, K]
    return _mean_valid(-torch.logsumexp(log_lik, dim=1))


def _mean_detached(pred: Prediction) -> Prediction:
    """``pred`` with its mean (a mixture: its mode means) detached: an NLL of it trains the rest only."""
    if pred.mode_mean is not None:
        return dataclasses.replace(pred, mode_mean=pred.mode_mean.detach())
    return dataclasses.replace(pred, mean=pred.mean.detach())


def prediction_loss(
    pred: Prediction,
    target: Tensor,
    mask: Tensor,
    *,
    warmup: bool,
    point_loss: Callable[[Prediction, Tensor, Tensor], Tensor] = masked_mse,
    point_weight: float = 0.0,
    nll_trains_mean: bool = True,
    mode_point_weight: float = 0.0,
    nll_beta: float = 0.0,
    warmup_trains_cov: bool = False,
) -> Tensor:
    """The training objective for a prediction of any form.

    - multi-modal (``mode_mean``/``mode_prob``): :func:`masked_wta` during the
      warm-up or without ``mode_cov``, else :func:`masked_mixture_nll`
      (MTP-GO's schedule and objective), plus ``mode_point_weight`` x the
      winner-takes-all ADE (:func:`masked_wta`, ``squared=False``). The
      winner is regressed with the point loss's error: its ADE when
      ``point_loss`` is :func:`masked_displacement`, else its squared error.
    - uni-modal: ``point_loss`` during the warm-up (with
      ``warmup_trains_cov``, plus the NLL of the detached mean) or without
      ``cov``, else :func:`masked_gaussian_nll`.

    Args:
        pred: the model's prediction.
        target: [A, T, >=2] (e.g. ``batch.y``); mask: [A, T] bool (``fut_mask``).
        warmup: True in the warm-up epochs.
        point_loss: the warm-up loss of a uni-modal prediction; for a
            multi-modal one it picks the winner-takes-all error (plain for
            :func:`masked_displacement`, squared otherwise).
        point_weight: after the warm-up, a uni-modal Gaussian prediction's loss
            is ``NLL + point_weight * point_loss``: the NLL alone can buy
            likelihood with a wider covariance instead of a better mean.
        nll_trains_mean: ``False``: the NLL sees the mean detached, so no NLL
            gradient reaches the parameters through the mean (only through the
            covariance) and the mean is fitted by the point loss alone: the
            NLL's pull towards the conditional mean, away from the point
            loss's minimiser, is cut (cf. Seitzer et al., "On the Pitfalls of
            Heteroscedastic Uncertainty Estimation", 2022). For a mixture,
            the mode means are detached in its NLL (the mode probabilities
            and covariances still get its gradient).
        mode_point_weight: after the warm-up, a mixture's loss is
            ``NLL + mode_point_weight * WTA ADE``: the mixture NLL alone lets a
            mode's mean drift where a wide covariance pays for it (model study
            s18b); 0: MTP-GO's objective.
        nll_beta: > 0: a uni-modal Gaussian NLL weights its points as β-NLL
            does (:func:`beta_weights`): the mean's fit is spread over the
            horizon more evenly than the NLL's, which weighs the early,
            narrow steps most. A mixture's NLL has no such weighting here:
            it raises a :class:`~trajpred.errors.ConfigError`.
        warmup_trains_cov: the warm-up's loss also has the NLL of the
            detached mean(s) (as with ``nll_trains_mean=False``), so the
            covariance (or a mixture's covariances and probabilities) is fitted
            to the point loss's errors before the NLL reaches the mean, and a
            checkpoint kept from the warm-up has a trained covariance (cf.
            Skafte et al., "Reliable training and estimation of variance
            networks", NeurIPS 2019: the mean first, then the variance). Model
            study s25: on ETH/UCY it left the ADE as it was and improved the
            ANLL; the first NLL epoch's rise in validation ADE stayed, so that
            rise is not a start-up shock of the covariance. ``False``: the
            point loss alone (MTP-GO's schedule). No effect on a prediction
            without a covariance.
    """
    if pred.mode_mean is not None:
        if nll_beta:
            raise ConfigError(f"system.nll_beta={nll_beta}: β-NLL weights a uni-modal Gaussian NLL; this prediction "
                              "is a mixture (model.n_modes > 1): set system.nll_beta=0")
        if warmup or pred.mode_cov is None:
            # the same error as a uni-modal row's warm-up: ADE trains ADE-scored modes as it does single means
            wta = masked_wta(pred, target, mask, squared=point_loss is not masked_displacement)
            if warmup_trains_cov and pred.mode_cov is not None:
                return wta + masked_mixture_nll(_mean_detached(pred), target, mask)
            return wta
        nll = masked_mixture_nll(pred if nll_trains_mean else _mean_detached(pred), target, mask)
        return nll + mode_point_weight * masked_wta(pred, target, mask, squared=False) if mode_point_weight else nll
    if pred.cov is None:
        return point_loss(pred, target, mask)
    if warmup:
        point = point_loss(pred, target, mask)
        if not warmup_trains_cov:
            return point
        return point + masked_gaussian_nll(_mean_detached(pred), target, mask, beta=nll_beta)
    nll = masked_gaussian_nll(pred if nll_trains_mean else _mean_detached(pred), target, mask, beta=nll_beta)
    return nll + point_weight * point_loss(pred, target, mask) if point_weight else nll


def model_loss(model, pred: Prediction, batch, **objective) -> Tensor:
    """The training loss of ``model``'s prediction ``pred`` of ``batch``.

    The model's own objective (:meth:`~trajpred.contract.TrajectoryModel.loss`)
    when it has one, else :func:`prediction_loss` of the ground truth with
    ``objective`` (``warmup``, ``point_loss``, ...). One function for the
    Lightning system and the benchmarks, so both train the same objective.
    """
    own = model.loss(pred, batch) if isinstance(model, TrajectoryModel) else None
    if own is not None:
        return own
    return prediction_loss(pred, batch.y, batch.fut_mask, **objective)
