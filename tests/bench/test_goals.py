"""The goals table of ``make bench``: figures read from hand-made benchmark results."""
from __future__ import annotations

import json

import pytest

from trajpred.bench import goals


def model_result(**h8):
    row = {"model": goals.H8, "train_samples_per_s": 100.0, "batch_samples": 128, "nodes": 11,
           "batched_ms_per_scene": 1.9, "inference_batch": 64, "latency_ms": 28.0, "torch_threads": 1,
           **h8}
    return {"machine": {"load_avg_1_5_15": [0.5, 0.4, 0.3]},
            "models": [row, {"model": goals.SEQ2SEQ, "train_samples_per_s": 250.0}]}


THREADS = {"rows": [
    {"load": "quiet", "model": "proposed", "default": True, "vs_best": 1.01},
    {"load": "loaded", "model": "seq2seq", "default": True, "vs_best": 1.46},
    {"load": "loaded", "model": "seq2seq", "default": False, "vs_best": 2.5},  # not the default: not the goal's
]}
DATA = {"sources": [{"source": "sim_highway", "build_w1_s": 0.9, "read_s": 0.3},
                    {"source": "sim_round", "build_w1_s": 1.5, "read_s": 0.6}]}


def by_goal(rows):
    return {r["goal"].split(":")[0]: r for r in rows}


def test_each_goal_is_its_ratio_and_bound():
    rows = by_goal(goals.goal_rows({"model": model_result(), "threads": THREADS, "data": DATA}))
    assert rows["training"]["measured"] == pytest.approx(0.4) and rows["training"]["met"] == "no"
    assert rows["inference"]["measured"] == pytest.approx(1.9) and rows["inference"]["met"] == "yes"
    assert "one scene alone: 28.0 ms" in rows["inference"]["how"]
    assert rows["loaded machine"]["measured"] == pytest.approx(1.46) and rows["loaded machine"]["met"] == "yes"
    # the worse source decides: 0.9 / 0.3 = 3.0 (met, the bound is inclusive) against 1.5 / 0.6 = 2.5
    assert rows["preprocessing"]["measured"] == pytest.approx(3.0) and rows["preprocessing"]["met"] == "yes"
    assert "sim_highway" in rows["preprocessing"]["how"]
    assert rows["DDP"]["met"] == "make test"


def test_missing_or_old_results_leave_their_rows_blank(tmp_path):
    old = model_result()
    del old["models"][0]["batched_ms_per_scene"]
    path = tmp_path / "model.json"
    path.write_text(json.dumps(old))
    results = goals.load_results({"model": path, "data": tmp_path / "none.json", "threads": tmp_path / "no.json"})
    assert results["data"] is None
    rows = by_goal(goals.goal_rows(results))
    assert rows["training"]["measured"] == pytest.approx(0.4)
    assert rows["inference"]["met"] == "not run" and "batched_ms_per_scene" in rows["inference"]["how"]
    assert rows["preprocessing"]["met"] == "not run"
    text = goals.report(results)
    assert "Throughput goals" in text and "0.40" in text


def test_a_result_that_is_not_json_is_named(tmp_path):
    bad = tmp_path / "model.json"
    bad.write_text("{not json")
    with pytest.raises(SystemExit, match="model.json: not a benchmark result"):
        goals.load_results({"model": bad})
