"""β-NLL (system.nll_beta, model study s23): hand-computed weights, the mean's gradient, masks, mixtures."""
import math

import pytest
import torch

from trajpred.contract import Prediction
from trajpred.errors import ConfigError
from trajpred.models.losses import beta_weights, masked_gaussian_nll, prediction_loss


def _isotropic(variances, errors):
    """One agent, one step per (variance, error along x): cov = v I, target = mean + (e, 0)."""
    v = torch.tensor(variances, dtype=torch.float64)
    cov = (v[:, None, None] * torch.eye(2, dtype=torch.float64)).reshape(1, -1, 2, 2)
    mean = torch.zeros(1, len(variances), 2, dtype=torch.float64, requires_grad=True)
    target = torch.zeros(1, len(variances), 2, dtype=torch.float64)
    target[0, :, 0] = torch.tensor(errors, dtype=torch.float64)
    return Prediction(mean=mean, cov=cov.requires_grad_()), target, torch.ones(1, len(variances), dtype=torch.bool)


def test_beta_zero_is_the_plain_nll():
    pred, target, mask = _isotropic([0.25, 4.0, 1.0], [0.3, -1.0, 2.0])
    torch.testing.assert_close(masked_gaussian_nll(pred, target, mask, beta=0.0), masked_gaussian_nll(pred, target, mask))


def test_hand_computed_value():
    # variances 1 and 4 (det 1 and 16), errors 1 and 2; beta = 0.5: raw weights det^(1/4) = 1, 2 -> 2/3, 4/3
    pred, target, mask = _isotropic([1.0, 4.0], [1.0, 2.0])
    nll = [math.log(2 * math.pi) + 0.5 * math.log(d) + 0.5 * e * e / v for d, e, v in ((1, 1, 1), (16, 2, 4))]
    expect = (2 / 3 * nll[0] + 4 / 3 * nll[1]) / 2
    assert masked_gaussian_nll(pred, target, mask, beta=0.5).item() == pytest.approx(expect, rel=1e-12)
    torch.testing.assert_close(beta_weights(pred.cov[0], 0.5), torch.tensor([2 / 3, 4 / 3], dtype=torch.float64))


def test_beta_one_fits_the_mean_with_mse_weighting():
    # The mean's gradient per point is w_i (mu_i - y_i) / v_i; with beta = 1, w_i is proportional to v_i, so two
    # points with the same error get the same gradient whatever their variance (the plain NLL: 100x apart).
    pred, target, mask = _isotropic([0.04, 4.0], [0.5, 0.5])
    masked_gaussian_nll(pred, target, mask, beta=1.0).backward()
    g = pred.mean.grad[0, :, 0]
    torch.testing.assert_close(g[0], g[1])
    assert g[0].item() == pytest.approx(-0.5 / ((0.04 + 4.0) / 2) / 2, rel=1e-12)
    pred, target, mask = _isotropic([0.04, 4.0], [0.5, 0.5])
    masked_gaussian_nll(pred, target, mask).backward()
    assert (pred.mean.grad[0, 0, 0] / pred.mean.grad[0, 1, 0]).item() == pytest.approx(100.0)


def test_the_weights_carry_no_gradient():
    # d/dv of w * nll with w held fixed: w * (1/v - e^2 / (2 v^2)) ... per point, over n points
    pred, target, mask = _isotropic([1.0, 4.0], [1.0, 2.0])
    masked_gaussian_nll(pred, target, mask, beta=0.5).backward()
    w = (2 / 3, 4 / 3)
    for i, (v, e) in enumerate(((1.0, 1.0), (4.0, 2.0))):
        # NLL of N(e | 0, v I): log 2pi + log v + e^2 / (2 v); d/dv = 1/v - e^2/(2 v^2), split over the two diagonal entries
        dv = (1 / v - e * e / (2 * v * v)) * w[i] / 2
        grad = pred.cov.grad[0, i]
        assert (grad[0, 0] + grad[1, 1]).item() == pytest.approx(dv, rel=1e-10)


def test_masked_points_are_selected_out():
    pred, target, mask = _isotropic([1.0, 4.0, 9.0], [1.0, 2.0, 3.0])
    cov = pred.cov.detach().clone()
    cov[0, 2] = float("nan")  # a degenerate covariance at a masked point must not reach the weights' mean
    mask[0, 2] = False
    two, t2, m2 = _isotropic([1.0, 4.0], [1.0, 2.0])
    got = masked_gaussian_nll(Prediction(mean=pred.mean, cov=cov), target, mask, beta=0.5)
    torch.testing.assert_close(got, masked_gaussian_nll(two, t2, m2, beta=0.5))
    empty = torch.zeros_like(mask)
    assert masked_gaussian_nll(Prediction(mean=pred.mean, cov=cov), target, empty, beta=0.5).item() == 0.0


def test_prediction_loss_passes_beta_and_refuses_a_mixture():
    pred, target, mask = _isotropic([1.0, 4.0], [1.0, 2.0])
    got = prediction_loss(pred, target, mask, warmup=False, nll_beta=0.5)
    torch.testing.assert_close(got, masked_gaussian_nll(pred, target, mask, beta=0.5))
    assert not torch.isclose(got, prediction_loss(pred, target, mask, warmup=False))
    mixture = Prediction(mean=pred.mean, cov=pred.cov, mode_mean=pred.mean[:, None], mode_cov=pred.cov[:, None],
                         mode_prob=torch.ones(1, 1, dtype=torch.float64))
    with pytest.raises(ConfigError, match="system.nll_beta=0.5: β-NLL weights a uni-modal"):
        prediction_loss(mixture, target, mask, warmup=False, nll_beta=0.5)
