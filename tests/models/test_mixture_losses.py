"""Multi-modal objectives and the loss dispatch, against float64 references written out by hand."""
import functools
import math

import numpy as np
import pytest
import torch

from trajpred.models.losses import (
    masked_displacement,
    masked_gaussian_nll,
    masked_huber,
    masked_mixture_nll,
    masked_mse,
    masked_wta,
    prediction_loss,
)
from trajpred.contract import Prediction


def _modes(a=3, k=4, t=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    mu = torch.randn(a, k, t, 2, generator=g, dtype=torch.float64)
    L = torch.randn(a, k, t, 2, 2, generator=g, dtype=torch.float64).tril()
    cov = L @ L.mT + 0.2 * torch.eye(2, dtype=torch.float64)
    prob = torch.softmax(torch.randn(a, k, generator=g, dtype=torch.float64), dim=1)
    target = torch.randn(a, t, 6, generator=g, dtype=torch.float64)
    mask = torch.rand(a, t, generator=g) > 0.3
    mask[0] = True
    mask[-1] = False  # an agent with no future: not scored
    return Prediction.from_modes(mu, prob, cov), target, mask


def _np_gauss_logpdf(x, m, S):
    d = x - m
    return -math.log(2 * math.pi) - 0.5 * math.log(np.linalg.det(S)) - 0.5 * d @ np.linalg.solve(S, d)


def test_mixture_nll_matches_a_per_point_loop():
    pred, target, mask = _modes()
    mu, cov, prob = (v.numpy() for v in (pred.mode_mean, pred.mode_cov, pred.mode_prob))
    y, m = target[..., :2].numpy(), mask.numpy()
    per_point = [
        -math.log(sum(prob[a, k] * math.exp(_np_gauss_logpdf(y[a, t], mu[a, k, t], cov[a, k, t])) for k in range(mu.shape[1])))
        for a, t in zip(*np.nonzero(m))
    ]
    assert masked_mixture_nll(pred, target, mask).item() == pytest.approx(np.mean(per_point), rel=1e-10)


def test_one_mode_mixture_equals_gaussian_nll():
    pred, target, mask = _modes(k=1, seed=3)
    torch.testing.assert_close(masked_mixture_nll(pred, target, mask), masked_gaussian_nll(pred, target, mask))


def test_wta_regresses_the_closest_mode_and_raises_its_probability():
    target = torch.zeros(1, 2, 6, dtype=torch.float64)
    mu = torch.tensor([[[[3.0, 0.0], [3.0, 0.0]], [[1.0, 0.0], [0.0, 2.0]]]], dtype=torch.float64, requires_grad=True)
    prob = torch.tensor([[0.75, 0.25]], dtype=torch.float64)
    pred = Prediction.from_modes(mu, prob)
    loss = masked_wta(pred, target, torch.ones(1, 2, dtype=torch.bool))
    # mode 1: squared errors 1 and 4 -> mean 2.5 (mode 0: 9); plus -log 0.25
    assert loss.item() == pytest.approx(2.5 - math.log(0.25))
    loss.backward()
    assert torch.count_nonzero(mu.grad[0, 0]) == 0 and torch.count_nonzero(mu.grad[0, 1]) > 0


def test_wta_ade_uses_the_plain_euclidean_error_and_picks_the_winner_by_it():
    """Mode 0 misses by 2 m at both steps, mode 1 by 0 and 3 m: mode 0 wins on the squared error (4.0 against
    4.5), mode 1 on ADE (1.5 against 2.0)."""
    target = torch.zeros(1, 2, 6, dtype=torch.float64)
    mu = torch.tensor([[[[2.0, 0.0], [0.0, 2.0]], [[0.0, 0.0], [0.0, 3.0]]]], dtype=torch.float64)
    prob = torch.tensor([[0.6, 0.4]], dtype=torch.float64)
    pred = Prediction.from_modes(mu.requires_grad_(), prob)
    mask = torch.ones(1, 2, dtype=torch.bool)
    assert masked_wta(pred, target, mask).item() == pytest.approx(4.0 - math.log(0.6))
    loss = masked_wta(pred, target, mask, squared=False)
    assert loss.item() == pytest.approx(1.5 - math.log(0.4))
    loss.backward()
    # the zero error at mode 1's first step has a zero (not NaN) gradient; mode 0 gets none
    assert torch.equal(mu.grad[0, 0], torch.zeros(2, 2, dtype=torch.float64))
    torch.testing.assert_close(mu.grad[0, 1], torch.tensor([[0.0, 0.0], [0.0, 0.5]], dtype=torch.float64))


def test_mode_point_weight_adds_the_wta_ade_and_nll_trains_mean_detaches_the_modes():
    pred, target, mask = _modes(seed=9)
    mu = pred.mode_mean.clone().requires_grad_()
    cov = pred.mode_cov.clone().requires_grad_()
    pred = Prediction.from_modes(mu, pred.mode_prob, cov)
    both = prediction_loss(pred, target, mask, warmup=False, mode_point_weight=0.5)
    ref = masked_mixture_nll(pred, target, mask) + 0.5 * masked_wta(pred, target, mask, squared=False)
    assert both.item() == pytest.approx(ref.item(), rel=1e-12)
    # warm-up ignores the weight: winner-takes-all on the squared error, as before
    assert torch.equal(prediction_loss(pred, target, mask, warmup=True, mode_point_weight=0.5),
                       masked_wta(pred, target, mask))
    # nll_trains_mean=false: the mode means get only the WTA's gradient, the covariances the NLL's
    loss = prediction_loss(pred, target, mask, warmup=False, mode_point_weight=0.5, nll_trains_mean=False)
    assert loss.item() == pytest.approx(ref.item(), rel=1e-12)
    loss.backward()
    mu_grad, cov_grad = mu.grad.clone(), cov.grad.clone()
    mu.grad = None
    (0.5 * masked_wta(pred, target, mask, squared=False)).backward()
    torch.testing.assert_close(mu_grad, mu.grad, rtol=0, atol=1e-15)
    assert cov_grad.abs().sum() > 0


def test_masked_points_cannot_leak_and_empty_mask_is_zero():
    pred, target, mask = _modes(seed=5)
    ref_nll, ref_wta = masked_mixture_nll(pred, target, mask), masked_wta(pred, target, mask)
    bad = pred.mode_cov.clone()
    bad[~mask[:, None].expand(-1, 4, -1)] = float("nan")
    mean = pred.mode_mean.clone()
    mean[~mask[:, None].expand(-1, 4, -1)] = float("inf")
    poisoned = Prediction.from_modes(mean.requires_grad_(), pred.mode_prob, bad.requires_grad_())
    nll = masked_mixture_nll(poisoned, target, mask)
    torch.testing.assert_close(nll, ref_nll)
    torch.testing.assert_close(masked_wta(poisoned, target, mask), ref_wta)
    nll.backward()
    assert torch.isfinite(poisoned.mode_mean.grad).all() and torch.isfinite(poisoned.mode_cov.grad).all()
    empty = torch.zeros_like(mask)
    for fn in (masked_mixture_nll, masked_wta, functools.partial(masked_wta, squared=False)):
        assert fn(pred, target, empty).item() == 0.0


def test_the_winner_takes_all_regression_uses_the_point_losss_error():
    """``system.warmup_loss=l2`` (ADE) must reach a multi-modal row's winner-takes-all too: the modes of the
    hand-made case above win by a different error (mode 0 on the squared error, 4.0 - log 0.6; mode 1 on
    ADE, 1.5 - log 0.4), in the warm-up and, without covariances (mmTransformer), throughout."""
    target = torch.zeros(1, 2, 6, dtype=torch.float64)
    mu = torch.tensor([[[[2.0, 0.0], [0.0, 2.0]], [[0.0, 0.0], [0.0, 3.0]]]], dtype=torch.float64)
    prob = torch.tensor([[0.6, 0.4]], dtype=torch.float64)
    cov = torch.eye(2, dtype=torch.float64).expand(1, 2, 2, 2, 2)
    mask = torch.ones(1, 2, dtype=torch.bool)
    with_cov, no_cov = Prediction.from_modes(mu, prob, cov), Prediction.from_modes(mu, prob)
    for pred, warmup in ((with_cov, True), (no_cov, True), (no_cov, False)):
        ade = prediction_loss(pred, target, mask, warmup=warmup, point_loss=masked_displacement)
        assert ade.item() == pytest.approx(1.5 - math.log(0.4))
        for squared_kind in (masked_mse, masked_huber):
            loss = prediction_loss(pred, target, mask, warmup=warmup, point_loss=squared_kind)
            assert loss.item() == pytest.approx(4.0 - math.log(0.6))
    # after the warm-up a mixture with covariances trains on its NLL, whatever the point loss
    assert torch.equal(prediction_loss(with_cov, target, mask, warmup=False, point_loss=masked_displacement),
                       masked_mixture_nll(with_cov, target, mask))


def test_prediction_loss_dispatch():
    pred, target, mask = _modes(seed=7)
    assert torch.equal(prediction_loss(pred, target, mask, warmup=True), masked_wta(pred, target, mask))
    assert torch.equal(prediction_loss(pred, target, mask, warmup=False), masked_mixture_nll(pred, target, mask))
    no_cov = Prediction.from_modes(pred.mode_mean, pred.mode_prob)
    assert torch.equal(prediction_loss(no_cov, target, mask, warmup=False), masked_wta(no_cov, target, mask))
    uni = Prediction(mean=pred.mean, cov=pred.cov)
    assert torch.equal(prediction_loss(uni, target, mask, warmup=True), masked_mse(uni, target, mask))
    assert torch.equal(prediction_loss(uni, target, mask, warmup=False), masked_gaussian_nll(uni, target, mask))
    with pytest.raises(ValueError, match="mode_mean"):
        masked_wta(uni, target, mask)


def test_model_loss_takes_the_models_own_objective_else_the_house_one():
    from torch import nn
    from torch_geometric.data import Data

    from trajpred.contract import TrajectoryModel
    from trajpred.models.losses import model_loss

    pred, target, mask = _modes(seed=7)
    batch = Data(y=target, fut_mask=mask)

    class Own(TrajectoryModel):
        def forward(self, batch):
            return pred

        def loss(self, pred, batch):
            return torch.tensor(1.5)

    class House(Own):
        def loss(self, pred, batch):
            return None

    assert model_loss(Own(), pred, batch, warmup=False).item() == 1.5
    house = masked_mixture_nll(pred, target, mask)
    assert torch.equal(model_loss(House(), pred, batch, warmup=False), house)
    assert torch.equal(model_loss(nn.Identity(), pred, batch, warmup=False), house)  # any module: the house's
