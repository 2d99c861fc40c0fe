"""2-D Gaussian, Gaussian-mixture and kernel-density negative log-likelihoods.

One place for the densities that the training losses (:mod:`trajpred.models.losses`,
Trajectron++'s ELBO) and the metrics (ANLL, FNLL) both evaluate, so models
never import metrics.
"""
from __future__ import annotations

import math

import torch
from torch import Tensor

_LOG_2PI = math.log(2.0 * math.pi)


def det_2x2(cov: Tensor) -> Tensor:
    """``det P`` of symmetric 2x2 matrices ``cov`` [..., 2, 2] -> [...], in closed form."""
    return cov[..., 0, 0] * cov[..., 1, 1] - cov[..., 0, 1] * cov[..., 0, 1]


def gaussian_nll_2d(err: Tensor, cov: Tensor) -> Tensor:
    """Negative log density of a 2-D Gaussian at ``err = x - mean``.

    ``-log N(x | mean, P) = log(2 pi) + 0.5 log det P + 0.5 err^T P^-1 err``

    Computed in closed form for 2x2 matrices (no batched ``inverse`` call).

    Shapes:
        err: [..., 2]; cov: [..., 2, 2] symmetric positive definite.
        returns: [...]
    """
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = det_2x2(cov)
    ex, ey = err[..., 0], err[..., 1]
    maha = (c * ex * ex - 2.0 * b * ex * ey + a * ey * ey) / det
    return _LOG_2PI + 0.5 * torch.log(det) + 0.5 * maha


#: Floor added to a KDE bandwidth (m^2, a 1 cm kernel): identical samples still give a density.
KDE_MIN_BANDWIDTH = 1e-4


def kde_nll_2d(samples: Tensor, target: Tensor) -> Tensor:
    r"""Negative log density at ``target`` of a Gaussian kernel density estimate over samples.

    Per agent and step, the S samples :math:`s_i` get Gaussian kernels with
    Scott's-rule bandwidth :math:`H = S^{-1/3}\,\hat\Sigma + \epsilon I`
    (:math:`\hat\Sigma` the unbiased sample covariance, the factor
    :math:`S^{-2/(d+4)}` for d = 2, as ``scipy.stats.gaussian_kde``;
    :math:`\epsilon` = :data:`KDE_MIN_BANDWIDTH`):

    .. math::
        -\log \hat p(x) = -\log \frac{1}{S} \sum_i \mathcal N(x \mid s_i, H)

    This is how the seed paper scores Trajectron++'s NLL (Trajectron++'s own
    protocol). Evaluated in float64.

    Shapes:
        samples: [A, S, T, 2] with S >= 2; target: [A, T, 2]. returns: [A, T].
    """
    s = samples.to(torch.float64)
    n = s.shape[1]
    dev = s - s.mean(dim=1, keepdim=True)
    cov = torch.einsum("astj,astk->atjk", dev, dev) / (n - 1)
    eye = torch.eye(2, dtype=torch.float64, device=s.device)
    bandwidth = cov * n ** (-1.0 / 3.0) + KDE_MIN_BANDWIDTH * eye
    err = target.to(torch.float64)[:, None] - s
    log_kernel = -gaussian_nll_2d(err, bandwidth[:, None].expand(-1, n, -1, -1, -1))
    return math.log(n) - torch.logsumexp(log_kernel, dim=1)


def mixture_nll_2d(mode_mean: Tensor, mode_cov: Tensor, mode_prob: Tensor, target: Tensor) -> Tensor:
    r"""Negative log density at ``target`` of a Gaussian mixture per step, weights fixed over the horizon.

    .. math::
        -\log \sum_k \pi_k \, \mathcal N(x_t \mid \mu_{k,t}, \Sigma_{k,t})

    How MTP-GO scores its ANLL/FNLL (``NLLMDNLoss`` in its test step), while its
    point metrics use the most probable mode. Evaluated in float64.

    Shapes:
        mode_mean: [A, K, T, 2]; mode_cov: [A, K, T, 2, 2]; mode_prob: [A, K];
        target: [A, T, 2]. returns: [A, T].
    """
    err = target.to(torch.float64)[:, None] - mode_mean.to(torch.float64)
    log_w = mode_prob.to(torch.float64).clamp_min(1e-300).log()[..., None]
    return -torch.logsumexp(log_w - gaussian_nll_2d(err, mode_cov.to(torch.float64)), dim=1)
