"""The mode-pick diagnostic (python -m trajpred.runs.modes) against a hand-computed case."""
import pytest
import torch

from trajpred.contract import Prediction
from trajpred.errors import TrajpredError
from trajpred.runs import modes


def _case():
    """Agent 0: mode 0 misses by 3 m at both steps, mode 1 by 1 and 2 m; agent 1 is scored at step 0 only
    (its mode 0 misses by 1 m there, 99 m at the masked step; mode 1 by 2 m); agent 2 has no scored step."""
    mu = torch.tensor([
        [[[3.0, 0.0], [3.0, 0.0]], [[1.0, 0.0], [0.0, 2.0]]],
        [[[0.0, 1.0], [99.0, 99.0]], [[2.0, 0.0], [0.0, 0.0]]],
        [[[5.0, 5.0], [5.0, 5.0]], [[5.0, 5.0], [5.0, 5.0]]],
    ], dtype=torch.float64)
    prob = torch.tensor([[0.75, 0.25], [0.6, 0.4], [0.5, 0.5]], dtype=torch.float64)
    mask = torch.tensor([[True, True], [True, False], [False, False]])
    return Prediction.from_modes(mu, prob), torch.zeros(3, 2, 2, dtype=torch.float64), mask


def test_mode_pick_by_hand():
    pred, target, mask = _case()
    got = modes.mode_pick_compute([modes.mode_pick_update(pred, target, mask)])
    # agent 0 picks mode 0 (ADE 3, FDE 3; its best is mode 1: 1.5, 2); agent 1 picks mode 0, its best (1, 1)
    assert got == pytest.approx({"n": 2, "ade": 2.0, "fde": 2.0, "min_ade": 1.25, "min_fde": 1.5,
                                 "picked_best": 0.5, "max_prob": 0.675})


def test_batches_pool_to_the_whole_split():
    pred, target, mask = _case()
    whole = modes.mode_pick_compute([modes.mode_pick_update(pred, target, mask)])
    parts = [modes.mode_pick_update(Prediction.from_modes(pred.mode_mean[s], pred.mode_prob[s]), target[s], mask[s])
             for s in (slice(0, 1), slice(1, 3))]
    assert modes.mode_pick_compute(parts) == pytest.approx(whole)


def test_nothing_to_score_or_to_pick_is_a_clear_error(tmp_path, capsys):
    pred, target, mask = _case()
    with pytest.raises(TrajpredError, match="no scored agent"):
        modes.mode_pick_compute([modes.mode_pick_update(pred, target, torch.zeros_like(mask))])
    with pytest.raises(TrajpredError, match="not a multi-modal prediction"):
        modes.mode_pick_update(Prediction(mean=pred.mean), target, mask)
    assert modes.main([str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "missing" in err and "Traceback" not in err
