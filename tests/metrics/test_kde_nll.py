"""KDE-based NLL (the seed paper's protocol for sampling-based models such as Trajectron++)."""
import math

import numpy as np
import pytest
import torch

from trajpred.metrics import ANLL, FNLL
from trajpred.distributions import KDE_MIN_BANDWIDTH, kde_nll_2d
from trajpred.metrics.functional import anll, fnll


def _np_kde_nll(samples, x):
    """scipy.stats.gaussian_kde (Scott) written out: samples [S, 2], x [2]."""
    n = len(samples)
    H = np.cov(samples.T, ddof=1) * n ** (-1.0 / 3.0) + KDE_MIN_BANDWIDTH * np.eye(2)
    d = x[None] - samples
    quad = np.einsum("si,ij,sj->s", d, np.linalg.inv(H), d)
    dens = np.exp(-0.5 * quad).sum() / (n * 2 * math.pi * math.sqrt(np.linalg.det(H)))
    return -math.log(dens)


def test_kde_nll_matches_the_written_out_estimator():
    g = torch.Generator().manual_seed(0)
    samples = torch.randn(3, 7, 4, 2, generator=g, dtype=torch.float64) * torch.tensor([1.0, 0.3], dtype=torch.float64)
    target = torch.randn(3, 4, 2, generator=g, dtype=torch.float64)
    got = kde_nll_2d(samples, target)
    for a in range(3):
        for t in range(4):
            assert got[a, t].item() == pytest.approx(_np_kde_nll(samples[a, :, t].numpy(), target[a, t].numpy()), rel=1e-10)


def test_kde_of_many_gaussian_samples_approaches_the_gaussian_nll():
    g = torch.Generator().manual_seed(1)
    n = 20000
    cov = torch.tensor([[2.0, 0.6], [0.6, 0.5]], dtype=torch.float64)
    L = torch.linalg.cholesky(cov)
    samples = (torch.randn(1, n, 1, 2, generator=g, dtype=torch.float64) @ L.T)
    x = torch.tensor([[[0.5, -0.2]]], dtype=torch.float64)
    exact = math.log(2 * math.pi) + 0.5 * math.log(torch.linalg.det(cov).item()) + 0.5 * (x[0, 0] @ torch.linalg.solve(cov, x[0, 0])).item()
    assert kde_nll_2d(samples, x).item() == pytest.approx(exact, abs=0.05)


def test_identical_samples_give_a_finite_density():
    samples = torch.ones(2, 5, 3, 2)
    nll = kde_nll_2d(samples, torch.ones(2, 3, 2))
    expect = math.log(2 * math.pi) + 0.5 * math.log(KDE_MIN_BANDWIDTH ** 2)
    torch.testing.assert_close(nll, torch.full((2, 3), expect, dtype=torch.float64))


def test_anll_fnll_with_samples_score_valid_steps_and_ignore_cov():
    g = torch.Generator().manual_seed(2)
    samples = torch.randn(3, 6, 4, 2, generator=g)
    target = torch.randn(3, 4, 2, generator=g)
    pred = samples.mean(1)
    mask = torch.tensor([[1, 1, 1, 1], [1, 1, 0, 0], [0, 0, 0, 0]], dtype=torch.bool)
    poisoned = samples.clone()
    poisoned[1, :, 2:] = float("nan")  # masked steps are never read
    per = kde_nll_2d(samples, target)
    assert anll(pred, target, mask, None, poisoned).item() == pytest.approx(((per[0].mean() + per[1, :2].mean()) / 2).item(), rel=1e-9)
    assert fnll(pred, target, mask, None, poisoned).item() == pytest.approx(((per[0, 3] + per[1, 1]) / 2).item(), rel=1e-9)
    metric = ANLL()
    metric.update(pred, target, mask, samples=poisoned)
    assert metric.compute().item() == pytest.approx(anll(pred, target, mask, None, samples).item())
    final = FNLL()
    final.update(pred, target, mask, cov=torch.full((3, 4, 2, 2), float("nan")), samples=samples)
    assert math.isfinite(final.compute().item())


def test_samples_of_the_wrong_shape_are_named():
    pred = torch.zeros(2, 3, 2)
    with pytest.raises(ValueError, match=r"ANLL: `samples` must have shape \[A, S, T, 2\]"):
        anll(pred, pred, torch.ones(2, 3, dtype=torch.bool), None, torch.zeros(2, 5, 4, 2))
    with pytest.raises(ValueError, match="S >= 2"):
        fnll(pred, pred, torch.ones(2, 3, dtype=torch.bool), None, torch.zeros(2, 1, 3, 2))
    with pytest.raises(ValueError, match="needs a covariance"):
        anll(pred, pred, torch.ones(2, 3, dtype=torch.bool), None, None)
