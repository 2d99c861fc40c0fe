"""Small synthetic scenes in the sample contract, for the model tests."""
from __future__ import annotations

import pytest
import torch
from torch_geometric.data import Batch

from trajpred.data.synthetic import synthetic_scene


def scene(
    *,
    n_nodes: int = 5,
    obs_len: int = 8,
    pred_len: int = 6,
    dt: float = 0.2,
    late: dict[int, int] | None = None,
    accel: float = 0.0,
    generator: torch.Generator | None = None,
):
    """One sample: agents in constant-velocity (or constant-acceleration ``(accel, 0.3 accel)``) motion.

    ``late`` maps node -> first observed step (leading steps masked, features 0).
    """
    # The product in float32, as these scenes always computed it, so the tests' draws stay bit-identical.
    a = (torch.full((1,), accel) * torch.tensor([1.0, 0.3])).tolist()
    return synthetic_scene(nodes=n_nodes, obs_len=obs_len, pred_len=pred_len, dt=dt, generator=generator,
                           accel=a, late=late)


@pytest.fixture
def scene_batch():
    """Factory: ``scene_batch(n_samples, seed=..., n_nodes=None, **scene_kwargs) -> Batch``.

    Without ``n_nodes`` sample i has 3 + i % 3 nodes; without ``late`` its last
    node enters late (first observed step 1 + i % (obs_len - 2)).
    """

    def build(n_samples: int = 3, *, seed: int = 0, n_nodes: int | None = None, **kw) -> Batch:
        g = torch.Generator().manual_seed(seed)
        obs_len = kw.get("obs_len", 8)
        samples = []
        for i in range(n_samples):
            n = n_nodes or 3 + i % 3
            k = dict(kw)
            if "late" not in kw and n > 2:
                k["late"] = {n - 1: 1 + i % max(1, obs_len - 2)}
            samples.append(scene(n_nodes=n, generator=g, **k))
        return Batch.from_data_list(samples)

    return build


@pytest.fixture(name="scene")
def scene_fixture():
    """The :func:`scene` builder itself, for tests that edit single samples."""
    return scene


@pytest.fixture(autouse=True)
def _one_thread():
    """These tensors are tiny: intra-op threads only add overhead, and on a shared
    2-core machine spinning OpenMP workers slow the tests down by an order of magnitude."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
