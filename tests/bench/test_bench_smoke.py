"""Smoke tests of ``make bench-data`` / ``make bench-model`` at tiny sizes (``--quick``)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest

from trajpred.bench import data as bench_data
from trajpred.bench import model as bench_model


def _positive_finite(row: dict, keys) -> None:
    for key in keys:
        value = row[key]
        assert isinstance(value, (int, float)) and not isinstance(value, bool), (key, value)
        assert math.isfinite(value) and value > 0, (key, value)


def test_bench_data_quick(tmp_path, capsys):
    pytest.importorskip("sumo", reason="the simulated recordings need the eclipse-sumo wheel")
    out = tmp_path / "bench_data.json"
    result = bench_data.main(["--quick", "--cache-dir", str(tmp_path / "cache"), "--out", str(out)])

    assert [r["source"] for r in result["sources"]] == list(bench_data.DATASETS)
    for row in result["sources"]:
        _positive_finite(row, ("recordings", "input_rows", "samples", "read_s", "preprocess_s", "input_rows_per_s",
                               "samples_per_s", "build_w1_s", "build_w2_s"))
        ref = row["reference"]
        assert ref["identical"] is True
        _positive_finite(ref, ("ref_samples", "ref_s", "ref_samples_per_s", "ours_samples_per_s", "speed_ratio"))
    extrapolation = result["highd_extrapolation"]
    assert len(extrapolation) == len(bench_data.HIGHD_ROWS_PER_RECORDING)
    for row in extrapolation:
        _positive_finite(row, ("total_rows", "est_samples", "est_w1_s", "est_w2_s", "est_memory_gib",
                               "speedup_2_workers"))
    assert json.loads(out.read_text())["sources"][0]["source"] == "sim_highway"
    printed = capsys.readouterr().out
    for text in ("machine: CPU", "input rows/s", "ours/reference", "2 workers"):
        assert text in printed


def test_bench_model_quick(tmp_path, capsys):
    out = tmp_path / "bench_model.json"
    result = bench_model.main(["--quick", "--out", str(out)])

    rows = {r["model"]: r for r in result["models"]}
    expected = ({f"{e}/{d}/{y}" for e, d, y in bench_model.COMBOS} | set(bench_model.BASELINES)
                | set(bench_model.VARIANTS))
    assert set(rows) == expected and len(bench_model.COMBOS) == 8
    for name, row in rows.items():
        _positive_finite(row, ("latency_ms", "latency_p90_ms", "batched_ms_per_scene"))
        if row["kind"] in ("cv", "ca"):
            assert row["params"] == 0 and "train_samples_per_s" not in row
        else:
            _positive_finite(row, ("params", "train_step_s", "train_samples_per_s"))
            peak = row["train_peak_mib"]
            assert peak is None or (math.isfinite(peak) and peak >= 0), (name, peak)
    scan = {r["impl"]: r for r in result["scan"]}
    assert set(scan) == {"selective_scan", "selective_scan_ops", "selective_scan_reference", "ratio reference / ours",
                         "ratio torch ops / ours"}
    for row in scan.values():
        _positive_finite(row, ("forward_ms", "fwd_bwd_ms"))
    assert json.loads(out.read_text())["models"][0]["model"] == "mixed/graph/ssm"
    printed = capsys.readouterr().out
    for text in ("machine: CPU", "train samples/s", "latency ms/scene", "selective_scan_reference"):
        assert text in printed



@pytest.mark.slow  # 8 fresh interpreters, about a minute on 2 cores
def test_bench_threads_quick_measures_quiet_and_loaded(capsys, tmp_path):
    from trajpred.bench import threads as bench_threads

    result = bench_threads.main(["--quick", "--out", str(tmp_path / "threads.json")])
    assert json.loads((tmp_path / "threads.json").read_text())["rows"] == result["rows"]
    rows = result["rows"]
    assert {r["load"] for r in rows} == {"quiet", "loaded"}
    assert {r["policy"] for r in rows} == {label for label, _ in bench_threads.POLICIES}
    for load in ("quiet", "loaded"):
        mine = [r for r in rows if r["load"] == load]
        assert min(r["vs_best"] for r in mine) == 1.0 and sum(r["default"] for r in mine) == 1
        _positive_finite(mine[0], ("step_s", "vs_best"))
    assert "default within" in capsys.readouterr().out
    leftover = subprocess.run(["pgrep", "-f", "while True: pass"], capture_output=True, text=True)
    assert leftover.stdout.strip() == ""  # the busy process it started is stopped


def test_importing_trajpred_sets_the_passive_wait_policy_unless_the_user_chose():
    code = "import os, trajpred; print(os.environ['OMP_WAIT_POLICY'])"
    unset = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    mine = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=unset)
    assert mine.stdout.strip() == "PASSIVE"
    theirs = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env={**unset, "OMP_WAIT_POLICY": "ACTIVE"})
    assert theirs.stdout.strip() == "ACTIVE"


@pytest.mark.slow
def test_bench_compiled_latency_is_the_eager_function():
    # torch.compile of the paper's model (tiny sizes): same predictions as eager, timed both ways.
    from trajpred.bench.model import QUICK, bench_compiled

    row = bench_compiled(data="sim_highway", model="proposed", encoder="mixed", decoder="graph", dynamics="ssm",
                         sizes=QUICK)
    assert row["max_abs_diff_m"] < 1e-4
    assert row["eager_ms"] > 0 and row["compiled_ms"] > 0 and row["compile_s"] > 0
    assert row["speedup"] == pytest.approx(row["eager_ms"] / row["compiled_ms"])
