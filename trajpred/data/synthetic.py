"""Synthetic scenes of the sample contract: the one generator for benchmarks and tests.

Agents move at constant acceleration (zero by default: constant velocity), so
every feature is exact; masks imitate preprocessed data (neighbours entering
late, leaving early) while every agent is present at the last observed step.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch

from trajpred.data.sample import make_sample


def synthetic_scene(
    *,
    nodes: int,
    obs_len: int,
    pred_len: int,
    dt: float,
    generator: torch.Generator | None = None,
    position_std: Sequence[float] = (20.0, 20.0),
    velocity_mean: Sequence[float] = (10.0, 0.0),
    velocity_std: Sequence[float] = (3.0, 3.0),
    accel: Sequence[float] = (0.0, 0.0),
    accel_std: float | None = None,
    random_context: bool = False,
    late: dict[int, int] | None = None,
    random_masks: bool = False,
    size: tuple[float, float] = (1.8, 4.5),
):
    """One sample (a PyG ``Data`` of :func:`~trajpred.data.sample.make_sample`).

    Args:
        nodes, obs_len, pred_len, dt: agents, observed and future steps, step (s).
        generator: the random source (draws, in order: positions, velocities,
            then accelerations if ``accel_std``, context if ``random_context``,
            masks if ``random_masks``).
        position_std, velocity_mean, velocity_std: per axis (m, m/s), Gaussian.
        accel: a fixed acceleration (m/s²) of every agent; ``accel_std``: a
            Gaussian acceleration with this std instead.
        random_context: the two context features uniform in [-1, 1] (else 0).
        late: node -> first observed step (leading steps masked, features 0).
        random_masks: every third node from node 3 enters late and every
            fourth from node 4 leaves early, at random steps.
        size: agent width and length (m); class "car".

    Shapes:
        x [nodes, obs_len, 9], y [nodes, pred_len, 6], masks [nodes, obs_len] / [nodes, pred_len].
    """
    g = generator
    length = obs_len + pred_len
    t = (torch.arange(length, dtype=torch.float32) * dt)[None, :, None]
    p0 = torch.randn(nodes, 1, 2, generator=g) * torch.tensor(position_std, dtype=torch.float32)
    v = torch.randn(nodes, 1, 2, generator=g) * torch.tensor(velocity_std, dtype=torch.float32) + torch.tensor(
        velocity_mean, dtype=torch.float32)
    if accel_std is not None:
        a = torch.randn(nodes, 1, 2, generator=g) * accel_std
    else:
        a = torch.tensor(accel, dtype=torch.float32).expand(nodes, 1, 2)
    pos, vel, acc = p0 + v * t + 0.5 * a * t**2, v + a * t, a.expand(nodes, length, 2)
    heading = torch.atan2(vel[..., 1], vel[..., 0])
    ctx = torch.rand(nodes, length, 2, generator=g) * 2 - 1 if random_context else torch.zeros(nodes, length, 2)
    feat = torch.cat([pos, vel, acc, heading[..., None], ctx], dim=-1)
    obs_mask = torch.ones(nodes, obs_len, dtype=torch.bool)
    fut_mask = torch.ones(nodes, pred_len, dtype=torch.bool)
    for node, first in (late or {}).items():
        obs_mask[node, :first] = False
    if random_masks:
        for node in range(1, nodes):
            if node % 3 == 0:
                obs_mask[node, : int(torch.randint(1, obs_len, (1,), generator=g))] = False
            if node % 4 == 0:
                fut_mask[node, int(torch.randint(1, pred_len, (1,), generator=g)):] = False
    static = torch.zeros(nodes, 8)
    static[:, 0] = 1.0
    static[:, 6], static[:, 7] = size
    return make_sample(x=feat[:, :obs_len] * obs_mask[..., None], obs_mask=obs_mask,
                       y=feat[:, obs_len:, :6] * fut_mask[..., None], fut_mask=fut_mask, static=static,
                       origin=torch.zeros(2), flip=torch.ones(2), meta=torch.zeros(3, dtype=torch.long))


def highway_scene(*, nodes: int, obs_len: int, pred_len: int, dt: float, generator: torch.Generator):
    """A highway-like scene (the benchmarks'): 25 m/s along x, lanes a few metres apart,
    small random accelerations, random context, neighbours entering late and leaving early."""
    return synthetic_scene(nodes=nodes, obs_len=obs_len, pred_len=pred_len, dt=dt, generator=generator,
                           position_std=(40.0, 6.0), velocity_mean=(25.0, 0.0), velocity_std=(4.0, 0.5),
                           accel_std=0.3, random_context=True, random_masks=True, size=(1.9, 4.6))


def highway_batch(*, samples: int, nodes: int, obs_len: int, pred_len: int, dt: float, seed: int = 0):
    """A ``Batch`` of ``samples`` :func:`highway_scene` s, seeded."""
    from torch_geometric.data import Batch

    g = torch.Generator().manual_seed(seed)
    return Batch.from_data_list([highway_scene(nodes=nodes, obs_len=obs_len, pred_len=pred_len, dt=dt, generator=g)
                                 for _ in range(samples)])
