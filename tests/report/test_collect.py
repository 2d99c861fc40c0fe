"""collect_runs / status_of_runs: reading metrics.json files into a frame."""
from __future__ import annotations

import math
import os
from pathlib import Path

from trajpred.report.collect import COLUMNS, collect_runs, find_metrics_files, status_of_runs


def test_columns_and_one_row_per_run_and_dataset(tmp_path: Path, make_run, metrics) -> None:
    run = make_run("a/b/c", row="H8", seed=3,
                   values=metrics(0.31, fde=1.2, mr=0.1, apde=0.3, anll=None, fnll=1.8))
    # A second dataset in the same run gives a second row.
    doc = (run / "metrics.json").read_text()
    (run / "metrics.json").write_text(
        doc.replace('"metrics": {', '"metrics": {"sim_round": {"ADE": 1.5}, '))
    frame = collect_runs([tmp_path / "outputs"])
    assert list(frame.columns) == list(COLUMNS)
    assert sorted(frame["dataset"]) == ["sim_highway", "sim_round"]
    hw = frame[frame["dataset"] == "sim_highway"].iloc[0]
    assert (hw["status"], hw["table"], hw["row"], int(hw["seed"])) == ("ok", "table2", "H8", 3)
    assert (hw["encoder"], hw["decoder"], hw["dynamics"]) == ("mixed", "graph", "ssm")
    assert hw["ADE"] == 0.31 and hw["FNLL"] == 1.8 and math.isnan(hw["ANLL"])
    rd = frame[frame["dataset"] == "sim_round"].iloc[0]
    assert rd["ADE"] == 1.5 and math.isnan(rd["FDE"])  # missing metric -> NaN


def test_rows_come_from_json_not_directory_names(tmp_path: Path, make_run, metrics) -> None:
    make_run("H3_misleading_name", row="H5", values=metrics(0.4))
    frame = collect_runs([tmp_path / "outputs"])
    assert list(frame["row"]) == ["H5"]


def test_bad_files_become_failed_rows(tmp_path: Path, make_run, metrics) -> None:
    root = tmp_path / "outputs"
    (root / "trunc").mkdir(parents=True)
    (root / "trunc" / "metrics.json").write_text('{"status": "ok", "metr')
    (root / "list").mkdir()
    (root / "list" / "metrics.json").write_text("[1, 2]")
    (root / "binary").mkdir()
    (root / "binary" / "metrics.json").write_bytes(b"\xff\xfe\x00")
    make_run("badvalue", row="H2", values={"ADE": "fast"})
    make_run("okempty", row="H4", values=None)  # status ok but no metrics
    make_run("weird", row="H6", status="done", values=metrics(0.2))
    make_run("failed", row="H7", status="failed", error="boom\nline two", values=None,
             data="sim_round")
    frame = collect_runs([root]).set_index("run_dir")
    assert set(frame["status"]) == {"failed"}
    err = {Path(k).name: v for k, v in frame["error"].items()}
    assert err["trunc"].startswith("corrupt metrics.json")
    assert "not an object" in err["list"]
    assert "UTF-8" in err["binary"]
    assert "metrics.sim_highway.ADE" in err["badvalue"]
    assert "no metrics" in err["okempty"]
    assert "unknown status 'done'" in err["weird"]
    assert err["failed"] == "boom line two"  # one line
    # The failed run keeps its identity and its configured dataset.
    failed = frame.loc[str(root / "failed")]
    assert (failed["row"], failed["dataset"]) == ("H7", "sim_round")


def test_find_dedupes_overlapping_roots(tmp_path: Path, make_run, metrics) -> None:
    run = make_run("x/y", values=metrics(0.3))
    root = tmp_path / "outputs"
    found = find_metrics_files([root, root / "x", run / "metrics.json", tmp_path / "absent"])
    assert found == [run / "metrics.json"]


def test_status_of_runs_prefers_ok(tmp_path: Path, make_run, metrics) -> None:
    make_run("h8_fail", row="H8", seed=0, status="failed", error="oom", values=None)
    make_run("h8_ok", row="H8", seed=0, values=metrics(0.3))
    make_run("h2_run", row="H2", seed=1, status="running", values=None)
    make_run("t1", table="table1", row="cv", seed=0, data="highd", values=metrics(1.4))
    make_run("notable", table=None, row="x", values=metrics(1.0))
    broken = tmp_path / "outputs" / "broken"
    broken.mkdir()
    (broken / "metrics.json").write_text("{")
    status = status_of_runs([tmp_path / "outputs"])
    assert status == {
        ("table2", "H8", "sim_highway", 0): "ok",
        ("table2", "H2", "sim_highway", 1): "running",
        ("table1", "cv", "highd", 0): "ok",
    }  # the run with no table and the unreadable file cannot be keyed


def test_a_running_record_whose_process_is_gone_counts_as_killed(make_run, metrics, tmp_path):
    import socket
    import subprocess
    import sys

    from trajpred.report.collect import collect_runs, status_of_runs

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = socket.gethostname()
    make_run("killed", status="running", pid=dead.pid, host=host)
    make_run("alive", status="running", seed=1, pid=os.getpid(), host=host)
    make_run("elsewhere", status="running", seed=2, pid=dead.pid, host=host + "-other")
    make_run("old", status="running", seed=3)  # a record from before pids were written
    runs = collect_runs([tmp_path / "outputs"]).set_index("seed")
    assert runs.loc[0, "status"] == "failed" and runs.loc[0, "error"].startswith("killed: its process")
    assert [runs.loc[s, "status"] for s in (1, 2, 3)] == ["running"] * 3
    assert status_of_runs([tmp_path / "outputs"])[("table2", "H8", "sim_highway", 0)] == "failed"
