"""system.warmup_trains_cov (model study s25): the warm-up also fits the covariance, never the mean, by the NLL."""
import math

import pytest
import torch

from trajpred.contract import Prediction
from trajpred.models.losses import masked_displacement, masked_mse, masked_wta, prediction_loss

LOG_2PI = math.log(2 * math.pi)


def _one_point(var_x=1.0, var_y=4.0):
    """One agent, one step: mean (0, 0), target (3, 4), cov diag(var_x, var_y); both leaves."""
    mean = torch.zeros(1, 1, 2, dtype=torch.float64, requires_grad=True)
    cov = torch.diag(torch.tensor([var_x, var_y], dtype=torch.float64)).reshape(1, 1, 2, 2).requires_grad_()
    target = torch.tensor([[[3.0, 4.0]]], dtype=torch.float64)
    return Prediction(mean=mean, cov=cov), target, torch.ones(1, 1, dtype=torch.bool)


def test_warmup_value_is_ade_plus_the_nll_by_hand():
    pred, target, mask = _one_point()
    # ADE 5; NLL = log 2pi + 0.5 log det + 0.5 (9/1 + 16/4) = log 2pi + 0.5 log 4 + 6.5
    expect = 5.0 + LOG_2PI + 0.5 * math.log(4.0) + 6.5
    got = prediction_loss(pred, target, mask, warmup=True, point_loss=masked_displacement, warmup_trains_cov=True)
    assert got.item() == pytest.approx(expect, rel=1e-12)
    off = prediction_loss(pred, target, mask, warmup=True, point_loss=masked_displacement)
    assert off.item() == pytest.approx(5.0, rel=1e-12)


def test_the_nll_in_the_warmup_never_reaches_the_mean():
    pred, target, mask = _one_point()
    prediction_loss(pred, target, mask, warmup=True, point_loss=masked_displacement, warmup_trains_cov=True).backward()
    # d ADE / d mean = (mean - y) / |mean - y| = (-0.6, -0.8): the point loss's gradient alone
    torch.testing.assert_close(pred.mean.grad[0, 0], torch.tensor([-0.6, -0.8], dtype=torch.float64))
    # d NLL / d var_x = 1 / (2 var_x) - e_x^2 / (2 var_x^2) = 0.5 - 4.5; var_y: 1/8 - 16/32
    g = pred.cov.grad[0, 0]
    assert g[0, 0].item() == pytest.approx(-4.0, rel=1e-12)
    assert g[1, 1].item() == pytest.approx(0.125 - 0.5, rel=1e-12)


def test_after_the_warmup_nothing_changes():
    pred, target, mask = _one_point()
    kw = dict(warmup=False, point_loss=masked_mse, point_weight=1.0)
    on = prediction_loss(pred, target, mask, warmup_trains_cov=True, **kw)
    torch.testing.assert_close(on, prediction_loss(pred, target, mask, **kw))


def test_masked_points_and_point_predictions():
    pred, target, mask = _one_point()
    empty = torch.zeros_like(mask)
    got = prediction_loss(pred, target, empty, warmup=True, point_loss=masked_displacement, warmup_trains_cov=True)
    assert got.item() == 0.0
    point = Prediction(mean=pred.mean)  # no covariance: the point loss alone, flag or not
    got = prediction_loss(point, target, mask, warmup=True, point_loss=masked_displacement, warmup_trains_cov=True)
    assert got.item() == pytest.approx(5.0, rel=1e-12)


def test_a_mixture_warmup_fits_probabilities_and_covariances_not_the_means():
    # two modes at (0, 0) and (3, 0), identity covariances, target (3, 4): the winner is mode 1 (error 4)
    mode_mean = torch.tensor([[[[0.0, 0.0]], [[3.0, 0.0]]]], dtype=torch.float64, requires_grad=True)  # [1, 2, 1, 2]
    mode_cov = torch.eye(2, dtype=torch.float64).expand(1, 2, 1, 2, 2).clone().requires_grad_()
    logits = torch.zeros(1, 2, dtype=torch.float64, requires_grad=True)
    target = torch.tensor([[[3.0, 4.0]]], dtype=torch.float64)
    mask = torch.ones(1, 1, dtype=torch.bool)

    def pred():
        prob = logits.softmax(-1)
        return Prediction(mean=mode_mean[:, 1], cov=mode_cov[:, 1], mode_mean=mode_mean, mode_cov=mode_cov,
                          mode_prob=prob)

    wta = masked_wta(pred(), target, mask, squared=False)  # the winner's ADE - log of its probability
    assert wta.item() == pytest.approx(4.0 + math.log(2.0), rel=1e-12)
    # mixture NLL: -log(0.5 N(e0) + 0.5 N(e1)), e0 = (3, 4) -> maha 25, e1 = (0, 4) -> maha 16
    nll = -math.log(0.5 * math.exp(-LOG_2PI - 12.5) + 0.5 * math.exp(-LOG_2PI - 8.0))
    got = prediction_loss(pred(), target, mask, warmup=True, point_loss=masked_displacement, warmup_trains_cov=True)
    assert got.item() == pytest.approx(4.0 + math.log(2.0) + nll, rel=1e-12)
    got.backward()
    # the means get the winner's ADE gradient only: mode 1 (0, -1), mode 0 nothing
    torch.testing.assert_close(mode_mean.grad[0, :, 0], torch.tensor([[0.0, 0.0], [0.0, -1.0]], dtype=torch.float64))
    # the NLL raises the nearer mode's probability beyond what the winner's -log prob asks for
    with_nll = logits.grad.clone()
    assert mode_cov.grad.abs().sum() > 0.1
    logits.grad, mode_cov.grad = None, None
    prediction_loss(pred(), target, mask, warmup=True, point_loss=masked_displacement).backward()
    assert mode_cov.grad is None  # the plain warm-up trains no covariance
    assert (with_nll[0, 1] - logits.grad[0, 1]).item() < -0.4


def test_the_system_passes_the_setting_in_its_warmup_epochs_only():
    from types import SimpleNamespace

    from trajpred.lit.system import PredictionSystem

    pred, target, mask = _one_point()
    batch = SimpleNamespace(y=target, fut_mask=mask)
    on = PredictionSystem(model=torch.nn.Linear(1, 1), warmup_epochs=1, warmup_loss="l2", warmup_trains_cov=True)
    off = PredictionSystem(model=torch.nn.Linear(1, 1), warmup_epochs=1, warmup_loss="l2")
    assert on.current_epoch == 0  # no trainer: the first epoch, a warm-up one
    assert on._loss(pred, batch).item() == pytest.approx(5.0 + LOG_2PI + 0.5 * math.log(4.0) + 6.5, rel=1e-12)
    assert off._loss(pred, batch).item() == pytest.approx(5.0, rel=1e-12)
