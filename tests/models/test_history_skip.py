"""The encoders' history skip (``encoder.history_skip``): its input by hand, zero at init, translation invariance."""
from __future__ import annotations

import pytest
import torch
from torch_geometric.data import Batch

from trajpred.errors import ConfigError
from trajpred.models.encoders import GraphGRUEncoder, MixedMambaEncoder, SingleMambaEncoder

ENCODERS = [SingleMambaEncoder, MixedMambaEncoder, GraphGRUEncoder]


def _fields(b):
    return dict(x=b.x, obs_mask=b.obs_mask, static=b.static, edge_index=b.edge_index, edge_time=b.edge_time,
                edge_attr=b.edge_attr)


def _build(cls, history_skip: int, seed: int = 0):
    torch.manual_seed(seed)
    return cls(in_features=9, out_features=5, hidden=8, heads=2, relative=True, neighbours=False,
               history_skip=history_skip).double()


def test_the_skip_input_is_the_scaled_relative_kinematics_and_presence() -> None:
    enc = _build(MixedMambaEncoder, history_skip=3)
    x = torch.zeros(1, 4, 9, dtype=torch.float64)
    x[0, :, 0] = torch.tensor([1.0, 2.0, 4.0, 7.0])  # x (m): relative to the last, -6, -5, -3, 0
    x[0, :, 1] = 3.0  # y is constant: 0 relative
    x[0, :, 2] = torch.tensor([10.0, 20.0, 30.0, 40.0])  # vx (m/s), scale 10
    x[0, :, 4] = 6.0  # ax (m/s^2), scale 3
    x[0, :, 6] = 1.5  # the heading, not kinematic: not in the skip
    mask = torch.tensor([[True, False, True, True]])
    got = enc.recent_motion(x, mask).view(3, 7)
    expected = torch.tensor([
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # step 1 is masked: all zero, presence too
        [-3 / 50, 0.0, 3.0, 0.0, 2.0, 0.0, 1.0],
        [0.0, 0.0, 4.0, 0.0, 2.0, 0.0, 1.0],
    ], dtype=torch.float64)
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-15)


def test_a_window_longer_than_the_history_is_padded_with_zeros_in_front() -> None:
    enc = _build(GraphGRUEncoder, history_skip=5)
    x = torch.randn(2, 3, 9, dtype=torch.float64)
    mask = torch.ones(2, 3, dtype=torch.bool)
    got = enc.recent_motion(x, mask).view(2, 5, 7)
    assert bool((got[:, :2] == 0).all())
    torch.testing.assert_close(got[:, 2:], _build(GraphGRUEncoder, history_skip=3).recent_motion(x, mask).view(2, 3, 7))
    assert bool((got[:, 2:, 6] == 1).all())


@pytest.mark.parametrize("cls", ENCODERS)
def test_the_skip_starts_at_zero_and_leaves_every_other_weight_as_without_it(cls, scene) -> None:
    batch = Batch.from_data_list([scene(n_nodes=4, obs_len=6, late={2: 3}, generator=torch.Generator().manual_seed(1))])
    plain = _build(cls, history_skip=0)
    after_plain = torch.rand(())
    skipped = _build(cls, history_skip=4)
    # The skip draws nothing from the generator, so the modules built after it start the same.
    assert torch.rand(()) == after_plain
    for (name, p), (name2, q) in zip(plain.named_parameters(), (kv for kv in skipped.named_parameters()
                                                                if kv[0] != "skip_weight")):
        assert name == name2 and torch.equal(p, q)
    torch.testing.assert_close(skipped(**_fields(batch)), plain(**_fields(batch)), rtol=0, atol=0)
    assert "skip_weight" not in dict(plain.named_parameters())


def test_the_skip_adds_its_linear_map_of_the_window_to_the_head() -> None:
    enc = _build(SingleMambaEncoder, history_skip=2)
    x = torch.randn(3, 5, 9, dtype=torch.float64)
    mask = torch.ones(3, 5, dtype=torch.bool)
    fields = dict(x=x, obs_mask=mask, static=torch.zeros(3, 8, dtype=torch.float64),
                  edge_index=torch.empty(2, 0, dtype=torch.long), edge_time=torch.empty(0, dtype=torch.long),
                  edge_attr=torch.empty(0, 1, dtype=torch.float64))
    base = enc(**fields)
    with torch.no_grad():
        enc.skip_weight.zero_()
        enc.skip_weight[0, 7 + 2] = 10.0  # output 0 reads the last step's vx / 10 m/s, times 10
    got = enc(**fields)
    torch.testing.assert_close(got[:, 0], base[:, 0] + x[:, -1, 2], rtol=0, atol=1e-12)
    torch.testing.assert_close(got[:, 1:], base[:, 1:], rtol=0, atol=0)


def test_the_skip_input_does_not_move_with_the_scene() -> None:
    enc = _build(MixedMambaEncoder, history_skip=4)
    x = torch.randn(3, 6, 9, dtype=torch.float64)
    mask = torch.ones(3, 6, dtype=torch.bool)
    mask[1, :2] = False
    moved = x.clone()
    moved[..., :2] += torch.tensor([123.0, -45.0], dtype=torch.float64)
    torch.testing.assert_close(enc.recent_motion(moved, mask), enc.recent_motion(x, mask), rtol=0, atol=1e-12)


@pytest.mark.parametrize("bad", [-1, 2.0, "4", 1001])
def test_a_bad_window_is_refused_by_name(bad) -> None:
    with pytest.raises(ConfigError, match="encoder.history_skip"):
        MixedMambaEncoder(in_features=9, out_features=5, history_skip=bad)
