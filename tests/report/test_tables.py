"""build_table + renderers on the fixture sweep (see conftest.table2_runs)."""
from __future__ import annotations

import math
import statistics
from pathlib import Path

import pandas as pd
import pytest

from trajpred.report.collect import collect_runs
from trajpred.report.paper import METRICS
from trajpred.report.layout import Table, TableRow, build_table
from trajpred.report.render import (
    render_csv,
    render_latex,
    render_markdown,
    render_terminal,
)


@pytest.fixture
def t2(table2_runs: Path) -> Table:
    return build_table(collect_runs([table2_runs]), "table2")


def _rows(table: Table, dataset: str) -> dict[str, TableRow]:
    block = next(b for b in table.blocks if b.dataset == dataset)
    return {row.key: row for row in block.rows if row.source == "ours"}


def _best(table: Table, dataset: str, metric: str) -> set[str]:
    return {k for k, r in _rows(table, dataset).items() if r.cells[metric].best}


def test_layout_rows_and_switches(t2: Table) -> None:
    assert [(b.dataset, b.scored) for b in t2.blocks] == [("sim_highway", "all"), ("sim_round", "all")]
    rows = _rows(t2, "sim_highway")
    assert list(rows) == [f"H{i}" for i in range(1, 9)]
    assert t2.switch_columns == ["Mixed Mamba", "Graph considered", "Linear Koopman"]
    # (Mixed Mamba, Graph considered, Linear Koopman) as printed in the paper's Table 2
    expected = {
        "H1": (True, False, True), "H2": (False, True, True), "H3": (True, False, False),
        "H4": (False, True, False), "H5": (False, False, True), "H6": (True, True, False),
        "H7": (False, False, False), "H8": (True, True, True),
    }
    got = {k: tuple(r.switches[c] for c in t2.switch_columns) for k, r in rows.items()}
    assert got == expected
    md = render_markdown(t2)
    assert "| Index | Mixed Mamba | Graph considered | Linear Koopman | ADE | FDE | MR | APDE | ANLL | FNLL | Seeds |" in md
    assert "| H6 | ✓ | ✓ | × |" in md and "| H7 | × | × | × |" in md
    assert t2.warnings == []  # fixture choices agree with the registry


def test_mean_std_over_three_seeds(t2: Table) -> None:
    h8 = _rows(t2, "sim_highway")["H8"]
    ade = h8.cells["ADE"]
    values = [0.30, 0.32, 0.37]
    assert ade.n == 3 and h8.n_ok == 3
    assert ade.mean == pytest.approx(0.33)
    # sample std by hand: deviations -0.03, -0.01, 0.04 -> sqrt(0.0026 / 2)
    assert ade.std == pytest.approx(math.sqrt(0.0026 / 2)) == statistics.stdev(values)
    assert h8.cells["FDE"].mean == pytest.approx(1.1) and h8.cells["FDE"].std == pytest.approx(0.1)
    assert "0.33 ± 0.04" in render_markdown(t2)
    # A single seed shows only its value.
    h7 = _rows(t2, "sim_highway")["H7"]
    assert h7.cells["ADE"].std is None
    assert "| H7 | × | × | × | 0.45 | 1.40 | **0.05** | 0.40 | **-2.50** | 1.60 | 1 |" in render_markdown(t2)


def test_best_marking_ties_and_missing(t2: Table) -> None:
    assert _best(t2, "sim_highway", "ADE") == {"H1", "H8"}  # 0.33 vs 0.33 ± 0.04: a tie
    assert _best(t2, "sim_highway", "FDE") == {"H1"}
    assert _best(t2, "sim_highway", "MR") == {"H5", "H7"}  # tie
    # H5 has no ANLL / FNLL: ignored, not counted as best or worst.
    assert _best(t2, "sim_highway", "ANLL") == {"H7"}
    assert _best(t2, "sim_highway", "FNLL") == {"H8"}
    rows = _rows(t2, "sim_highway")
    assert rows["H5"].cells["ANLL"].mean is None
    md = render_markdown(t2)
    assert "| H5 | × | × | ✓ | 0.50 | 1.50 | **0.05** | 0.45 | — | — | 1 |" in md
    assert "**0.33 ± 0.04**" in md and "| H1 | ✓ | × | ✓ | **0.33** | **0.90** |" in md
    # Terminal marks best with '*'.
    assert "0.33 ± 0.04*" in render_terminal(t2)


def test_missing_failed_partial_running_rows(t2: Table) -> None:
    rows = _rows(t2, "sim_highway")
    assert rows["H4"].status == "not run"
    assert all(c.mean is None for c in rows["H4"].cells.values())
    assert rows["H3"].status == "failed" and rows["H3"].n_failed == 1
    assert rows["H2"].status == "partial" and (rows["H2"].n_ok, rows["H2"].n_failed) == (1, 1)
    assert rows["H2"].cells["ADE"].mean == pytest.approx(0.40)  # the ok seed only
    assert rows["H6"].status == "running"
    md = render_markdown(t2)
    assert "| H4 | × | ✓ | × | — | — | — | — | — | — | not run |" in md
    assert "| H3 | ✓ | × | × | failed | failed | failed | failed | failed | failed | 0 of 1 ok [3] |" in md
    assert "| 1 of 2 ok [2] |" in md
    notes = "\n".join(t2.footnotes)
    assert "loss is NaN at epoch 3" in notes
    assert "CUDA out of memory. Tried to allocate 2 GiB" in notes  # made one line
    assert "corrupt metrics.json" in t2.footnotes[0] and "broken" in t2.footnotes[0]
    assert "3. H3 / sim_highway: 1 of 1 runs failed. seed 0: loss is NaN" in md


def test_failure_superseded_by_rerun(tmp_path: Path, make_run, metrics) -> None:
    make_run("first", row="H1", seed=0, status="failed", error="preempted")
    make_run("rerun", row="H1", seed=0, values=metrics(0.3))
    table = build_table(collect_runs([tmp_path]), "table2")
    h1 = _rows(table, "sim_highway")["H1"]
    assert (h1.status, h1.n_ok, h1.n_failed) == ("ok", 1, 0)
    assert any("superseded" in w for w in table.warnings)


def test_switch_contradiction_warns(tmp_path: Path, make_run, metrics) -> None:
    make_run("h2", row="H2", values=metrics(0.3),
             choices={"data": "sim_highway", "encoder": "mixed", "decoder": "graph",
                      "dynamics": "ssm"})
    table = build_table(collect_runs([tmp_path]), "table2")
    h2 = _rows(table, "sim_highway")["H2"]
    assert h2.switches["Mixed Mamba"] is True  # shows what ran ...
    assert any("H2" in w and "encoder=mixed" in w and "encoder=single" in w
               for w in table.warnings)  # ... and flags it


def test_table1_layout_and_paper_rows(tmp_path: Path, make_run, metrics) -> None:
    make_run("cv", table="table1", row="cv", data="highd",
             values=metrics(1.2, anll=None, fnll=None))
    make_run("prop", table="table1", row="proposed", data="highd", values=metrics(0.28))
    make_run("other", row="H8", data="highd", values=metrics(0.1))  # table2: ignored
    table = build_table(collect_runs([tmp_path]), "table1", paper=True)
    assert [b.dataset for b in table.blocks] == ["highd"]
    rows = table.blocks[0].rows
    ours = [r.label for r in rows if r.source == "ours"]
    assert ours == ["CA", "CV", "Seq2Seq", "S-LSTM", "CS-LSTM", "GNN-RNN", "mmTransformer",
                    "Trajectron++", "MTP-GO", "Proposed algorithm"]
    paper = {r.key: r for r in rows if r.source == "paper"}
    assert paper["mtpgo"].label == "MTP-GO (paper, highD)"
    assert paper["mtpgo"].cells["ADE"].mean == 0.30
    assert paper["ca"].cells["ANLL"].mean is None
    # The paper's rows never take the best mark from ours (its ADE 0.26 < our 0.28).
    assert not any(c.best for r in paper.values() for c in r.cells.values())
    assert next(r for r in rows if r.key == "proposed" and r.source == "ours").cells["ADE"].best
    md = render_markdown(table)
    assert "| Model | ADE | FDE | MR | APDE | ANLL | FNLL | Seeds |" in md
    assert "| MTP-GO (paper, highD) | 0.30 | 1.07 | 0.13 | 0.30 | -1.59 | 2.02 | paper |" in md


def test_paper_on_sim_data_is_labelled_as_other_dataset(t2: Table, table2_runs: Path) -> None:
    table = build_table(collect_runs([table2_runs]), "table2", paper=True)
    rows = {(r.key, r.source): r for r in table.blocks[1].rows}  # sim_round
    h6 = rows[("H6", "paper-ref")]
    assert h6.label == "H6 (paper, real rounD)" and h6.cells["APDE"].mean == 0.56
    assert "different dataset" in table.blocks[1].note
    assert "real rounD" in render_markdown(table)
    # No paper rows unless asked.
    assert all(r.source == "ours" for b in t2.blocks for r in b.rows)


def test_dataset_filter(table2_runs: Path) -> None:
    table = build_table(collect_runs([table2_runs]), "table2", datasets=["sim_round", "ind"])
    assert [b.dataset for b in table.blocks] == ["sim_round"]
    assert any("'ind'" in w for w in table.warnings)


def test_csv_round_trip(t2: Table, tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text(render_csv(t2))
    back = pd.read_csv(path)
    assert len(back) == sum(len(b.rows) for b in t2.blocks)
    h8 = back[(back["dataset"] == "sim_highway") & (back["row"] == "H8")].iloc[0]
    assert h8["ADE"] == pytest.approx(0.33, abs=1e-12)
    assert h8["ADE_std"] == pytest.approx(statistics.stdev([0.30, 0.32, 0.37]), abs=1e-12)
    assert h8["ADE_n"] == 3 and bool(h8["ADE_best"]) is True
    assert bool(h8["mixed_mamba"]) and bool(h8["linear_koopman"])
    h3 = back[(back["dataset"] == "sim_highway") & (back["row"] == "H3")].iloc[0]
    assert h3["status"] == "failed" and math.isnan(h3["ADE"]) and "NaN at epoch" in h3["notes"]
    for metric in METRICS:  # every metric column parses as numbers
        assert pd.api.types.is_float_dtype(back[metric])


def test_latex_bold_and_escapes(t2: Table) -> None:
    tex = render_latex(t2)
    assert r"\begin{tabular}{lccc|ccccccl}" in tex and r"\end{tabular}" in tex
    assert r"\textbf{0.33 $\pm$ 0.04}" in tex
    assert r"\textbf{$-$2.50}" in tex
    assert r"H$_{4}$ & $\times$ & $\checkmark$ & $\times$ & \textemdash" in tex
    assert r"sim\_highway" in tex and "sim_highway" not in tex.replace(r"sim\_highway", "")
    # Every table row has the same number of columns.
    body = [l for l in tex.splitlines() if l.startswith("H$_")]
    assert body and {l.count(" & ") for l in body} == {10}


def test_decimals_option(table2_runs: Path) -> None:
    table = build_table(collect_runs([table2_runs]), "table2", decimals=3)
    assert "0.330 ± 0.036" in render_markdown(table)


def test_scoring_rules_split_blocks_and_extra_rows(tmp_path: Path, make_run, metrics) -> None:
    make_run("all", table="table1", row="cv", data="ind", scored="all", values=metrics(1.0))
    make_run("tgt", table="table1", row="cv", data="ind", scored="target", values=metrics(2.0))
    make_run("lstm", table="table1", row="lstm", data="ind", scored="target",
             values=metrics(0.5), label="Vanilla LSTM")
    table = build_table(collect_runs([tmp_path]), "table1")
    assert [(b.dataset, b.scored) for b in table.blocks] == [("ind", "all"), ("ind", "target")]
    all_rows, tgt_rows = ([r.label for r in b.rows] for b in table.blocks)
    assert all_rows[-1] == "Proposed algorithm"  # the extra row only where it ran
    assert tgt_rows[-1] == "Vanilla LSTM"
    assert _rows(table, "ind")["cv"].cells["ADE"].mean == 1.0  # not averaged with 'target'
    assert "inD (scored: target agent only)" in render_markdown(table)


def test_failure_before_any_dataset_still_shows(tmp_path: Path) -> None:
    run = tmp_path / "r"
    run.mkdir()
    (run / "metrics.json").write_text(
        '{"status": "failed", "error": "import error", "table": "table2", "row": "H3"}')
    table = build_table(collect_runs([tmp_path]), "table2")
    assert [b.dataset for b in table.blocks] == ["unknown dataset"]
    assert _rows(table, "unknown dataset")["H3"].status == "failed"
    assert "import error (dataset unknown)" in table.footnotes[0]
