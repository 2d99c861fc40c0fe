"""Constant-velocity and constant-acceleration baselines (Table 1, rows CV/CA).

Closed-form roll-outs from the last observed state; nothing is trained. So that
ANLL/FNLL are defined (the paper leaves them blank), each baseline carries a
Gaussian noise model: a full 2x2 covariance per future step, the empirical
covariance of its own errors on the training split (:meth:`fit`).
"""
from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import Tensor

from trajpred.contract import Prediction, TrajectoryModel


def constant_velocity(x: Tensor, *, pred_len: int, dt: float) -> Tensor:
    """Constant-velocity positions from the last observed state, ``p_0 + v_0 k dt``, k = 1..pred_len.

    The learned baselines predict residuals on it, so that an untrained model
    starts as CV rather than at rest (which matters on short CPU schedules).

    Shapes:
        x: [A, T_obs, >=4] (x, y, vx, vy first, as the sample contract). returns: [A, pred_len, 2].
    """
    last = x[:, -1]
    t = dt * torch.arange(1, pred_len + 1, device=x.device, dtype=x.dtype)[None, :, None]
    return last[:, None, 0:2] + last[:, None, 2:4] * t


class KinematicBaseline(TrajectoryModel):
    """Polynomial extrapolation of the last observed state.

    Args:
        pred_len: future steps T.
        dt: step length in seconds.
        order: 1 = constant velocity, 2 = constant acceleration.
        min_variance: floor added to the fitted covariances (m^2).

    Shapes:
        input: a batch of the sample contract (``x`` [A, T_obs, 9]).
        output: ``Prediction(mean [A, T, 2], cov [A, T, 2, 2])``.
    """

    def __init__(self, *, pred_len: int, dt: float, order: int, min_variance: float = 1e-4) -> None:
        super().__init__()
        if order not in (1, 2):
            raise ValueError(f"order={order}: expected 1 (CV) or 2 (CA)")
        self.pred_len, self.dt, self.order, self.min_variance = pred_len, dt, order, min_variance
        self.register_buffer("noise_cov", torch.eye(2).repeat(pred_len, 1, 1))
        self.register_buffer("fitted", torch.tensor(False))

    def extrapolate(self, x: Tensor) -> Tensor:
        mean = constant_velocity(x, pred_len=self.pred_len, dt=self.dt)
        if self.order == 2:
            t = self.dt * torch.arange(1, self.pred_len + 1, device=x.device, dtype=x.dtype)[None, :, None]
            mean = mean + 0.5 * x[:, -1, None, 4:6] * t**2
        return mean

    def forward(self, batch) -> Prediction:
        mean = self.extrapolate(batch.x)
        cov = self.noise_cov.to(mean.dtype).expand(mean.shape[0], -1, -1, -1)
        return Prediction(mean=mean, cov=cov)

    @torch.no_grad()
    def fit_offline(self, batches: Iterable) -> None:
        """Set ``noise_cov[k]`` to the mean of e e^T over valid step-k errors e."""
        outer = torch.zeros(self.pred_len, 2, 2, dtype=torch.float64)
        count = torch.zeros(self.pred_len, dtype=torch.float64)
        for batch in batches:
            err = (batch.y[..., :2] - self.extrapolate(batch.x)).double()
            m = batch.fut_mask.double()
            outer += torch.einsum("atk,atl,at->tkl", err, err, m)
            count += m.sum(0)
        if (count == 0).any():
            raise ValueError("cannot fit the noise model: some future step has no valid ground truth in the training split")
        cov = outer / count[:, None, None] + self.min_variance * torch.eye(2, dtype=torch.float64)
        self.noise_cov.copy_(cov.to(self.noise_cov.dtype))
        self.fitted.fill_(True)


class ConstantVelocity(KinematicBaseline):
    """CV: p_k = p_0 + v_0 k dt."""

    def __init__(self, *, pred_len: int, dt: float, min_variance: float = 1e-4) -> None:
        super().__init__(pred_len=pred_len, dt=dt, order=1, min_variance=min_variance)


class ConstantAcceleration(KinematicBaseline):
    """CA: p_k = p_0 + v_0 k dt + a_0 (k dt)^2 / 2."""

    def __init__(self, *, pred_len: int, dt: float, min_variance: float = 1e-4) -> None:
        super().__init__(pred_len=pred_len, dt=dt, order=2, min_variance=min_variance)
