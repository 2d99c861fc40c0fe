"""``trajpred <command>``: one entry that dispatches to the modules ``python -m`` runs."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
