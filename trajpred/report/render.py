"""Render a laid-out :class:`~trajpred.report.layout.Table`: Markdown, terminal text, LaTeX, CSV.

``render_markdown`` / ``render_latex`` / ``render_terminal`` / ``table_frame``
(CSV) print it, and :func:`write_table` writes the three files atomically;
every output states the table's conventions (see :mod:`trajpred.report.layout`).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Optional

import pandas as pd

from trajpred.atomic import write_text_atomic
from trajpred.metric_names import METRICS
from trajpred.report.layout import DASH, TITLES, Table, TableRow, fmt_number
from trajpred.text_table import aligned


@dataclass(frozen=True)
class _Style:
    """How one output format spells the table's symbols."""

    pm: str
    check: str
    cross: str
    unknown: str
    dash: str
    minus: str
    best: str  # format string with {}

    def number(self, value: float, decimals: int) -> str:
        text = fmt_number(value, decimals)
        return self.minus + text[1:] if text.startswith("-") else text


_MARKDOWN = _Style(pm=" ± ", check="✓", cross="×", unknown="?", dash=DASH, minus="-",
                   best="**{}**")
_TERMINAL = _Style(pm=" ± ", check="✓", cross="×", unknown="?", dash=DASH, minus="-",
                   best="{}*")
_LATEX = _Style(pm=r" $\pm$ ", check=r"$\checkmark$", cross=r"$\times$", unknown="?",
                dash=r"\textemdash", minus="$-$", best=r"\textbf{{{}}}")


def _cell_text(row: TableRow, metric: str, style: _Style, decimals: int) -> str:
    if row.status in ("failed", "running"):
        return row.status
    cell = row.cells[metric]
    if cell.mean is None or math.isnan(cell.mean):
        return style.dash
    text = style.number(cell.mean, decimals)
    if cell.std is not None:
        text += style.pm + style.number(cell.std, decimals)
    return style.best.format(text) if cell.best else text


def _seeds_text(row: TableRow) -> str:
    """The status column: how many seeds the numbers rest on, and what went wrong."""
    refs = "".join(f" [{n}]" for n in row.notes)
    if row.status == "paper":
        return "paper"
    if row.status == "not run":
        return "not run"
    if row.status == "running" and not row.n_failed:
        return f"running ({row.n_running})"
    total = row.n_ok + row.n_failed
    text = f"{row.n_ok}" if not row.n_failed else f"{row.n_ok} of {total} ok"
    if row.n_running:
        text += f" (+{row.n_running} running)"
    return text + refs


def _switch_text(value: Optional[bool], style: _Style) -> str:
    return style.unknown if value is None else (style.check if value else style.cross)


def _header(table: Table) -> list[str]:
    first = "Index" if table.name == "table2" else "Model"
    return [first, *table.switch_columns, *METRICS, "Seeds"]


def _row_cells(table: Table, row: TableRow, style: _Style) -> list[str]:
    return [
        row.label,
        *(_switch_text(row.switches.get(col), style) for col in table.switch_columns),
        *(_cell_text(row, m, style, table.decimals) for m in METRICS),
        _seeds_text(row),
    ]


def conventions(table: Table, best_marker: str) -> str:
    """The one-paragraph legend printed under every table."""
    return (f"Mean ± sample std (ddof=1) over ok seeds; one seed shows its value. "
            f"{table.decimals} decimals. All metrics lower is better; best per column and "
            f"block {best_marker} (judged at the shown precision, ties all marked, missing "
            f"ignored, paper rows excluded). {DASH} = not available / not run.")


def _provenance(table: Table) -> str:
    commits = ", ".join(table.commits) if table.commits else "unknown"
    return f"{table.n_runs} run(s); git commit(s): {commits}."


def render_markdown(table: Table) -> str:
    """GitHub Markdown: one pipe table per block, then legend, notes, warnings."""
    def line(cells: Iterable[str]) -> str:
        return "| " + " | ".join(c.replace("|", r"\|") for c in cells) + " |"

    header = _header(table)
    align = ["---", *([":-:"] * len(table.switch_columns)), *(["--:"] * len(METRICS)), "---"]
    out = [f"## {TITLES[table.name]}", ""]
    for block in table.blocks:
        out += [f"### {block.title}", ""]
        out += [f"*{block.note}*", ""] if block.note else []
        out += [line(header), "|" + "|".join(align) + "|"]
        out += [line(_row_cells(table, row, _MARKDOWN)) for row in block.rows]
        out.append("")
    out += [conventions(table, "in **bold**"), "", _provenance(table), ""]
    if table.footnotes:
        out += ["**Notes**", ""]
        out += [f"{i}. {text}" for i, text in enumerate(table.footnotes, 1)] + [""]
    if table.warnings:
        out += ["**Warnings**", ""] + [f"- {w}" for w in table.warnings] + [""]
    return "\n".join(out)


def render_terminal(table: Table) -> str:
    """Plain aligned text for a terminal; best values carry a trailing ``*``."""
    header = _header(table)
    n_left = 1 + len(table.switch_columns)
    right = [n_left <= i < len(header) - 1 for i in range(len(header))]  # the metric columns
    out = [TITLES[table.name]]
    for block in table.blocks:
        body = [_row_cells(table, row, _TERMINAL) for row in block.rows]
        out += ["", block.title, *([block.note] if block.note else []), *aligned(header, body, right)]
    out += ["", conventions(table, "marked *"), _provenance(table)]
    out += [f"[{i}] {text}" for i, text in enumerate(table.footnotes, 1)]
    out += [f"warning: {w}" for w in table.warnings]
    return "\n".join(out) + "\n"


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
    "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
}


def latex_escape(text: str) -> str:
    """Escape LaTeX special characters in plain text."""
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in text)


def _latex_label(row: TableRow) -> str:
    # Print H3 as the paper does, H$_{3}$.
    match = re.fullmatch(r"H(\d+)(.*)", row.label)
    if match:
        return f"H$_{{{match.group(1)}}}${latex_escape(match.group(2))}"
    return latex_escape(row.label)


def render_latex(table: Table) -> str:
    """A ``tabular`` in the paper's layout (needs ``amssymb`` for ✓), then notes."""
    n_switch = len(table.switch_columns)
    spec = "l" + "c" * n_switch + ("|" if n_switch else "") + "c" * len(METRICS) + "l"
    ncols = 2 + n_switch + len(METRICS)
    header = [latex_escape(h) for h in _header(table)]
    out = [f"% {TITLES[table.name]} -- generated by trajpred.report; needs \\usepackage{{amssymb}}",
           f"\\begin{{tabular}}{{{spec}}}", r"\hline", " & ".join(header) + r" \\", r"\hline"]
    for block in table.blocks:
        out += [f"\\multicolumn{{{ncols}}}{{l}}{{{latex_escape(block.title)}}} \\\\", r"\hline"]
        if block.note:
            note = latex_escape(block.note)
            out.append(f"\\multicolumn{{{ncols}}}{{l}}{{\\footnotesize {note}}} \\\\")
        for row in block.rows:
            cells = _row_cells(table, row, _LATEX)
            cells[0] = _latex_label(row)
            cells[-1] = latex_escape(cells[-1])
            out.append(" & ".join(cells) + r" \\")
        out.append(r"\hline")
    out.append(r"\end{tabular}")
    legend = conventions(table, "in bold").replace("±", "$\\pm$").replace(DASH, "\\textemdash")
    notes = [legend, latex_escape(_provenance(table))]
    notes += [f"[{i}] {latex_escape(t)}" for i, t in enumerate(table.footnotes, 1)]
    notes += [f"Warning: {latex_escape(w)}" for w in table.warnings]
    out += ["", r"\par\smallskip{\footnotesize", " \\\\\n".join(notes), "}"]
    return "\n".join(out) + "\n"


def table_frame(table: Table) -> pd.DataFrame:
    """The table as tidy numbers (full precision) for CSV: one line per row and block."""
    records = []
    for block in table.blocks:
        for row in block.rows:
            rec: dict[str, Any] = {
                "table": table.name, "dataset": block.dataset, "scored": block.scored,
                "source": row.source, "row": row.key, "label": row.label,
            }
            for col in table.switch_columns:
                rec[col.lower().replace(" ", "_")] = row.switches.get(col)
            rec.update(status=row.status, n_ok=row.n_ok, n_failed=row.n_failed,
                       n_running=row.n_running)
            for metric in METRICS:
                cell = row.cells[metric]
                rec[metric] = cell.mean
                rec[f"{metric}_std"] = cell.std
                rec[f"{metric}_n"] = cell.n
                rec[f"{metric}_best"] = cell.best
            rec["notes"] = " | ".join(table.footnotes[n - 1] for n in row.notes)
            records.append(rec)
    return pd.DataFrame.from_records(records)


def render_csv(table: Table) -> str:
    """CSV text of :func:`table_frame`."""
    return table_frame(table).to_csv(index=False)


def write_table(table: Table, out_dir: Path) -> list[Path]:
    """Write ``<name>.md``, ``<name>.tex`` and ``<name>.csv`` into ``out_dir``."""
    outputs = {
        out_dir / f"{table.name}.md": render_markdown(table),
        out_dir / f"{table.name}.tex": render_latex(table),
        out_dir / f"{table.name}.csv": render_csv(table),
    }
    for path, text in outputs.items():
        write_text_atomic(path, text)
    return list(outputs)
