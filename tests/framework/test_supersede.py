"""A finished run trained again moves aside, whole, and no reader counts the superseded copy."""
from __future__ import annotations

import calendar
import json
import os

from trajpred.report.collect import find_metrics_files, status_of_runs
from trajpred.runs.record import RUN_LOCK, RunRecord
from trajpred.runs.supersede import SUPERSEDED, is_superseded, set_aside


def finished_run(run_dir, *, ade: float, when: float) -> None:
    RunRecord(status="ok", table="table1", row="cv", label="CV", model="cv", choices={"data": "round"}, seed=0,
              metrics={"round": {"ADE": ade}}).write(run_dir)
    (run_dir / "config.yaml").write_text("seed: 0\n")
    (run_dir / "checkpoints").mkdir()
    (run_dir / "checkpoints" / "last.ckpt").write_bytes(b"weights")
    (run_dir / ".hydra").mkdir()
    (run_dir / ".hydra" / "overrides.yaml").write_text("- seed=0\n")
    (run_dir / RUN_LOCK).write_text("")
    os.utime(run_dir / "metrics.json", (when, when))


def test_set_aside_moves_every_entry_but_the_ones_left_into_a_sibling_named_by_the_finish_time(tmp_path):
    run_dir = tmp_path / "round" / "cv" / "seed0"
    run_dir.mkdir(parents=True)
    when = calendar.timegm((2026, 12, 19, 10, 15, 30, 0, 0, 0))
    finished_run(run_dir, ade=1.25, when=when)
    aside = set_aside(run_dir, leave=(RUN_LOCK, ".hydra"))
    assert aside == run_dir.parent / f"seed0{SUPERSEDED}20261219T101530Z"
    assert sorted(p.name for p in aside.iterdir()) == ["checkpoints", "config.yaml", "metrics.json"]
    assert sorted(p.name for p in run_dir.iterdir()) == [".hydra", RUN_LOCK]
    assert json.loads((aside / "metrics.json").read_text())["metrics"]["round"]["ADE"] == 1.25
    assert (aside / "checkpoints" / "last.ckpt").read_bytes() == b"weights"


def test_a_second_supersession_of_the_same_record_time_gets_its_own_name(tmp_path):
    run_dir = tmp_path / "seed0"
    run_dir.mkdir()
    finished_run(run_dir, ade=1.0, when=1_000_000_000.0)
    first = set_aside(run_dir)
    finished_run(run_dir, ade=2.0, when=1_000_000_000.0)
    second = set_aside(run_dir)
    assert first != second and second.name == f"{first.name}-2"
    assert [json.loads((d / "metrics.json").read_text())["metrics"]["round"]["ADE"] for d in (first, second)] == [1.0, 2.0]


def test_nothing_to_move_makes_no_directory(tmp_path):
    run_dir = tmp_path / "seed0"
    run_dir.mkdir()
    (run_dir / RUN_LOCK).write_text("")
    assert set_aside(run_dir, leave=(RUN_LOCK,)) is None
    assert set_aside(tmp_path / "missing") is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seed0"]


def test_readers_skip_superseded_records_below_a_root_and_read_one_named_as_the_root(tmp_path):
    run_dir = tmp_path / "round" / "cv" / "seed0"
    run_dir.mkdir(parents=True)
    finished_run(run_dir, ade=1.0, when=1_000_000_000.0)
    aside = set_aside(run_dir, leave=(RUN_LOCK,))
    # the new run under the same key, still training: the superseded ok record must not make it count as done
    RunRecord(status="running", table="table1", row="cv", choices={"data": "round"}, seed=0).write(run_dir)
    assert is_superseded(aside.name) and not is_superseded("seed0")
    assert find_metrics_files([tmp_path]) == [run_dir / "metrics.json"]
    assert status_of_runs([tmp_path]) == {("table1", "cv", "round", 0): "running"}
    assert find_metrics_files([aside]) == [aside / "metrics.json"]


def test_resuming_a_finished_run_in_its_own_directory_follows_its_checkpoint_aside(tmp_path):
    from omegaconf import OmegaConf

    from trajpred.train import moved_checkpoint

    run_dir = tmp_path / "seed0"
    run_dir.mkdir()
    finished_run(run_dir, ade=1.0, when=1_000_000_000.0)
    own = OmegaConf.create({"ckpt_path": str(run_dir / "checkpoints" / "last.ckpt")})
    other = OmegaConf.create({"ckpt_path": str(tmp_path / "elsewhere.ckpt")})
    aside = set_aside(run_dir, leave=(RUN_LOCK,))
    moved_checkpoint(own, run_dir, aside)
    moved_checkpoint(other, run_dir, aside)
    assert own.ckpt_path == str(aside / "checkpoints" / "last.ckpt")
    assert other.ckpt_path == str(tmp_path / "elsewhere.ckpt")
