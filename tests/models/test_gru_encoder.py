"""GraphGRUEncoder: the masked GRU recurrence against a float64 reference."""
from __future__ import annotations

import pytest
import torch

from trajpred.errors import ConfigError
from trajpred.models.encoders import GraphGRUEncoder


def _encoder(n_layers: int = 2, hidden: int = 4) -> GraphGRUEncoder:
    torch.manual_seed(0)
    return GraphGRUEncoder(in_features=9, out_features=3, hidden=hidden, heads=1, n_layers=n_layers,
                           neighbours=False, relative=True).double()


def _reference(enc: GraphGRUEncoder, h: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The GRU equations written out (gates r, z, n in PyTorch's order), a masked step carrying the state."""
    hidden = h.shape[2]
    state = [torch.zeros(h.shape[0], hidden, dtype=torch.float64) for _ in enc.cells]
    out = torch.zeros_like(h)
    for t in range(h.shape[1]):
        inp = h[:, t]
        for layer, cell in enumerate(enc.cells):
            gi = inp @ cell.weight_ih.T + cell.bias_ih
            gh = state[layer] @ cell.weight_hh.T + cell.bias_hh
            r = torch.sigmoid(gi[:, :hidden] + gh[:, :hidden])
            z = torch.sigmoid(gi[:, hidden:2 * hidden] + gh[:, hidden:2 * hidden])
            n = torch.tanh(gi[:, 2 * hidden:] + r * gh[:, 2 * hidden:])
            new = (1 - z) * n + z * state[layer]
            state[layer] = torch.where(mask[:, t, None], new, state[layer])
            inp = state[layer]
        out[:, t] = inp
    return out


def test_the_sequence_matches_the_written_out_recurrence_in_float64() -> None:
    enc = _encoder()
    h = torch.randn(3, 6, 4, dtype=torch.float64)
    mask = torch.tensor([[1, 1, 1, 1, 1, 1], [0, 0, 1, 1, 1, 1], [1, 1, 0, 1, 0, 1]], dtype=torch.bool)
    got = enc.sequence(h, mask)
    torch.testing.assert_close(got, _reference(enc, h, mask), rtol=0, atol=1e-12)
    # a masked step takes zero time: the state (and so the output) is the step before's
    torch.testing.assert_close(got[2, 2], got[2, 1], rtol=0, atol=0)
    torch.testing.assert_close(got[2, 4], got[2, 3], rtol=0, atol=0)
    assert bool((got[1, :2] == 0).all())


def test_leading_masked_steps_equal_the_trimmed_sequence() -> None:
    enc = _encoder(n_layers=1)
    h = torch.randn(1, 7, 4, dtype=torch.float64)
    late = torch.tensor([[0, 0, 0, 1, 1, 1, 1]], dtype=torch.bool)
    full = enc.sequence(h, late)
    trimmed = enc.sequence(h[:, 3:], torch.ones(1, 4, dtype=torch.bool))
    torch.testing.assert_close(full[:, 3:], trimmed, rtol=0, atol=1e-14)


def test_the_forward_gives_one_control_per_agent_from_the_last_step() -> None:
    enc = _encoder(hidden=8)
    a, t = 5, 4
    x = torch.randn(a, t, 9, dtype=torch.float64)
    obs_mask = torch.ones(a, t, dtype=torch.bool)
    u0 = enc(x=x, obs_mask=obs_mask, static=torch.zeros(a, 8, dtype=torch.float64),
             edge_index=torch.zeros(2, 0, dtype=torch.long), edge_time=torch.zeros(0, dtype=torch.long),
             edge_attr=torch.zeros(0, 1, dtype=torch.float64))
    assert u0.shape == (a, 3) and bool(torch.isfinite(u0).all())
    u0.sum().backward()
    assert all(c.weight_hh.grad is not None and c.weight_hh.grad.abs().sum() > 0 for c in enc.cells)


def test_sizes_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="n_layers"):
        GraphGRUEncoder(in_features=9, out_features=3, n_layers=0)
