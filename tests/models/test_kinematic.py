"""CV / CA baselines: closed-form roll-outs and the fitted noise model."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from trajpred.models.baselines.kinematic import ConstantAcceleration, ConstantVelocity


def test_constant_velocity_and_acceleration_are_exact_on_their_own_motion(scene_batch):
    cv = ConstantVelocity(pred_len=6, dt=0.2)
    batch = scene_batch(3, seed=1, pred_len=6)
    torch.testing.assert_close(cv(batch).mean, batch.y[..., :2], atol=1e-4, rtol=0)
    ca = ConstantAcceleration(pred_len=6, dt=0.2)
    batch = scene_batch(3, seed=2, pred_len=6, accel=2.0)
    torch.testing.assert_close(ca(batch).mean, batch.y[..., :2], atol=1e-4, rtol=0)
    assert (cv(batch).mean - batch.y[..., :2]).abs().max() > 0.1  # CV misses accelerated motion


def test_hand_computed_roll_out():
    class B:  # a batch with one agent: p=(1,2), v=(3,-1), a=(2,0)
        x = torch.tensor([[[0, 0, 0, 0, 0, 0, 0, 0, 0], [1.0, 2.0, 3.0, -1.0, 2.0, 0.0, 0, 0, 0]]])

    cv = ConstantVelocity(pred_len=2, dt=0.5)(B).mean[0]
    torch.testing.assert_close(cv, torch.tensor([[2.5, 1.5], [4.0, 1.0]]))
    ca = ConstantAcceleration(pred_len=2, dt=0.5)(B).mean[0]
    # + a t^2 / 2: t=0.5 -> +0.25, t=1 -> +1 in x.
    torch.testing.assert_close(ca, torch.tensor([[2.75, 1.5], [5.0, 1.0]]))


def test_noise_model_is_the_per_step_error_covariance(scene_batch):
    batches = [scene_batch(4, seed=s, pred_len=5, accel=1.5) for s in range(3)]
    batches[0].fut_mask[0, 3:] = False  # masked steps do not count
    cv = ConstantVelocity(pred_len=5, dt=0.2, min_variance=0.0)
    cv.fit_offline(batches)
    errs = [[] for _ in range(5)]
    for b in batches:
        e = (b.y[..., :2] - cv.extrapolate(b.x)).double().numpy()
        m = b.fut_mask.numpy()
        for k in range(5):
            errs[k].append(e[m[:, k], k])
    for k in range(5):
        e = np.concatenate(errs[k])
        np.testing.assert_allclose(cv.noise_cov[k].double().numpy(), e.T @ e / len(e), rtol=1e-5, atol=1e-7)
    assert bool(cv.fitted)
    pred = cv(batches[1])
    assert pred.cov.shape == (batches[1].num_nodes, 5, 2, 2)


def test_noise_fit_without_ground_truth_is_an_error(scene_batch):
    b = scene_batch(2, pred_len=4)
    b.fut_mask[:, -1] = False
    with pytest.raises(ValueError, match="no valid ground truth"):
        ConstantVelocity(pred_len=4, dt=0.2).fit_offline([b])
