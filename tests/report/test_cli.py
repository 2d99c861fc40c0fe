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


def test_nothing_found_says_what_the_files_hold(table2_runs: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    # Runs of the table, but for other datasets: the message names the datasets there are.
    assert main(["table2", str(table2_runs), "--datasets", "highd"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith("(its table2 runs are for datasets sim_highway, sim_round)"), err
    # No run names the table, one file unreadable: the message names it and why.
    bad = tmp_path / "elsewhere" / "x"
    bad.mkdir(parents=True)
    (bad / "metrics.json").write_text("{bad")
    assert main(["table1", str(tmp_path / "elsewhere")]) == 1
    err = capsys.readouterr().err
    assert "none name table 'table1'; 1 name no table, e.g. " + str(bad) + ": corrupt metrics.json" in err


@pytest.mark.parametrize("decimals", ["-1", "11", "two"])
def test_decimals_out_of_range_is_refused_by_the_parser(table2_runs: Path, decimals: str,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["table2", str(table2_runs), "--decimals", decimals])
    assert stop.value.code == 2
    assert f"argument --decimals: '{decimals}': expected an integer from 0 to 10" in capsys.readouterr().err


def test_module_entry_point(tmp_path: Path) -> None:
    # The real `python -m` path: default root outputs/ relative to the cwd.
    proc = subprocess.run([sys.executable, "-m", "trajpred.report", "table2"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "no runs found" in proc.stderr
    assert list(tmp_path.iterdir()) == []
