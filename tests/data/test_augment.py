"""Rotation augmentation: hand-computed rotation, round trip, masks, train split only."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch

from trajpred.data.augment import RandomRotation, rotate_sample
from trajpred.data.sample import make_sample
from trajpred.errors import ConfigError
from trajpred.models.baselines.kinematic import ConstantVelocity


def two_agents():
    # agent 0: at (1, 0) moving +x at 2 m/s, accel (0, 1), heading 0; agent 1 absent at step 0.
    x = torch.zeros(2, 2, 9)
    x[0, :, :7] = torch.tensor([1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 0.0])
    x[1, 1, :7] = torch.tensor([0.0, 3.0, 0.0, -1.0, 0.0, 0.0, 3.0])
    x[1, 1, 8] = 1.5  # polar context angle
    obs_mask = torch.tensor([[True, True], [False, True]])
    y = torch.zeros(2, 3, 6)
    y[0, :, :2] = torch.tensor([[1.8, 0.0], [2.6, 0.0], [3.4, 0.0]])
    y[0, :, 2] = 2.0
    fut_mask = torch.tensor([[True, True, True], [True, False, False]])
    y[1, 0, :2] = torch.tensor([0.0, 2.6])
    return make_sample(x=x, obs_mask=obs_mask, y=y, fut_mask=fut_mask, static=torch.ones(2, 8),
                       origin=torch.tensor([5.0, 6.0]), flip=torch.ones(2), meta=torch.tensor([0, 10, 3]))


def test_quarter_turn_by_hand() -> None:
    d = two_agents()
    r = rotate_sample(d, math.pi / 2, turn_ctx1=True)
    # (x, y) -> (-y, x) for positions, velocities, accelerations.
    torch.testing.assert_close(r.x[0, 0, :6], torch.tensor([0.0, 1.0, 0.0, 2.0, -1.0, 0.0]), atol=1e-6, rtol=0)
    torch.testing.assert_close(r.x[1, 1, :6], torch.tensor([-3.0, 0.0, 1.0, 0.0, 0.0, 0.0]), atol=1e-6, rtol=0)
    assert float(r.x[0, 0, 6]) == pytest.approx(math.pi / 2)
    assert float(r.x[1, 1, 6]) == pytest.approx(3.0 + math.pi / 2 - 2 * math.pi, abs=1e-6)  # wrapped
    assert float(r.x[1, 1, 8]) == pytest.approx(1.5 + math.pi / 2, abs=1e-6)  # below pi: no wrap
    torch.testing.assert_close(r.y[0, :, :2], torch.tensor([[0.0, 1.8], [0.0, 2.6], [0.0, 3.4]]), atol=1e-6, rtol=0)
    # Masked steps stay exactly zero (the heading would otherwise become pi/2 there).
    assert bool((r.x[1, 0] == 0).all()) and bool((r.y[1, 1:] == 0).all())
    # Distances, masks, static and the frame description are untouched; the input is not modified.
    torch.testing.assert_close(r.edge_attr, d.edge_attr)
    assert torch.equal(r.obs_mask, d.obs_mask) and torch.equal(r.static, d.static) and torch.equal(r.origin, d.origin)
    assert float(d.x[0, 0, 0]) == 1.0


def test_round_trip_and_norms() -> None:
    d = two_agents()
    back = rotate_sample(rotate_sample(d, 0.7, turn_ctx1=True), -0.7, turn_ctx1=True)
    torch.testing.assert_close(back.x, d.x, atol=1e-6, rtol=0)
    torch.testing.assert_close(back.y, d.y, atol=1e-6, rtol=0)
    r = rotate_sample(d, -2.1, turn_ctx1=True)
    torch.testing.assert_close(r.x[..., :2].norm(dim=-1), d.x[..., :2].norm(dim=-1), atol=1e-6, rtol=0)


def test_constant_velocity_turns_with_the_scene() -> None:
    # Positions and velocities must turn together: CV of the rotated scene is the rotated CV prediction.
    d = two_agents()
    cv = ConstantVelocity(pred_len=3, dt=0.4)
    angle = 1.1
    rot = torch.tensor([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    torch.testing.assert_close(cv(rotate_sample(d, angle, turn_ctx1=False)).mean, cv(d).mean @ rot.T, atol=1e-5, rtol=0)


def _drawn_angle(seed: int) -> float:
    """The angle RandomRotation draws right after ``torch.manual_seed(seed)``."""
    torch.manual_seed(seed)
    return (torch.rand(()).item() * 2.0 - 1.0) * math.pi


def test_context_without_an_angle_is_left_alone() -> None:
    # ETH/UCY's context is 0 (no map): turning it would write the rotation angle into ctx1.
    d = two_agents()
    r = rotate_sample(d, 1.0, turn_ctx1=False)
    torch.testing.assert_close(r.x[..., 7:], d.x[..., 7:], atol=0, rtol=0)
    assert float(r.x[0, 0, 6]) == pytest.approx(1.0)  # the heading still turns
    angle = _drawn_angle(5)
    wrap = lambda a: math.atan2(math.sin(a), math.cos(a))  # noqa: E731
    torch.manual_seed(5)
    eth = RandomRotation(source="eth_ucy")(d)
    torch.manual_seed(5)
    rnd = RandomRotation(source="round")(d)
    torch.testing.assert_close(eth.x[..., 7:], d.x[..., 7:], atol=0, rtol=0)
    assert float(eth.x[1, 1, 6]) == pytest.approx(wrap(3.0 + angle), abs=1e-6)
    assert float(rnd.x[1, 1, 8]) == pytest.approx(wrap(1.5 + angle), abs=1e-6)  # round's polar angle turns
    torch.testing.assert_close(rnd.x[..., :7], eth.x[..., :7], atol=0, rtol=0)


def test_the_rotation_angle_as_an_input() -> None:
    # ETH/UCY with angle_input: ctx1 = the drawn angle; 0 stays in unrotated samples; refused where ctx1 is polar
    d = two_agents()
    d.x[1, 1, 8] = 0.0  # no context, as on ETH/UCY
    angle = _drawn_angle(2)
    torch.manual_seed(2)
    got = RandomRotation(source="eth_ucy", angle_input=True)(d)
    torch.testing.assert_close(got.x[:, :, 8], torch.tensor([[angle, angle], [0.0, angle]]), atol=1e-6, rtol=0)
    assert bool((got.x[..., 7] == 0).all())
    with pytest.raises(ConfigError, match=r"data.rotation_angle_input=true with source 'round'.*polar angle"):
        RandomRotation(source="round", angle_input=True)


def test_random_rotation_is_seeded_and_refuses_lanes() -> None:
    t = RandomRotation(source="eth_ucy")
    torch.manual_seed(3)
    a = t(two_agents()).x
    torch.manual_seed(3)
    assert torch.equal(a, t(two_agents()).x)
    assert not torch.allclose(a, two_agents().x)
    with pytest.raises(ConfigError, match=r"data.augment_rotation.*'highd'"):
        RandomRotation(source="highd")


def test_only_the_training_split_is_rotated(tmp_path: Path) -> None:
    from trajpred.data.datamodule import TrajectoryDataModule

    # Two pedestrians walking for 30 annotations (ETH/UCY text: frame, id, x, y; 10 frames = 0.4 s).
    rows = [(10 * k, 1, 1.2 * 0.4 * k, 0.0) for k in range(30)] + [(10 * k, 2, 3.0 - 0.4 * k, 2.0) for k in range(30)]
    for split in ("train", "val", "test"):
        path = tmp_path / "raw" / "s" / split / "a.txt"
        path.parent.mkdir(parents=True)
        path.write_text("".join("\t".join(str(v) for v in row) + "\n" for row in rows))
    kw = dict(name="eth_ucy_s", source="eth_ucy", raw_dir=str(tmp_path / "raw"), scene="s",
              cache_dir=str(tmp_path / "cache"), preprocess_workers=1, obs_len=8, pred_len=12, sample_rate=2.5,
              stride=1, windows="scene", min_agents=2, target_classes=("pedestrian",))
    plain, aug = TrajectoryDataModule(**kw), TrajectoryDataModule(**kw, augment_rotation=True)
    plain.prepare_data()
    for dm in (plain, aug):
        dm.setup()
    for split in ("val", "test"):
        assert torch.equal(aug.datasets[split][0].x, plain.datasets[split][0].x)
    torch.manual_seed(0)
    got, ref = aug.datasets["train"][0], plain.datasets["train"][0]
    assert not torch.allclose(got.x[..., :2], ref.x[..., :2])
    torch.testing.assert_close(got.x[..., :2].norm(dim=-1), ref.x[..., :2].norm(dim=-1), atol=1e-5, rtol=0)
    # no context on ETH/UCY, rotated or not (the angle must not reach the models)
    assert bool((got.x[..., 7:] == 0).all()) and bool((ref.x[..., 7:] == 0).all())
