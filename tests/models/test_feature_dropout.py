"""The encoders' feature dropout (``encoder.feature_dropout``): training-only, before the head, not on the skip."""
from __future__ import annotations

import pytest
import torch

from trajpred.errors import ConfigError
from trajpred.models.encoders import GraphGRUEncoder, MixedMambaEncoder, SingleMambaEncoder

ENCODERS = [SingleMambaEncoder, MixedMambaEncoder, GraphGRUEncoder]


def _build(cls, feature_dropout: float, history_skip: int = 0, seed: int = 0):
    torch.manual_seed(seed)
    return cls(in_features=9, out_features=5, hidden=8, heads=2, relative=True, neighbours=False,
               history_skip=history_skip, feature_dropout=feature_dropout).double()


def _fields(n: int = 3, t: int = 5, seed: int = 1):
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(n, t, dtype=torch.bool)
    mask[1, :2] = False
    return dict(x=torch.randn(n, t, 9, generator=g, dtype=torch.float64), obs_mask=mask,
                static=torch.zeros(n, 8, dtype=torch.float64), edge_index=torch.empty(2, 0, dtype=torch.long),
                edge_time=torch.empty(0, dtype=torch.long), edge_attr=torch.empty(0, 1, dtype=torch.float64))


@pytest.mark.parametrize("cls", ENCODERS)
def test_the_dropout_draws_no_weights_and_is_the_identity_in_evaluation(cls) -> None:
    plain = _build(cls, 0.0)
    after_plain = torch.rand(())
    dropped = _build(cls, 0.4)
    assert torch.rand(()) == after_plain  # building it draws nothing: every weight starts as without it
    assert all(torch.equal(p, q) for p, q in zip(plain.parameters(), dropped.parameters()))
    fields = _fields()
    torch.testing.assert_close(dropped.eval()(**fields), plain.eval()(**fields), rtol=0, atol=0)


def test_in_training_it_drops_the_last_step_features_and_scales_the_kept_ones() -> None:
    enc = _build(SingleMambaEncoder, 0.5).train()
    fields = _fields()
    features = enc.sequence(enc.graph(**fields), fields["obs_mask"])[:, -1]
    torch.manual_seed(7)
    got = enc(**fields)
    torch.manual_seed(7)
    keep = torch.nn.functional.dropout(torch.ones_like(features), p=0.5)  # the mask the layer draws, times 2
    assert set(keep.unique().tolist()) == {0.0, 2.0}
    torch.testing.assert_close(got, enc.head(features * keep), rtol=0, atol=1e-12)


def test_the_skip_path_is_not_dropped() -> None:
    enc = _build(MixedMambaEncoder, 0.99, history_skip=2).train()
    fields = _fields()
    with torch.no_grad():
        enc.head.weight.zero_()
        enc.skip_weight.zero_()
        enc.skip_weight[0, 7 + 2] = 10.0  # output 0 is the last step's vx (scale 10 m/s) plus the head's bias
    torch.testing.assert_close(enc(**fields)[:, 0], enc.head.bias[0] + fields["x"][:, -1, 2], rtol=0, atol=1e-12)


def test_zero_dropout_leaves_the_random_stream_alone_in_training() -> None:
    enc = _build(GraphGRUEncoder, 0.0).train()
    torch.manual_seed(3)
    enc(**_fields())
    after = torch.rand(())
    torch.manual_seed(3)
    assert torch.rand(()) == after  # no mask was drawn: the defaults train as before the option existed


@pytest.mark.parametrize("bad", [-0.1, 1.0, 1, True, "0.2", float("nan")])
def test_a_bad_rate_is_refused_by_name(bad) -> None:
    with pytest.raises(ConfigError, match=r"encoder.feature_dropout=.*expected a number in \[0, 1\)"):
        MixedMambaEncoder(in_features=9, out_features=5, feature_dropout=bad)
