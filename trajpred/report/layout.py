"""Lay out Table 1 / Table 2 from collected runs (rendering: :mod:`trajpred.report.render`).

:func:`build_table` turns the DataFrame of :func:`~trajpred.report.collect.collect_runs`
into a :class:`Table` (blocks per dataset, rows in the paper's order,
mean ± std over seeds, best values marked, failures as footnotes).

Conventions (stated under every rendered table as well):

* Mean ± sample standard deviation (ddof=1) over the ``ok`` seeds of a row; a
  single seed shows its value alone.
* Fixed decimals (default 2, as in the paper) for every number, so columns line
  up and read alike; ``decimals`` changes it for all.
* All six metrics are lower-is-better. The best value per column and block is
  judged on the *displayed* (rounded) means, so equal-looking numbers are all
  marked, as the paper does; missing values are ignored; the paper's rows are
  reference only and never compete.
* A block is one (dataset, scored) pair: means over "all agents" and "target
  only" scoring are not comparable and are never mixed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import pandas as pd

from trajpred.metric_names import METRICS
from trajpred.report.collect import protocol_label, split_by_protocol
from trajpred.run_settings import describe_protocols
from trajpred.report.paper import (
    TABLE2_ROWS,
    TABLE2_SWITCHES,
    paper_reference,
    paper_values,
    table_rows,
)

TABLES = ("table1", "table2")
TITLES = {
    "table1": "Table 1: comparison with baselines",
    "table2": "Table 2: ablation (H1..H8)",
}
# Order of dataset blocks: the paper's datasets first, then the others, then sims.
DATASET_ORDER = ("highd", "round", "ind", "interaction", "eth_ucy", "sim_highway", "sim_round")
DATASET_NAMES = {
    "highd": "highD", "round": "rounD", "ind": "inD",
    "interaction": "INTERACTION", "eth_ucy": "ETH/UCY",
}
SCORED_NAMES = {"all": "all agents", "target": "target agent only", None: "scoring not recorded"}
DASH = "—"


@dataclass(frozen=True)
class Cell:
    """One metric of one row: mean and sample std over ``n`` seeds."""

    mean: Optional[float] = None  # None: no value (not run, failed, no covariance)
    std: Optional[float] = None   # None for a single seed
    n: int = 0
    best: bool = False


@dataclass
class TableRow:
    """One row of a block: our aggregate, or the paper's printed numbers."""

    key: str
    label: str
    source: str  # "ours" | "paper" (same dataset) | "paper-ref" (a different dataset)
    status: str  # "ok" | "partial" | "failed" | "running" | "not run" | "paper"
    cells: dict[str, Cell]
    # Table 2 only: switch column -> ✓ (True) / × (False); None = the runs disagree.
    switches: dict[str, Optional[bool]] = field(default_factory=dict)
    n_ok: int = 0
    n_failed: int = 0
    n_running: int = 0
    notes: list[int] = field(default_factory=list)  # footnote numbers


@dataclass
class Block:
    """All rows for one dataset and one scoring rule."""

    dataset: str
    scored: Optional[str]
    rows: list[TableRow]
    note: str = ""  # printed under the block title (e.g. what the paper rows are)

    @property
    def title(self) -> str:
        name = DATASET_NAMES.get(self.dataset, self.dataset)
        return f"{name} (scored: {SCORED_NAMES.get(self.scored, self.scored)})"


@dataclass
class Table:
    """A laid-out table, ready to render."""

    name: str
    blocks: list[Block]
    footnotes: list[str]
    warnings: list[str]
    decimals: int = 2
    n_runs: int = 0
    commits: list[str] = field(default_factory=list)

    @property
    def switch_columns(self) -> list[str]:
        return [col for col, _f, _v in TABLE2_SWITCHES] if self.name == "table2" else []


# ---------------------------------------------------------------- building


def _none(value: Any) -> Any:
    """pandas missing markers -> ``None``."""
    return None if value is None or (not isinstance(value, str) and pd.isna(value)) else value


def fmt_number(value: float, decimals: int) -> str:
    """``value`` at fixed ``decimals``; never prints "-0.00"."""
    text = f"{value:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def fmt_mean_std(mean: Optional[float], std: Optional[float], decimals: int, pm: str = " ± ") -> str:
    """``mean ± std`` at fixed decimals; a missing (None/NaN) mean is a dash, a missing std is left out."""
    if mean is None or math.isnan(mean):
        return DASH
    if std is None or math.isnan(std):
        return fmt_number(mean, decimals)
    return f"{fmt_number(mean, decimals)}{pm}{fmt_number(std, decimals)}"


def _dataset_sort_key(dataset: str) -> tuple[int, str]:
    order = DATASET_ORDER.index(dataset) if dataset in DATASET_ORDER else len(DATASET_ORDER)
    return order, dataset


def _scored_sort_key(scored: Optional[str]) -> tuple[int, str]:
    return {"all": 0, "target": 1}.get(scored, 2), scored or ""


class _Notes:
    """Numbered footnotes and deduplicated warnings, in order of first use."""

    def __init__(self) -> None:
        self.footnotes: list[str] = []
        self.warnings: list[str] = []

    def footnote(self, text: str) -> int:
        self.footnotes.append(text)
        return len(self.footnotes)

    def warn(self, text: str) -> None:
        if text not in self.warnings:
            self.warnings.append(text)


def _dedupe_seeds(ok: pd.DataFrame, where: str, notes: _Notes) -> pd.DataFrame:
    """Keep one ok run per seed (the newest), so a rerun is not counted twice."""
    seeded = ok[ok["seed"].notna()]
    dupes = seeded[seeded.duplicated("seed", keep=False)]
    if dupes.empty:
        return ok
    for seed in sorted(set(dupes["seed"].astype(int))):
        notes.warn(f"{where}: seed {seed} has {int((dupes['seed'] == seed).sum())} ok runs; "
                   "using the newest metrics.json")
    newest = seeded.sort_values("mtime", na_position="first").drop_duplicates("seed", keep="last")
    return pd.concat([newest, ok[ok["seed"].isna()]]).sort_values("run_dir")


def _aggregate(ok: pd.DataFrame, where: str, notes: _Notes) -> dict[str, Cell]:
    """Mean ± sample std per metric over the ok runs (NaN values skipped)."""
    cells: dict[str, Cell] = {}
    for metric in METRICS:
        values = ok[metric].dropna()
        n = len(values)
        if n == 0:
            cells[metric] = Cell()
            continue
        if n < len(ok):
            notes.warn(f"{where}: {metric} reported by {n} of {len(ok)} ok seeds; "
                       "the value averages those")
        std = float(values.std(ddof=1)) if n > 1 else None
        cells[metric] = Cell(mean=float(values.mean()), std=std, n=n)
    return cells


def _switches(runs: pd.DataFrame, key: str, notes: _Notes) -> dict[str, Optional[bool]]:
    """Table 2 switch column -> ✓/× from the runs' choices, checked against the registry."""
    expected = TABLE2_ROWS.get(key, {})
    result: dict[str, Optional[bool]] = {}
    for column, choice, on_value in TABLE2_SWITCHES:
        seen = sorted({v for v in runs[choice] if _none(v) is not None})
        want = expected.get(choice)
        if len(seen) > 1:
            notes.warn(f"{key}: runs disagree on {choice} ({', '.join(seen)}); shown as ?")
            result[column] = None
            continue
        value = seen[0] if seen else want
        if seen and want is not None and value != want:
            notes.warn(f"{key}: runs use {choice}={value} but the registry "
                       f"(DESIGN §1) says {choice}={want}; the table shows what was run")
        result[column] = None if value is None else value == on_value
    return result


def _seed_label(seed: Any) -> str:
    return "seed ?" if _none(seed) is None else f"seed {int(seed)}"


def _our_row(key: str, label: str, runs: pd.DataFrame, table: str, where: str,
             notes: _Notes) -> TableRow:
    """Aggregate the runs of one row in one block."""
    ok = _dedupe_seeds(runs[runs["status"] == "ok"], where, notes)
    # A failed or running run whose seed also finished ok (a rerun after a
    # crash) is superseded; counting it would flag the row as failing forever.
    done = set(ok["seed"].dropna().astype(int))
    stale = runs["status"].ne("ok") & runs["seed"].isin(done)
    if stale.any():
        notes.warn(f"{where}: ignored {int(stale.sum())} failed/running run(s) superseded "
                   "by an ok run of the same seed")
    failed = runs[~stale & (runs["status"] == "failed")]
    running = runs[~stale & (runs["status"] == "running")]
    n_ok, n_failed, n_running = len(ok), len(failed), len(running)
    if n_ok:
        status = "partial" if n_failed else "ok"
    else:
        status = "failed" if n_failed else ("running" if n_running else "not run")
    row = TableRow(
        key=key, label=label, source="ours", status=status,
        cells=_aggregate(ok, where, notes) if n_ok else {m: Cell() for m in METRICS},
        n_ok=n_ok, n_failed=n_failed, n_running=n_running,
    )
    if table == "table2":
        row.switches = _switches(runs, key, notes)
    if n_failed:
        # A failed run without metrics has no dataset of its own: say so, since
        # it is then listed under every block of its table.
        parts = [
            f"{_seed_label(r.seed)}: {r.error}"
            + ("" if _none(r.dataset) is not None else " (dataset unknown)")
            + f" [{r.run_dir}]"
            for r in failed.sort_values("run_dir").itertuples(index=False)
        ]
        total = n_ok + n_failed + n_running
        head = (f"{where}: {n_failed} of {total} runs failed"
                + ("; the numbers average the ok seeds" if n_ok else ""))
        row.notes.append(notes.footnote(f"{head}. " + "; ".join(parts)))
    return row


def _paper_row(key: str, label: str, values: dict[str, Optional[float]], paper_ds: str,
               same: bool) -> TableRow:
    """The paper's printed numbers as a reference row."""
    tag = f"paper, {paper_ds}" if same else f"paper, real {paper_ds}"
    cells = {m: Cell(mean=v, n=1) if v is not None else Cell() for m, v in values.items()}
    switches = {}
    if key in TABLE2_ROWS:
        switches = {col: TABLE2_ROWS[key][choice] == on
                    for col, choice, on in TABLE2_SWITCHES}
    return TableRow(key=key, label=f"{label} ({tag})", source="paper" if same else "paper-ref",
                    status="paper", cells=cells, switches=switches)


def _mark_best(rows: list[TableRow], decimals: int) -> None:
    """Mark the lowest displayed value per metric among our rows (ties all marked)."""
    for metric in METRICS:
        shown = [
            (row, float(fmt_number(row.cells[metric].mean, decimals)))
            for row in rows
            if row.source == "ours" and row.cells[metric].mean is not None
            and not math.isnan(row.cells[metric].mean)
        ]
        if not shown:
            continue
        best = min(value for _row, value in shown)
        for row, value in shown:
            if value == best:
                cell = row.cells[metric]
                row.cells[metric] = Cell(cell.mean, cell.std, cell.n, best=True)


def build_table(runs: pd.DataFrame, table: str, *, datasets: Optional[Sequence[str]] = None,
                paper: bool = False, decimals: int = 2) -> Table:
    """Lay out ``table`` ("table1" | "table2") from a :func:`collect_runs` frame.

    Args:
        runs: the frame from :func:`~trajpred.report.collect.collect_runs`.
        table: which table to build; runs of other tables are ignored.
        datasets: only these dataset keys (default: every dataset with a run).
        paper: add the paper's rows beside ours (highd/round: same dataset;
            sim_highway/sim_round: labelled reference from the real dataset).
        decimals: digits after the point for every number shown.

    Returns a :class:`Table`; ``blocks`` is empty when no run of ``table``
    (matching ``datasets``) exists.
    """
    if table not in TABLES:
        raise ValueError(f"unknown table {table!r}; expected one of {', '.join(TABLES)}")
    notes = _Notes()
    registry = table_rows(table)

    # Files that could not even say which table they belong to are listed under
    # every table: the reader must learn that some output was unreadable.
    for rec in runs[runs["table"].isna() & (runs["status"] == "failed")].itertuples(index=False):
        notes.footnote(f"unplaced run (no table/row readable): {rec.error} [{rec.run_dir}]")

    mine = runs[(runs["table"] == table) & runs["row"].notna()]
    for rec in runs[(runs["table"] == table) & runs["row"].isna()].itertuples(index=False):
        notes.footnote(f"{table} run without a row key: "
                       f"{rec.error or 'row missing in metrics.json'} [{rec.run_dir}]")
    if datasets is not None:
        wanted = list(datasets)
        for ds in wanted:
            if not (mine["dataset"] == ds).any():
                notes.warn(f"no {table} runs for dataset {ds!r}")
        mine = mine[mine["dataset"].isin(wanted) | mine["dataset"].isna()]

    known = mine[mine["dataset"].notna()]
    unknown_ds = mine[mine["dataset"].isna()]  # failed before naming a dataset
    block_keys = sorted(
        {(ds, _none(sc)) for ds, sc in zip(known["dataset"], known["scored"])},
        key=lambda k: (_dataset_sort_key(k[0]), _scored_sort_key(k[1])),
    )
    if not block_keys and not unknown_ds.empty:
        # Every run failed before naming its data set: still show the failures.
        block_keys = [("unknown dataset", None)]
    extra_keys = sorted(set(mine["row"]) - set(registry))
    extra_labels = {  # a row the paper lacks is named by its runs' label
        key: next((lbl for lbl in mine.loc[mine["row"] == key, "label"]
                   if _none(lbl) is not None), key)
        for key in extra_keys
    }
    for key in extra_keys:
        notes.warn(f"{table} row {key!r} is not in the paper's table; listed after its rows")

    blocks: list[Block] = []
    for dataset, scored in block_keys:
        in_block = (known["dataset"] == dataset) & (
            known["scored"].isna() if scored is None else known["scored"] == scored)
        block_runs = pd.concat([known[in_block], unknown_ds])
        ref = paper_reference(dataset) if paper else None
        if paper and ref is None:
            notes.warn(f"the paper reports no {table} numbers for {dataset!r}")
        ref_values = paper_values(table, ref[0]) if ref else {}
        rows: list[TableRow] = []
        # The paper's rows always show (a gap is news); extra rows only where run.
        present = [k for k in extra_keys if (block_runs["row"] == k).any()]
        for key in [*registry, *present]:
            label = registry.get(key) or extra_labels[key]
            for protocol, row_runs in split_by_protocol(block_runs[block_runs["row"] == key]):
                ours = protocol_label(label, protocol)
                where = f"{ours} / {DATASET_NAMES.get(dataset, dataset)}"
                rows.append(_our_row(key, ours, row_runs, table, where, notes))
            if key in ref_values:
                rows.append(_paper_row(key, label, ref_values[key], ref[0], ref[1]))
        _mark_best(rows, decimals)
        note = ""
        if ref and not ref[1]:
            note = (f"Rows marked 'paper, real {ref[0]}' are the paper's numbers on the real "
                    f"{ref[0]} recordings, a different dataset: reference only.")
        elif ref:
            note = f"Rows marked 'paper, {ref[0]}' are the numbers printed in the paper."
        blocks.append(Block(dataset=dataset, scored=scored, rows=rows, note=note))

    protocol = describe_protocols(mine.drop_duplicates("run_dir")["protocol"])
    if protocol:
        notes.warn(f"{table}: {protocol}")
    commits = sorted({c for c in mine["git_commit"] if _none(c) is not None})
    return Table(name=table, blocks=blocks, footnotes=notes.footnotes, warnings=notes.warnings,
                 decimals=decimals, n_runs=int(mine["run_dir"].nunique()), commits=commits)
