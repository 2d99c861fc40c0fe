import pytest
import torch
from torch_geometric.data import Batch

from trajpred.models.encoders import MixedMambaEncoder, SingleMambaEncoder


def _fields(b):
    return dict(
        x=b.x, obs_mask=b.obs_mask, static=b.static, edge_index=b.edge_index, edge_time=b.edge_time, edge_attr=b.edge_attr
    )


@pytest.mark.parametrize("cls", [SingleMambaEncoder, MixedMambaEncoder])
def test_encoder_shapes_and_batch_independence(cls, scene):
    torch.manual_seed(0)
    enc = cls(in_features=9, out_features=6, hidden=16, heads=2).double()
    g = torch.Generator().manual_seed(1)
    s1 = scene(n_nodes=4, obs_len=7, late={3: 2}, generator=g)
    s2 = scene(n_nodes=3, obs_len=7, generator=g)
    u = enc(**_fields(Batch.from_data_list([s1, s2])))
    assert u.shape == (7, 6) and torch.isfinite(u).all()
    torch.testing.assert_close(u[:4], enc(**_fields(Batch.from_data_list([s1]))), rtol=1e-12, atol=1e-12)


def test_single_encoder_is_causal_in_time(scene):
    """u_0 of the single (causal) encoder depends on all steps; its per-step outputs only on the past."""
    torch.manual_seed(0)
    enc = SingleMambaEncoder(in_features=9, out_features=4, hidden=16, heads=2).double()
    h = torch.randn(3, 8, 16, dtype=torch.float64)
    mask = torch.ones(3, 8, dtype=torch.bool)
    out = enc.sequence(h, mask)
    h2 = h.clone()
    h2[:, -1] += torch.randn(3, 16, dtype=torch.float64)
    torch.testing.assert_close(enc.sequence(h2, mask)[:, :-1], out[:, :-1], rtol=0, atol=0)


def test_mixed_reversed_branch_sees_reversed_time():
    torch.manual_seed(0)
    enc = MixedMambaEncoder(in_features=9, out_features=4, hidden=16, heads=2).double()
    L = 8
    h = torch.randn(3, L, 16, dtype=torch.float64)
    mask = torch.ones(3, L, dtype=torch.bool)
    rev = enc.reversed_sequence(h, mask)
    fwd = enc.forward_branch(h, mask)

    # Changing only the LAST step changes the reversed branch at the FIRST step
    # (r_t summarises steps t..L-1), but not the forward branch before L-1.
    h_last = h.clone()
    h_last[:, -1] += torch.randn(3, 16, dtype=torch.float64)  # not uniform: LayerNorm removes a uniform shift
    assert (enc.reversed_sequence(h_last, mask)[:, 0] - rev[:, 0]).abs().amax() > 1e-6
    torch.testing.assert_close(enc.forward_branch(h_last, mask)[:, :-1], fwd[:, :-1], rtol=0, atol=0)

    # Changing only the FIRST step leaves the reversed branch unchanged after step 0.
    h_first = h.clone()
    h_first[:, 0] += torch.randn(3, 16, dtype=torch.float64)
    torch.testing.assert_close(enc.reversed_sequence(h_first, mask)[:, 1:], rev[:, 1:], rtol=0, atol=0)

    # The reversed branch is the (separately parametrised) block run on flipped time.
    torch.testing.assert_close(rev, enc.reverse_branch(h.flip(1), mask).flip(1))

    # And the mixed combination is final(fwd + rev * h).
    torch.testing.assert_close(enc.sequence(h, mask), enc.final(fwd + rev * h, mask))


def test_mixed_reversed_branch_with_late_agent():
    """With leading masked steps, the reversed branch sees them as trailing masked steps: outputs there are 0
    and the observed part equals the branch on the trimmed sequence."""
    torch.manual_seed(0)
    enc = MixedMambaEncoder(in_features=9, out_features=4, hidden=16, heads=2).double()
    L, first = 8, 3
    h = torch.randn(1, L, 16, dtype=torch.float64)
    h[:, :first] = 0.0
    mask = torch.ones(1, L, dtype=torch.bool)
    mask[:, :first] = False
    rev = enc.reversed_sequence(h, mask)
    assert rev[:, :first].abs().max() == 0
    torch.testing.assert_close(rev[:, first:], enc.reversed_sequence(h[:, first:], mask[:, first:]), rtol=1e-12, atol=1e-12)
