"""The shared 2-D rotation: hand-computed turns, the untouched channels, broadcasting."""
import math

import torch

from trajpred.geometry import rotate, rotate_pairs


def test_quarter_turn_and_inverse():
    v = torch.tensor([[1.0, 0.0], [0.0, 2.0], [3.0, -4.0]], dtype=torch.float64)
    c, s = torch.tensor(0.0, dtype=torch.float64), torch.tensor(1.0, dtype=torch.float64)
    torch.testing.assert_close(rotate(v, c, s), torch.tensor([[0.0, 1.0], [-2.0, 0.0], [4.0, 3.0]], dtype=torch.float64))
    torch.testing.assert_close(rotate(rotate(v, c, s), c, -s), v)


def test_per_row_angles_broadcast():
    v = torch.tensor([[[1.0, 0.0]], [[1.0, 0.0]]], dtype=torch.float64)  # [2, 1, 2]
    angle = torch.tensor([math.pi / 3, -math.pi / 2], dtype=torch.float64)
    out = rotate(v, angle.cos()[:, None], angle.sin()[:, None])
    torch.testing.assert_close(out[:, 0], torch.stack([angle.cos(), angle.sin()], -1))


def test_rotate_pairs_turns_only_the_pairs_and_copies():
    t = torch.arange(10.0, dtype=torch.float64).reshape(2, 5)
    c, s = torch.tensor(0.0, dtype=torch.float64), torch.tensor(1.0, dtype=torch.float64)
    out = rotate_pairs(t, [(0, 1), (3, 4)], c, s)
    torch.testing.assert_close(out, torch.tensor([[-1.0, 0.0, 2.0, -4.0, 3.0], [-6.0, 5.0, 7.0, -9.0, 8.0]],
                                                 dtype=torch.float64))
    assert t[0, 0] == 0.0  # the input is left as it was
