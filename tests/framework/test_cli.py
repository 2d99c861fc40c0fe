"""``trajpred <command>``: one entry that dispatches to the modules ``python -m`` runs."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from trajpred.cli import COMMANDS, main

REPO = Path(__file__).resolve().parents[2]


def test_help_lists_every_command(capsys) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {name} " in out for name in COMMANDS)


def test_unknown_command_and_bench_are_refused_in_one_line(capsys) -> None:
    assert main(["trian"]) == 2
    assert "unknown command 'trian'" in capsys.readouterr().err
    assert main(["bench", "gpu"]) == 2
    assert "data, model, threads" in capsys.readouterr().err


def test_report_dispatches_to_the_report_module(tmp_path: Path, capsys) -> None:
    # An empty outputs folder: the report module's own one-line refusal, through the entry.
    assert main(["report", "table1", str(tmp_path)]) != 0
    assert capsys.readouterr().err.startswith("no runs found")


def test_train_is_run_py_with_its_exit_status(tmp_path: Path) -> None:
    # A bad setting: run.py refuses it in one line with exit 2; so must the entry.
    cmd = [sys.executable, "-m", "trajpred.cli", "train", "model=cv", "data.batch_size=0"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == "error: data.batch_size=0: expected a positive integer"


@pytest.mark.parametrize("override, message", [
    ("seed=abc", "error: seed=abc: expected an integer from 0 to 4294967295"),
    ("threads=0", "error: threads=0: expected a positive integer"),
    ("data.batch_size=abc", "error: data.batch_size=abc: expected a positive integer"),
])
def test_a_bad_top_level_setting_is_refused_in_one_line(tmp_path: Path, override: str, message: str) -> None:
    run_dir = tmp_path / "run"
    cmd = [sys.executable, str(REPO / "run.py"), "model=cv", override, f"hydra.run.dir={run_dir}"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == message and "Traceback" not in proc.stderr
    record = run_dir / "metrics.json"
    if override.startswith("data."):  # the data module's own check: the run started, and its record says why it failed
        assert json.loads(record.read_text())["status"] == "failed"
    else:  # the run's own settings: refused before it writes anything
        assert not record.exists()
