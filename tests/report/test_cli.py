"""python -m trajpred.report: files written, exit codes."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from trajpred.report.__main__ import main


def test_writes_three_files_and_prints(table2_runs: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["table2", str(table2_runs), "--paper"]) == 0
    out = capsys.readouterr().out
    assert "Table 2" in out and "H8 (paper, real highD)" in out
    for ext in ("md", "tex", "csv"):
        assert (table2_runs / f"table2.{ext}").is_file()
    assert not list(table2_runs.glob(".table2*.tmp"))  # no temp files left behind
    other = tmp_path / "report"
    assert main(["table2", str(table2_runs), "--out", str(other), "--datasets", "sim_round"]) == 0
    md = (other / "table2.md").read_text()
    assert "sim_round" in md and "sim_highway (scored" not in md


def test_no_runs_exit_1_nothing_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "outputs"
    empty.mkdir()
    assert main(["table1", str(empty)]) == 1
    err = capsys.readouterr().err
    assert "no runs found" in err and len(err.strip().splitlines()) == 1
    assert list(empty.iterdir()) == []


def test_no_runs_for_this_table(table2_runs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = sorted(table2_runs.iterdir())
    assert main(["table1", str(table2_runs)]) == 1
    assert "no table1 runs" in capsys.readouterr().err
    assert sorted(table2_runs.iterdir()) == before


def test_module_entry_point(tmp_path: Path) -> None:
    # The real `python -m` path: default root outputs/ relative to the cwd.
    proc = subprocess.run([sys.executable, "-m", "trajpred.report", "table2"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "no runs found" in proc.stderr
    assert list(tmp_path.iterdir()) == []
