"""Tests for trajpred.metrics (DESIGN §4): values against an independent NumPy
reference and hand-worked cases, accumulation, reset, collections, errors, and a
simulated distributed reduction."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch

from trajpred.metrics import (
    ADE,
    ANLL,
    APDE,
    FDE,
    FNLL,
    NLL_METRICS,
    POINT_METRICS,
    MissRate,
    paper_metrics,
)
from trajpred.metrics import functional as F

ALL_KEYS = POINT_METRICS + NLL_METRICS
CLASSES = {"ADE": ADE, "FDE": FDE, "MR": MissRate, "APDE": APDE, "ANLL": ANLL, "FNLL": FNLL}
FUNCS = {"ADE": F.ade, "FDE": F.fde, "MR": F.miss_rate, "APDE": F.apde, "ANLL": F.anll, "FNLL": F.fnll}


# --------------------------------------------------------------------------- #
# independent float64 NumPy reference (plain loops, written from DESIGN §4)
# --------------------------------------------------------------------------- #
def np_nll(e: np.ndarray, P: np.ndarray) -> float:
    """-log N(e | 0, P) for a 2-vector e and a 2x2 SPD P, via numpy.linalg."""
    return float(math.log(2 * math.pi) + 0.5 * math.log(np.linalg.det(P)) + 0.5 * e @ np.linalg.solve(P, e))


def reference(pred, target, mask, cov=None, threshold=2.0) -> dict[str, float]:
    pred = np.asarray(pred, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    cov = None if cov is None else np.asarray(cov, dtype=np.float64)
    per = {k: [] for k in ALL_KEYS}
    for a in range(pred.shape[0]):
        steps = [k for k in range(pred.shape[1]) if mask[a, k]]
        if not steps:
            continue  # not scored at all
        last = steps[-1]
        d = [float(np.linalg.norm(pred[a, k] - target[a, k])) for k in steps]
        per["ADE"].append(sum(d) / len(d))
        per["FDE"].append(d[-1])
        per["MR"].append(1.0 if d[-1] > threshold else 0.0)
        near = []
        for k in steps:
            near.append(min(float(np.linalg.norm(pred[a, k] - target[a, j])) for j in steps))
        per["APDE"].append(sum(near) / len(near))
        if cov is not None:
            nll = [np_nll(target[a, k] - pred[a, k], cov[a, k]) for k in steps]
            per["ANLL"].append(sum(nll) / len(nll))
            per["FNLL"].append(np_nll(target[a, last] - pred[a, last], cov[a, last]))
    return {k: (sum(v) / len(v) if v else float("nan")) for k, v in per.items()}


def random_batch(seed: int, A: int = 14, T: int = 9, dtype=torch.float64, garbage: bool = True):
    """Random inputs with every mask pattern; masked steps hold NaN / zero-covariance garbage."""
    g = np.random.default_rng(seed)
    target = np.cumsum(g.normal(size=(A, T, 2)) + [1.0, 0.0], axis=1)
    pred = target + g.normal(scale=1.5, size=(A, T, 2))
    L = g.normal(scale=0.7, size=(A, T, 2, 2))
    cov = L @ np.swapaxes(L, -1, -2) + 0.05 * np.eye(2)
    mask = np.zeros((A, T), dtype=bool)
    for a in range(A):
        kind = a % 7
        if kind == 0:
            mask[a] = True  # complete future
        elif kind == 1:
            mask[a, : g.integers(1, T)] = True  # leaves early
        elif kind == 2:
            mask[a, g.integers(1, T):] = True  # enters late
        elif kind == 3:
            s = g.integers(0, T - 2)
            mask[a, s: s + 2] = True  # enters late and leaves early
        elif kind == 4:
            mask[a] = g.random(T) < 0.5  # gaps
        elif kind == 5:
            pass  # fully masked: not scored
        else:
            mask[a, g.integers(0, T)] = True  # a single valid step
    if garbage:
        pred[~mask] = np.nan
        target[~mask] = np.nan
        cov[~mask] = 0.0
    t = lambda x: torch.tensor(x, dtype=dtype)  # noqa: E731
    return t(pred), t(target), torch.tensor(mask), t(cov)


def run_class(key, pred, target, mask, cov, **kw):
    m = CLASSES[key](**kw)
    m.update(pred, target, mask, cov=cov)
    return m.compute()


# --------------------------------------------------------------------------- #
# against the reference
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("seed", range(6))
def test_matches_numpy_reference(seed):
    pred, target, mask, cov = random_batch(seed)
    ref = reference(pred.numpy(), target.numpy(), mask.numpy(), cov.numpy())
    coll = paper_metrics()
    coll.update(pred, target, mask, cov=cov)
    got = coll.compute()
    assert set(got) == set(ALL_KEYS)
    for key in ALL_KEYS:
        args = (pred, target, mask) if key in POINT_METRICS else (pred, target, mask, cov)
        assert math.isfinite(ref[key])
        assert got[key].item() == pytest.approx(ref[key], abs=1e-6), key
        assert run_class(key, pred, target, mask, cov).item() == pytest.approx(ref[key], abs=1e-6), key
        assert FUNCS[key](*args).item() == pytest.approx(ref[key], abs=1e-6), key


def test_matches_reference_float32_inputs_and_other_threshold():
    pred, target, mask, cov = random_batch(11, A=30, T=12, dtype=torch.float32)
    ref = reference(pred.numpy(), target.numpy(), mask.numpy(), cov.numpy(), threshold=1.0)
    coll = paper_metrics(miss_threshold=1.0)
    coll.update(pred, target, mask, cov=cov)
    got = coll.compute()
    for key in ALL_KEYS:
        assert got[key].dtype == torch.float64
        assert got[key].item() == pytest.approx(ref[key], abs=1e-6), key
    # the threshold matters: 2 m gives another MR on the same data
    ref2 = reference(pred.numpy(), target.numpy(), mask.numpy(), cov.numpy(), threshold=2.0)
    assert ref2["MR"] != ref["MR"]
    assert run_class("MR", pred, target, mask, cov).item() == pytest.approx(ref2["MR"], abs=1e-12)


def test_apde_ignores_missing_ground_truth_not_origin():
    # One agent, GT valid only at step 1 = (10, 0); step 0 GT missing (stored as 0, 0).
    # Pred at step 1 = (1, 0). Nearest *valid* GT is (10, 0): APDE = 9.
    # (MTP-GO's convention would see a GT point at the origin and report 1.)
    pred = torch.tensor([[[0.0, 0.0], [1.0, 0.0]]])
    target = torch.tensor([[[0.0, 0.0], [10.0, 0.0]]])
    mask = torch.tensor([[False, True]])
    assert F.apde(pred, target, mask).item() == pytest.approx(9.0)


# --------------------------------------------------------------------------- #
# hand-worked cases
# --------------------------------------------------------------------------- #
def hand_batch():
    """Three agents, T = 3.

    Agent 0 (complete): GT (0,0) (10,0) (20,0); pred (0,3) (10,4) (17,4)
        errors pred-GT: (0,3) (0,4) (-3,4) -> norms 3, 4, 5 (3-4-5 triangle)
        ADE_0 = (3+4+5)/3 = 4;  FDE_0 = 5 -> miss (5 > 2)
        APDE_0: GT points 10 m apart, every pred point is nearest to its own step's
        GT: (0,3)->(0,0) 3; (10,4)->(10,0) 4; (17,4)->(20,0) 5 [(10,0) is sqrt(65)]
        -> APDE_0 = 4
    Agent 1 (masked after step 2, i.e. valid steps 0 and 1 only):
        GT (0,0) (1,0) [step 2 masked: GT (1,2), pred NaN]
        pred (1,0) (1,2)
        errors: (1,0) (0,2) -> norms 1, 2
        ADE_1 = 1.5; FDE_1 = 2 at its last valid step 1 -> NOT a miss (2 > 2 false)
        APDE_1: (1,0) is nearest to GT (1,0): 0; (1,2) -> GT (1,0): 2; the masked GT
        (1,2) would give 0 but is not a candidate -> APDE_1 = (0+2)/2 = 1
    Agent 2: fully masked (all NaN) -> not scored.

    Totals: ADE = (4+1.5)/2 = 2.75; FDE = (5+2)/2 = 3.5; MR = 1/2; APDE = (4+1)/2 = 2.5
    """
    nan = float("nan")
    pred = torch.tensor([
        [[0.0, 3.0], [10.0, 4.0], [17.0, 4.0]],
        [[1.0, 0.0], [1.0, 2.0], [nan, nan]],
        [[nan, nan]] * 3,
    ], dtype=torch.float64)
    target = torch.tensor([
        [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]],
        [[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]],
        [[nan, nan]] * 3,
    ], dtype=torch.float64)
    mask = torch.tensor([[True, True, True], [True, True, False], [False, False, False]])
    # covariances: agent 0 diag(1, 4) everywhere; agent 1 identity at valid steps and
    # a zero (singular) matrix at its masked step; agent 2 all NaN.
    cov = torch.zeros(3, 3, 2, 2, dtype=torch.float64)
    cov[0] = torch.diag(torch.tensor([1.0, 4.0], dtype=torch.float64))
    cov[1, :2] = torch.eye(2, dtype=torch.float64)
    cov[2] = nan
    return pred, target, mask, cov


def test_hand_point_metrics():
    pred, target, mask, cov = hand_batch()
    expected = {"ADE": 2.75, "FDE": 3.5, "MR": 0.5, "APDE": 2.5}
    for key, value in expected.items():
        assert run_class(key, pred, target, mask, None).item() == pytest.approx(value, abs=1e-12), key
        # the point metrics ignore cov entirely
        assert run_class(key, pred, target, mask, cov).item() == pytest.approx(value, abs=1e-12), key


def test_hand_nll_diagonal_covariance():
    pred, target, mask, cov = hand_batch()
    # -log N(x | m, P) = log(2 pi) + 0.5 log det P + 0.5 e^T P^-1 e
    # Agent 0, P = diag(1, 4): 0.5 log det = 0.5 log 4 = log 2;  e^T P^-1 e = ex^2 + ey^2 / 4
    #   step 0 e = (0,-3): 9/4 = 2.25 -> 0.5 * 2.25 = 1.125
    #   step 1 e = (0,-4): 16/4 = 4   -> 2
    #   step 2 e = (3,-4): 9 + 4 = 13 -> 6.5
    #   ANLL_0 = log(2 pi) + log 2 + (1.125 + 2 + 6.5)/3 = log(4 pi) + 77/24 = 2.531024 + 3.208333 = 5.739358
    #   FNLL_0 = log(4 pi) + 6.5 = 9.031024
    # Agent 1, P = I: 0.5 log det = 0; e^T e = 1, 4 -> 0.5, 2
    #   ANLL_1 = log(2 pi) + 1.25 = 3.087877;  FNLL_1 = log(2 pi) + 2 = 3.837877
    #   (its zero covariance at the masked step would give log 0 = -inf if it were read)
    # ANLL = (5.739358 + 3.087877)/2 = 4.413617;  FNLL = (9.031024 + 3.837877)/2 = 6.434451
    anll0 = math.log(4 * math.pi) + 77 / 24
    fnll0 = math.log(4 * math.pi) + 6.5
    anll1 = math.log(2 * math.pi) + 1.25
    fnll1 = math.log(2 * math.pi) + 2.0
    assert (anll0 + anll1) / 2 == pytest.approx(4.413617, abs=1e-6)
    assert (fnll0 + fnll1) / 2 == pytest.approx(6.434451, abs=1e-6)
    assert run_class("ANLL", pred, target, mask, cov).item() == pytest.approx((anll0 + anll1) / 2, abs=1e-12)
    assert run_class("FNLL", pred, target, mask, cov).item() == pytest.approx((fnll0 + fnll1) / 2, abs=1e-12)


def test_gaussian_nll_2d_full_covariance_matches_torch_distributions():
    g = torch.Generator().manual_seed(0)
    L = torch.randn(50, 2, 2, generator=g, dtype=torch.float64)
    cov = L @ L.transpose(-1, -2) + 0.1 * torch.eye(2, dtype=torch.float64)
    err = torch.randn(50, 2, generator=g, dtype=torch.float64)
    ref = -torch.distributions.MultivariateNormal(torch.zeros(2, dtype=torch.float64), cov).log_prob(err)
    torch.testing.assert_close(F.gaussian_nll_2d(err, cov), ref)


# --------------------------------------------------------------------------- #
# accumulation, reset, collection
# --------------------------------------------------------------------------- #
def test_two_updates_equal_one_concatenated_update():
    pred, target, mask, cov = random_batch(3, A=21)
    split = 8
    for key in ALL_KEYS:
        one = CLASSES[key]()
        one.update(pred, target, mask, cov=cov)
        two = CLASSES[key]()
        two.update(pred[:split], target[:split], mask[:split], cov=cov[:split])
        two.update(pred[split:], target[split:], mask[split:], cov=cov[split:])
        assert two.compute().item() == pytest.approx(one.compute().item(), abs=1e-12), key
    # batches with different horizons T also accumulate per agent
    p2, t2, m2, c2 = random_batch(4, A=5, T=4)
    ref = reference(torch.cat([pred[:, :4], p2]).numpy(), torch.cat([target[:, :4], t2]).numpy(),
                    torch.cat([mask[:, :4], m2]).numpy(), torch.cat([cov[:, :4], c2]).numpy())
    coll = paper_metrics()
    coll.update(pred[:, :4], target[:, :4], mask[:, :4], cov=cov[:, :4])
    coll.update(p2, t2, m2, cov=c2)
    for key, v in coll.compute().items():
        assert v.item() == pytest.approx(ref[key], abs=1e-6), key


def test_reset():
    pred, target, mask, cov = random_batch(5)
    p2, t2, m2, c2 = random_batch(6)
    ref2 = reference(p2.numpy(), t2.numpy(), m2.numpy(), c2.numpy())
    coll = paper_metrics()
    coll.update(pred, target, mask, cov=cov)
    coll.compute()
    coll.reset()
    for m in coll.values():
        for name in m._defaults:
            assert getattr(m, name).item() == 0, name
    coll.update(p2, t2, m2, cov=c2)
    for key, v in coll.compute().items():
        assert v.item() == pytest.approx(ref2[key], abs=1e-6), key


def test_collection_has_six_distinct_correct_values():
    # Agent data chosen so that the *counts* of all six metrics are equal after update
    # and sums differ: a merging bug (compute groups) would show as equal values.
    pred, target, mask, cov = random_batch(7)
    ref = reference(pred.numpy(), target.numpy(), mask.numpy(), cov.numpy())
    coll = paper_metrics()
    assert list(coll.keys()) and set(coll.keys()) == set(ALL_KEYS)
    for _ in range(2):  # compute groups are formed after the first update
        coll.update(pred, target, mask, cov=cov)
    got = {k: v.item() for k, v in coll.compute().items()}
    assert len(set(got.values())) == 6
    for key in ALL_KEYS:
        assert got[key] == pytest.approx(ref[key], abs=1e-6), key
    # every state name is unique across the six metrics (sum_<key>, count_<key>)
    names = [n for m in coll.values() for n in m._defaults]
    assert len(names) == len(set(names)) == 12
    assert "sum_ade" in names and "count_fnll" in names


def test_point_only_collection_without_cov():
    pred, target, mask, _ = random_batch(8)
    ref = reference(pred.numpy(), target.numpy(), mask.numpy())
    coll = paper_metrics(include_nll=False)
    assert set(coll.keys()) == set(POINT_METRICS)
    coll.update(pred, target, mask)
    for key, v in coll.compute().items():
        assert v.item() == pytest.approx(ref[key], abs=1e-6), key


def test_metric_attributes():
    for key, cls in CLASSES.items():
        assert cls.full_state_update is False
        assert cls.higher_is_better is False
        assert cls.is_differentiable is (key != "MR")
        m = cls()
        for name, fx in m._reductions.items():
            assert name.endswith("_" + key.lower())
            assert fx is not None and fx.__name__ == "dim_zero_sum"


def test_masked_garbage_does_not_leak_into_gradients():
    pred, target, mask, cov = random_batch(9)
    pred = pred.clone().requires_grad_(True)
    cov = cov.clone().requires_grad_(True)
    loss = sum(FUNCS[k](pred, target, mask) for k in ("ADE", "FDE", "APDE")) \
        + F.anll(pred, target, mask, cov) + F.fnll(pred, target, mask, cov)
    assert torch.isfinite(loss)
    loss.backward()
    assert torch.isfinite(pred.grad).all() and torch.isfinite(cov.grad).all()
    assert (pred.grad[~mask] == 0).all()


# --------------------------------------------------------------------------- #
# errors, empty input
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("key", NLL_METRICS)
def test_missing_cov_raises_clear_message(key):
    pred, target, mask, _ = random_batch(0)
    with pytest.raises(ValueError, match=rf"{key} needs a covariance \[A, T, 2, 2\]; the model returned none"):
        CLASSES[key]().update(pred, target, mask)
    with pytest.raises(ValueError, match="needs a covariance"):
        paper_metrics().update(pred, target, mask, cov=None)


def _bad_cases():
    A, T = 3, 4
    p = torch.zeros(A, T, 2)
    m = torch.ones(A, T, dtype=torch.bool)
    c = torch.eye(2).expand(A, T, 2, 2)
    return [
        ("pred", (torch.zeros(A, T, 3), p, m, c), r"`pred` must have shape \[A, T, 2\]"),
        ("pred", (torch.zeros(A * T, 2), torch.zeros(A * T, 2), m, c), r"`pred` must have shape"),
        ("target", (p, torch.zeros(A, T + 1, 2), m, c), r"`target` must have the shape of `pred`"),
        ("mask", (p, p, torch.ones(A, T + 1, dtype=torch.bool), c), r"`mask` must have shape \[A, T\]"),
        ("mask", (p, p, torch.ones(A, T), c), r"`mask` must be a bool tensor"),
        ("cov", (p, p, m, torch.eye(2).expand(A, T - 1, 2, 2)), r"`cov` must have shape \[A, T, 2, 2\]"),
        ("cov", (p, p, m, torch.ones(A, T, 2)), r"`cov` must have shape"),
        ("int", (p.long(), p.long(), m, c), r"floating-point"),
    ]


@pytest.mark.parametrize("what,args,msg", _bad_cases())
def test_bad_shapes_raise(what, args, msg):
    pred, target, mask, cov = args
    keys = NLL_METRICS if what == "cov" else ALL_KEYS
    for key in keys:
        with pytest.raises(ValueError, match=msg):
            CLASSES[key]().update(pred, target, mask, cov=cov)


def test_bad_threshold_raises():
    for bad in (0.0, -1.0, float("nan"), float("inf"), "two"):
        with pytest.raises(ValueError, match="threshold"):
            MissRate(threshold=bad)


def test_nothing_scored_returns_nan_then_recovers():
    empty = (torch.zeros(0, 5, 2), torch.zeros(0, 5, 2), torch.zeros(0, 5, dtype=torch.bool),
             torch.zeros(0, 5, 2, 2))
    A, T = 4, 5
    all_masked = (torch.full((A, T, 2), float("nan")), torch.full((A, T, 2), float("nan")),
                  torch.zeros(A, T, dtype=torch.bool), torch.zeros(A, T, 2, 2))
    no_steps = (torch.zeros(A, 0, 2), torch.zeros(A, 0, 2), torch.zeros(A, 0, dtype=torch.bool),
                torch.zeros(A, 0, 2, 2))
    coll = paper_metrics()
    for batch in (empty, all_masked, no_steps):
        pred, target, mask, cov = batch
        coll.update(pred, target, mask, cov=cov)
        for key, v in coll.compute().items():
            assert torch.isnan(v), key
        for key in ALL_KEYS:
            args = (pred, target, mask) if key in POINT_METRICS else (pred, target, mask, cov)
            assert torch.isnan(FUNCS[key](*args)), key
    # empty updates leave the states at zero: a real batch afterwards is scored as if alone
    pred, target, mask, cov = random_batch(10)
    ref = reference(pred.numpy(), target.numpy(), mask.numpy(), cov.numpy())
    coll.update(pred, target, mask, cov=cov)
    for key, v in coll.compute().items():
        assert v.item() == pytest.approx(ref[key], abs=1e-6), key


def test_compute_before_any_update_is_nan():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torchmetrics warns about compute before update
        for cls in CLASSES.values():
            assert torch.isnan(cls().compute())


# --------------------------------------------------------------------------- #
# simulated distributed reduction (two "ranks")
# --------------------------------------------------------------------------- #
def _two_ranks(key, pred, target, mask, cov, split):
    r0, r1 = CLASSES[key](), CLASSES[key]()
    r0.update(pred[:split], target[:split], mask[:split], cov=cov[:split])
    r1.update(pred[split:], target[split:], mask[split:], cov=cov[split:])
    return r0, r1


@pytest.mark.parametrize("split", [0, 6, 13])  # 0: one rank saw no agent at all
def test_distributed_reduction(split):
    pred, target, mask, cov = random_batch(12, A=19)
    for key in ALL_KEYS:
        single = CLASSES[key]()
        single.update(pred, target, mask, cov=cov)
        expected = single.compute().item()

        # (a) torchmetrics' merge_state
        r0, r1 = _two_ranks(key, pred, target, mask, cov, split)
        r0.merge_state(r1)
        assert r0.compute().item() == pytest.approx(expected, abs=1e-12), key

        # (b) the real sync path with a fake all_gather: each state is gathered from
        # both ranks, stacked and reduced with its dist_reduce_fx
        r0, r1 = _two_ranks(key, pred, target, mask, cov, split)
        r0_local = type(r0).compute(r0).item()
        other = {id(getattr(r0, n)): getattr(r1, n) for n in r0._reductions}

        def fake_all_gather(x, group=None):
            return [x, other[id(x)]]

        r0.sync(dist_sync_fn=fake_all_gather, distributed_available=lambda: True)
        # the wrapped r0.compute() would try to sync again; call the unwrapped method
        assert type(r0).compute(r0).item() == pytest.approx(expected, abs=1e-12), key
        r0.unsync()  # back to the local state
        assert r0.compute().item() == pytest.approx(r0_local, abs=1e-12, nan_ok=True), key


def test_metrics_take_the_prediction_and_read_what_they_need() -> None:
    from trajpred.contract import Prediction

    g = torch.Generator().manual_seed(5)
    mean, target = torch.randn(4, 3, 2, generator=g), torch.randn(4, 3, 2, generator=g)
    L = torch.randn(4, 3, 2, 2, generator=g).tril() + 2 * torch.eye(2)
    cov = L @ L.mT
    mask = torch.tensor([[1, 1, 1], [1, 0, 0], [0, 0, 0], [1, 1, 0]], dtype=torch.bool)
    by_parts, by_pred, point = paper_metrics(), paper_metrics(), paper_metrics()
    by_parts.update(mean, target, mask, cov=cov)
    by_pred.update(Prediction(mean=mean, cov=cov), target, mask)
    point.update(Prediction(mean=mean), target, mask)  # a point predictor: no density
    parts, pred, pt = by_parts.compute(), by_pred.compute(), point.compute()
    ref = reference(mean, target, mask, cov)
    for key in ALL_KEYS:
        assert float(pred[key]) == float(parts[key]) == pytest.approx(ref[key], abs=1e-9)
    assert all(float(pt[k]) == float(parts[k]) for k in POINT_METRICS)
    assert all(math.isnan(float(pt[k])) for k in NLL_METRICS)
    with pytest.raises(ValueError):  # given as a tensor, a missing covariance is still an error
        ANLL().update(mean, target, mask)
