"""The ETH/UCY benchmark table: Table-1 rows x the five leave-one-scene-out splits.

Rows are the Table-1 registry rows (``table == "table1"`` in ``metrics.json``)
run on ``data=eth_ucy`` (dataset keys ``eth_ucy_<scene>``). Per scene:
ADE/FDE, mean over ok seeds. The 5-scene average is taken per seed over the
scenes that seed finished, then mean ± sample std over the seeds that
finished all five; MR, APDE, ANLL and FNLL are shown as the same average.
Published rows (deterministic, 8 observed / 12 predicted steps) carry ADE/FDE
only and are labelled with their source; they are reference, not our runs.

``python -m trajpred.report ethucy outputs/ethucy --paper`` or ``make ethucy``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import pandas as pd

from trajpred.atomic import write_text_atomic
from trajpred.data.readers.eth_ucy import SCENES
from trajpred.metric_names import METRICS
from trajpred.report.collect import protocol_label, split_by_protocol
from trajpred.report.paper import TABLE1_ROWS
from trajpred.report.layout import DASH, fmt_mean_std
from trajpred.report.render import latex_escape
from trajpred.run_settings import describe_protocols

NAME = "ethucy"
SCENE_NAMES = {"eth": "ETH", "hotel": "HOTEL", "univ": "UNIV", "zara1": "ZARA1", "zara2": "ZARA2"}
#: Metrics shown as 5-scene averages beside the per-scene ADE/FDE.
AVERAGE_ONLY = tuple(m for m in METRICS if m not in ("ADE", "FDE"))

_SGAN = "Social GAN, Gupta et al. 2018, Table 1"
_TPP = "Trajectron++ authors' evaluation notebook; velocities read the next position"
#: Published deterministic results: label -> (source, per-scene (ADE, FDE) in SCENES order, average).
PUBLISHED: dict[str, tuple[str, tuple[tuple[float, float], ...], tuple[float, float]]] = {
    "Linear": (_SGAN, ((1.33, 2.94), (0.39, 0.72), (0.82, 1.59), (0.62, 1.21), (0.77, 1.48)), (0.79, 1.59)),
    "LSTM": (_SGAN, ((1.09, 2.41), (0.86, 1.91), (0.61, 1.31), (0.41, 0.88), (0.52, 1.11)), (0.70, 1.52)),
    "S-LSTM": (_SGAN, ((1.09, 2.35), (0.79, 1.76), (0.67, 1.40), (0.47, 1.00), (0.56, 1.17)), (0.72, 1.54)),
    "SGAN-1V-1": (_SGAN, ((1.13, 2.21), (1.01, 2.18), (0.60, 1.28), (0.42, 0.91), (0.52, 1.11)), (0.74, 1.54)),
    "Trajectron++, most likely": (
        _TPP, ((0.71, 1.68), (0.22, 0.46), (0.41, 1.07), (0.30, 0.77), (0.23, 0.59)), (0.37, 0.91)),
}


def dataset_key(scene: str) -> str:
    """The ``data.name`` (and metrics key) of one held-out scene."""
    return f"eth_ucy_{scene}"


@dataclass
class EthRow:
    """One line of the table: per-scene (ADE, FDE) means and the average's mean/std per metric."""

    label: str
    source: str  # "ours" or the publication
    scenes: dict[str, tuple[Optional[float], Optional[float]]] = field(default_factory=dict)
    average: dict[str, tuple[Optional[float], Optional[float]]] = field(default_factory=dict)
    seeds: int = 0  # seeds that finished all five scenes
    partial: str = ""  # e.g. "eth: 2 seeds" where a scene has another count
    protocol: str = ""  # how its checkpoints were chosen, where not the default (describe_protocols)


def _mean(values: pd.Series) -> Optional[float]:
    values = values.dropna()
    return float(values.mean()) if len(values) else None


def _our_row(key: str, runs: pd.DataFrame) -> EthRow:
    row = EthRow(label=TABLE1_ROWS[key], source="ours")
    ok = runs[(runs["row"] == key) & (runs["status"] == "ok")]
    ok = ok.sort_values("mtime").drop_duplicates(["dataset", "seed"], keep="last")
    counts = {}
    for scene in SCENES:
        here = ok[ok["dataset"] == dataset_key(scene)]
        row.scenes[scene] = (_mean(here["ADE"]), _mean(here["FDE"]))
        counts[scene] = len(here)
    complete = [seed for seed, g in ok.groupby("seed") if len(g) == len(SCENES)]
    row.seeds = len(complete)
    if len(set(counts.values())) > 1:
        row.partial = "seeds per scene: " + ", ".join(f"{scene} {n}" for scene, n in counts.items())
    row.protocol = describe_protocols(ok["protocol"]) or ""
    done = ok[ok["seed"].isin(complete)]
    for metric in METRICS:
        avg = done.groupby("seed")[metric].mean().dropna()
        mean = float(avg.mean()) if len(avg) else None
        std = float(avg.std(ddof=1)) if len(avg) > 1 else None
        row.average[metric] = (mean, std)
    return row


def _published_row(label: str) -> EthRow:
    source, scenes, average = PUBLISHED[label]
    row = EthRow(label=f"{label} (published)", source=source)
    row.scenes = dict(zip(SCENES, scenes))
    row.average = {m: (None, None) for m in METRICS}
    row.average["ADE"], row.average["FDE"] = (average[0], None), (average[1], None)
    return row


def build_rows(runs: pd.DataFrame, *, paper: bool = False) -> list[EthRow]:
    """Our rows (Table-1 order, only those with a run) and, with ``paper``, the published ones."""
    keys = {dataset_key(s) for s in SCENES}
    mine = runs[(runs["table"] == "table1") & runs["dataset"].isin(keys)]
    rows = []
    for key in TABLE1_ROWS:
        for protocol, runs_of_key in split_by_protocol(mine[mine["row"] == key]):
            if not runs_of_key.empty:
                row = _our_row(key, runs_of_key)
                row.label = protocol_label(row.label, protocol)
                rows.append(row)
    if paper:
        rows += [_published_row(label) for label in PUBLISHED]
    return rows


def _pair(pair: tuple[Optional[float], Optional[float]], decimals: int) -> str:
    return f"{fmt_mean_std(pair[0], None, decimals)}/{fmt_mean_std(pair[1], None, decimals)}"


def _with_std(cell: tuple[Optional[float], Optional[float]], decimals: int, pm: str) -> str:
    return fmt_mean_std(*cell, decimals, pm)


def _cells(row: EthRow, decimals: int, pm: str) -> list[str]:
    cells = [row.label, *(_pair(row.scenes.get(s, (None, None)), decimals) for s in SCENES)]
    cells += [_with_std(row.average["ADE"], decimals, pm) + " / " + _with_std(row.average["FDE"], decimals, pm)]
    cells += [_with_std(row.average[m], decimals, pm) for m in AVERAGE_ONLY]
    cells.append(str(row.seeds) if row.source == "ours" else "published")
    return cells


def header() -> list[str]:
    return ["Model", *(f"{SCENE_NAMES[s]} ADE/FDE" for s in SCENES), "AVG ADE / FDE",
            *(f"AVG {m}" for m in AVERAGE_ONLY), "Seeds"]


LEGEND = ("ETH/UCY, leave one scene out, 8 observed / 12 predicted steps at 2.5 Hz, every agent present in "
          "all 20 frames of a window scored; metres / nats. Per scene: mean over seeds. AVG: mean over the "
          "five scenes per seed, then mean ± sample std over seeds that finished all five. Published rows "
          "are other papers' numbers on the same splits, reference only.")


def _notes(rows: list[EthRow]) -> list[str]:
    notes = [f"{r.label}: {r.partial}" for r in rows if r.partial]
    notes += [f"{r.label}: {r.protocol}" for r in rows if r.protocol]
    sources = sorted({r.source for r in rows if r.source != "ours"})
    return notes + [f"published: {s}" for s in sources]


def render_markdown(rows: list[EthRow], decimals: int = 2) -> str:
    def line(cells: list[str]) -> str:
        return "| " + " | ".join(cells) + " |"

    out = ["## ETH/UCY (Table-1 rows)", "", line(header()),
           "|" + "|".join(["---", *([":-:"] * len(SCENES)), *(["--:"] * (1 + len(AVERAGE_ONLY))), "---"]) + "|"]
    out += [line(_cells(r, decimals, " ± ")) for r in rows]
    out += ["", LEGEND, ""] + [f"- {n}" for n in _notes(rows)]
    return "\n".join(out) + "\n"


def render_latex(rows: list[EthRow], decimals: int = 2) -> str:
    out = ["% ETH/UCY table -- generated by trajpred.report",
           f"\\begin{{tabular}}{{l{'c' * len(SCENES)}|{'c' * (1 + len(AVERAGE_ONLY))}l}}", r"\hline",
           " & ".join(latex_escape(h) for h in header()) + r" \\", r"\hline"]
    for row in rows:
        cells = _cells(row, decimals, r" $\pm$ ")
        cells[0], cells[-1] = latex_escape(cells[0]), latex_escape(cells[-1])
        out.append(" & ".join(c.replace(DASH, r"\textemdash") for c in cells) + r" \\")
    legend = latex_escape(LEGEND).replace("±", r"$\pm$")
    notes = "".join(r" \\ " + latex_escape(n) for n in _notes(rows))
    out += [r"\hline", r"\end{tabular}", "", r"\par\smallskip{\footnotesize " + legend + notes + "}"]
    return "\n".join(out) + "\n"


def frame(rows: list[EthRow]) -> pd.DataFrame:
    """Tidy numbers at full precision: one line per row."""
    records = []
    for row in rows:
        rec: dict = {"label": row.label, "source": row.source, "seeds": row.seeds}
        for scene in SCENES:
            rec[f"{scene}_ADE"], rec[f"{scene}_FDE"] = row.scenes.get(scene, (None, None))
        for metric in METRICS:
            rec[f"avg_{metric}"], rec[f"avg_{metric}_std"] = row.average[metric]
        records.append(rec)
    return pd.DataFrame.from_records(records)


def write(rows: list[EthRow], out_dir: Path, decimals: int = 2) -> list[Path]:
    """Write ``ethucy.md``, ``ethucy.tex`` and ``ethucy.csv`` atomically into ``out_dir``."""
    outputs = {
        out_dir / f"{NAME}.md": render_markdown(rows, decimals),
        out_dir / f"{NAME}.tex": render_latex(rows, decimals),
        out_dir / f"{NAME}.csv": frame(rows).to_csv(index=False),
    }
    for path, text in outputs.items():
        write_text_atomic(path, text)
    return list(outputs)
