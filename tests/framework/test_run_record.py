"""``RunRecord``: the one writer and reader of ``metrics.json``."""
from __future__ import annotations

import json
import os
import socket

from trajpred.metric_names import METRICS
from trajpred.runs.record import METRICS_FILE, RunRecord


def _finished() -> RunRecord:
    metrics = {m: 0.5 + i for i, m in enumerate(METRICS)} | {"ANLL": None}
    return RunRecord(status="ok", table="study", row="s5_ade_loss", label="+ ADE", model="proposed",
                     choices={"data": "sim_round", "encoder": "mixed"}, seed=2, scored="all", git_commit="abc",
                     metrics={"sim_round": metrics}, best_val_ADE=1.25, pid=7, host="h")


def test_write_then_read_is_the_same_record(tmp_path):
    record = _finished()
    path = record.write(tmp_path)
    assert path == tmp_path / METRICS_FILE
    assert RunRecord.read(tmp_path) == record
    assert RunRecord.read(path) == record  # the file itself works too
    doc = json.loads(path.read_text())
    assert "rescored" not in doc and doc["metrics"]["sim_round"]["ANLL"] is None
    assert list(doc)[:3] == ["status", "error", "table"]
    record.rescored = {"git_commit": "def", "previous_metrics": {}}
    record.write(tmp_path)
    assert RunRecord.read(tmp_path).rescored == {"git_commit": "def", "previous_metrics": {}}


def test_schema_breaks_read_as_failed_with_the_reason_and_the_labels(tmp_path):
    def read(doc) -> RunRecord:
        (tmp_path / METRICS_FILE).write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
        return RunRecord.read(tmp_path)

    good = _finished().to_json()
    assert RunRecord.read(tmp_path / "nowhere").error == "no metrics.json"
    assert read("{oops").error.startswith("corrupt metrics.json: Expecting property name")
    assert read("[1, 2]").error == "metrics.json holds a JSON list, not an object"
    bad = read({**good, "metrics": {"sim_round": {"ADE": "0.3"}}})
    assert (bad.status, bad.error, bad.row, bad.seed) == (
        "failed", "malformed metrics.json: metrics.sim_round.ADE is '0.3', not a number or null", "s5_ade_loss", 2)
    assert read({**good, "status": "done"}).error == "unknown status 'done' in metrics.json"
    assert read({**good, "metrics": {}}).error == "status is 'ok' but metrics.json has no metrics"
    assert read({**good, "status": "failed", "error": "line one\nline two"}).error == "line one line two"
    assert read({**good, "seed": True}).seed is None and read({**good, "seed": 3.0}).seed == 3


def test_a_running_record_is_failed_once_its_process_is_gone(tmp_path):
    alive = RunRecord(pid=os.getpid(), host=socket.gethostname())
    alive.write(tmp_path)
    assert RunRecord.read(tmp_path).status == "running"
    gone = RunRecord(pid=2**22 + 12345, host=socket.gethostname())  # above Linux's pid_max default
    gone.write(tmp_path)
    read = RunRecord.read(tmp_path)
    assert read.status == "failed" and read.error.startswith("killed: its process")
