"""Mixture-scored NLL (MTP-GO's protocol for ANLL/FNLL of a multi-modal model)."""
import math

import numpy as np
import pytest
import torch

from trajpred.metrics import ANLL
from trajpred.distributions import mixture_nll_2d
from trajpred.metrics.functional import anll, fnll


def _mixture(a=3, k=2, t=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    mean = torch.randn(a, k, t, 2, generator=g, dtype=torch.float64)
    L = torch.randn(a, k, t, 2, 2, generator=g, dtype=torch.float64).tril()
    cov = L @ L.mT + 0.3 * torch.eye(2, dtype=torch.float64)
    prob = torch.softmax(torch.randn(a, k, generator=g, dtype=torch.float64), dim=1)
    target = torch.randn(a, t, 2, generator=g, dtype=torch.float64)
    return mean, cov, prob, target


def _np_nll(mean, cov, prob, x):
    dens = 0.0
    for mu, S, w in zip(mean, cov, prob):
        d = x - mu
        dens += w * math.exp(-0.5 * d @ np.linalg.solve(S, d)) / (2 * math.pi * math.sqrt(np.linalg.det(S)))
    return -math.log(dens)


def test_mixture_nll_matches_the_written_out_density():
    mean, cov, prob, target = _mixture()
    got = mixture_nll_2d(mean, cov, prob, target)
    for a in range(3):
        for t in range(4):
            want = _np_nll(mean[a, :, t].numpy(), cov[a, :, t].numpy(), prob[a].numpy(), target[a, t].numpy())
            assert got[a, t].item() == pytest.approx(want, rel=1e-10)


def test_one_mode_is_the_gaussian_nll_and_masked_steps_are_never_read():
    mean, cov, prob, target = _mixture(k=1, seed=1)
    mask = torch.tensor([[1, 1, 1, 1], [1, 1, 0, 0], [0, 0, 0, 0]], dtype=torch.bool)
    one = torch.ones(3, 1, dtype=torch.float64)
    gauss = anll(mean[:, 0], target, mask, cov[:, 0])
    poisoned_mean, poisoned_cov = mean.clone(), cov.clone()
    poisoned_mean[1, :, 2:] = float("nan")
    poisoned_cov[1, :, 2:] = float("nan")
    assert anll(mean[:, 0], target, mask, None, mixture=(poisoned_mean, poisoned_cov, one)).item() == pytest.approx(gauss.item())
    assert fnll(mean[:, 0], target, mask, None, mixture=(mean, cov, one)).item() == pytest.approx(
        fnll(mean[:, 0], target, mask, cov[:, 0]).item())


def test_metric_class_with_mixture_and_shape_errors():
    mean, cov, prob, target = _mixture(seed=2)
    mask = torch.ones(3, 4, dtype=torch.bool)
    metric = ANLL()
    metric.update(mean[:, 0], target, mask, mixture=(mean, cov, prob))
    assert metric.compute().item() == pytest.approx(mixture_nll_2d(mean, cov, prob, target).mean().item())
    with pytest.raises(ValueError, match="ANLL: `mixture` must be"):
        anll(mean[:, 0], target, mask, None, mixture=(mean[:, :, :3], cov, prob))
