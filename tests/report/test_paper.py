"""The transcribed paper numbers: spot checks and a full check against the LaTeX source."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from trajpred.report.paper import (
    METRICS,
    PAPER_TABLE1,
    PAPER_TABLE2,
    TABLE1_ROWS,
    TABLE2_ROWS,
    paper_reference,
    paper_values,
)

_REPO = Path(__file__).resolve().parents[2]
# shared/ is in the checkout on some machines and beside it on others.
PAPER = next(
    (p for p in (_REPO / "shared", _REPO.parent / "shared")
     if (p / "paper" / "000_951fc99f9ad21952.txt").exists()),
    _REPO / "shared",
) / "paper" / "000_951fc99f9ad21952.txt"


def test_spot_checks() -> None:
    assert paper_values("table1", "highD")["mtpgo"]["ADE"] == 0.30
    assert paper_values("table1", "rounD")["trajectron"]["ANLL"] == -4.25
    assert paper_values("table2", "rounD")["H6"]["APDE"] == 0.56
    assert paper_values("table1", "rounD")["ca"]["FDE"] == 16.2
    assert paper_values("table1", "highD")["cv"]["FNLL"] is None  # a dash
    # DESIGN §4 quotes the proposed model's Table 1 row.
    assert PAPER_TABLE1["highD"]["proposed"] == (0.26, 0.94, 0.06, 0.25, -2.12, 1.46)
    assert PAPER_TABLE1["rounD"]["proposed"] == (0.93, 3.03, 0.27, 0.57, -0.47, 3.05)


def test_shapes_and_references() -> None:
    for table, rows in ((PAPER_TABLE1, TABLE1_ROWS), (PAPER_TABLE2, TABLE2_ROWS)):
        assert list(table) == ["highD", "rounD"]
        for block in table.values():
            assert list(block) == list(rows)
            assert all(len(v) == len(METRICS) for v in block.values())
    assert paper_reference("highd") == ("highD", True)
    assert paper_reference("round") == ("rounD", True)
    assert paper_reference("sim_highway") == ("highD", False)
    assert paper_reference("sim_round") == ("rounD", False)
    assert paper_reference("ind") is None


def _numbers_in(line: str) -> list[float | None]:
    """Six metric values of one LaTeX table line (``\\textemdash`` -> None)."""
    cells = line.split("&")[-6:]
    out: list[float | None] = []
    for cell in cells:
        if "textemdash" in cell:
            out.append(None)
        else:
            out.append(float(re.search(r"-?\d+(?:\.\d+)?", cell.replace("\\\\", "")).group()))
    return out


@pytest.mark.skipif(not PAPER.exists(), reason="paper source not in this checkout")
def test_every_number_matches_the_latex_source() -> None:
    text = PAPER.read_text(encoding="utf-8")
    t1 = text[text.index(r"\begin{tabular}{lcccccc}"):text.index(r"\label{table1}")]
    t2 = text[text.index(r"\begin{tabular}{lcccc|cccccc}"):text.index(r"\label{table2}")]
    # Table 1: the "MTP-GO" line of rounD shares a line with Trajectron++; split on \\.
    t1_lines = [l for l in re.split(r"\\\\", t1) if "&" in l and "metric" not in l]
    t1_half = len(t1_lines) // 2
    names = list(TABLE1_ROWS.values())
    for ds, lines in (("highD", t1_lines[:t1_half]), ("rounD", t1_lines[t1_half:])):
        assert len(lines) == len(names)
        for key, name, line in zip(TABLE1_ROWS, names, lines):
            assert name.split()[0] in line
            assert PAPER_TABLE1[ds][key] == tuple(_numbers_in(line)), (ds, key)
    t2_lines = [l for l in re.split(r"\\\\", t2) if "mathrm{H}" in l]
    for ds, lines in (("highD", t2_lines[:8]), ("rounD", t2_lines[8:])):
        for i, line in enumerate(lines, 1):
            assert f"H}}_{{{i}}}" in line
            assert PAPER_TABLE2[ds][f"H{i}"] == tuple(_numbers_in(line)), (ds, i)
