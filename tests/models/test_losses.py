import torch

from trajpred.distributions import gaussian_nll_2d
from trajpred.models.losses import masked_displacement, masked_gaussian_nll, masked_huber, masked_mse
from trajpred.contract import Prediction


def _pred(a=3, t=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    mean = torch.randn(a, t, 2, generator=g, requires_grad=True)
    L = torch.randn(a, t, 2, 2, generator=g).tril()
    cov = L @ L.mT + 0.1 * torch.eye(2)
    cov.requires_grad_()
    target = torch.randn(a, t, 6, generator=g)
    mask = torch.rand(a, t, generator=g) > 0.4
    return Prediction(mean=mean, cov=cov), target, mask


def test_masked_nll_is_mean_over_valid_points():
    pred, target, mask = _pred()
    nll = gaussian_nll_2d(target[..., :2] - pred.mean, pred.cov)
    expect = nll[mask].sum() / mask.sum()
    torch.testing.assert_close(masked_gaussian_nll(pred, target, mask), expect)


def test_masked_mse_and_huber():
    pred, target, mask = _pred(seed=1)
    err = (pred.mean - target[..., :2])[mask]
    torch.testing.assert_close(masked_mse(pred, target, mask), err.pow(2).sum(-1).mean())
    torch.testing.assert_close(masked_mse(pred.mean, target, mask), err.pow(2).sum(-1).mean())
    a = err.abs()
    hub = torch.where(a < 1.0, 0.5 * a**2, a - 0.5).sum(-1).mean()
    torch.testing.assert_close(masked_huber(pred, target, mask, delta=1.0), hub)


def test_displacement_loss_is_ade_by_hand():
    # errors (3, 4) and (0, 0) at two valid points, a huge error at the masked one: mean of 5 and 0.
    mean = torch.tensor([[[3.0, 4.0], [1.0, 1.0], [100.0, 0.0]]], requires_grad=True)
    target = torch.tensor([[[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]]])
    mask = torch.tensor([[True, True, False]])
    loss = masked_displacement(mean, target, mask)
    assert loss.item() == 2.5
    loss.backward()
    # d/dp ||p|| / 2 = p / (2 ||p||); zero at the exact point (subgradient, not NaN) and at the masked one.
    torch.testing.assert_close(mean.grad, torch.tensor([[[0.3, 0.4], [0.0, 0.0], [0.0, 0.0]]]))


def test_empty_mask_gives_zero_with_grad_and_invalid_points_do_not_leak():
    pred, target, _ = _pred(seed=2)
    empty = torch.zeros(3, 4, dtype=torch.bool)
    for fn in (masked_gaussian_nll, masked_mse, masked_huber, masked_displacement):
        loss = fn(pred, target, empty)
        assert loss.ndim == 0 and loss.item() == 0.0
        loss.backward()
        assert torch.isfinite(pred.mean.grad).all() and pred.mean.grad.abs().sum() == 0
        pred.mean.grad = None
    # a singular covariance / NaN target at a masked point must not poison loss or gradient
    mask = torch.ones(3, 4, dtype=torch.bool)
    mask[0, 0] = False
    cov = pred.cov.detach().clone()
    cov[0, 0] = 0.0
    cov.requires_grad_()
    target = target.clone()
    target[0, 0] = float("nan")
    loss = masked_gaussian_nll(Prediction(mean=pred.mean, cov=cov), target, mask)
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(cov.grad).all() and torch.isfinite(pred.mean.grad).all()


def test_nll_that_does_not_train_the_mean():
    from trajpred.models.losses import prediction_loss

    grads = {}
    for trains_mean in (True, False):
        pred, target, mask = _pred(seed=4)
        loss = prediction_loss(pred, target, mask, warmup=False, point_loss=masked_displacement, point_weight=0.5,
                               nll_trains_mean=trains_mean)
        loss.backward()
        grads[trains_mean] = (loss.detach(), pred.mean.grad.clone(), pred.cov.grad.clone())
        if not trains_mean:
            expect = 0.5 * masked_displacement(pred.mean, target, mask)
            (mean_grad,) = torch.autograd.grad(expect, pred.mean)
    # Same value and covariance gradient; the mean's gradient is the point loss's alone.
    torch.testing.assert_close(grads[True][0], grads[False][0])
    torch.testing.assert_close(grads[True][2], grads[False][2])
    torch.testing.assert_close(grads[False][1], mean_grad)
    assert not torch.allclose(grads[True][1], grads[False][1])
