"""A laid-out Table 1 / Table 2 as grouped bars: one panel per metric, one group per dataset block.

Bars are our rows' means with ±1 sample std over seeds as error bars; the
best row per metric and block (as the table marks it) gets a black edge and
a star; the paper's printed numbers, when the table has them, are hollow
diamonds on the matching row. All metrics are lower-is-better.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from trajpred.figures.output import new_figure
from trajpred.metric_names import METRICS, NLL_METRICS
from trajpred.report.layout import Table


def _value(cell) -> float:
    return float("nan") if cell.mean is None or math.isnan(cell.mean) else float(cell.mean)


def draw_table(table: Table, *, title: str) -> Figure:
    """One figure for all blocks of ``table``; Shapes: 2 x 3 panels (the six metrics)."""
    blocks = [b for b in table.blocks if any(r.source == "ours" for r in b.rows)]
    keys: list[str] = []
    labels: dict[str, str] = {}
    for block in blocks:
        for row in block.rows:
            if row.source == "ours" and row.n_ok > 0 and row.key not in labels:  # rows not run get no bar
                keys.append(row.key)
                labels[row.key] = row.label
    colours = {k: f"C{i % 10}" for i, k in enumerate(keys)}
    width = 0.8 / max(1, len(keys))
    fig = new_figure(max(10.0, 1.2 * len(blocks) * max(1, len(keys)) * 0.6 + 4), 7.5)
    axes = fig.subplots(2, 3).ravel()
    for ax, metric in zip(axes, METRICS):
        drew = False
        for b, block in enumerate(blocks):
            ours = {r.key: r for r in block.rows if r.source == "ours" and r.n_ok > 0}
            paper = {r.key: r for r in block.rows if r.source != "ours"}
            for i, key in enumerate(keys):
                if key not in ours:
                    continue
                x = b + (i - (len(keys) - 1) / 2) * width
                cell = ours[key].cells[metric]
                value = _value(cell)
                if not math.isnan(value):
                    drew = True
                    err = cell.std if cell.std is not None and not math.isnan(cell.std) else 0.0
                    ax.bar(x, value, width * 0.95, yerr=err, color=colours[key], capsize=2,
                           edgecolor="black" if cell.best else "none", linewidth=1.4 if cell.best else 0)
                    if cell.best:
                        ax.annotate("★", (x, value + err), ha="center", va="bottom", fontsize=8)
                if key in paper and not math.isnan(_value(paper[key].cells[metric])):
                    ax.plot(x, _value(paper[key].cells[metric]), "D", mfc="none", mec="black", ms=5)
        ax.set_xticks(range(len(blocks)), [block.dataset for block in blocks], fontsize=8)
        ax.set_title(f"{metric} (lower is better)" if drew else f"{metric}: no values", fontsize=9)
        ax.grid(True, axis="y", lw=0.4, alpha=0.5)
        if metric in NLL_METRICS:
            ax.axhline(0, color="0.5", lw=0.6)
    handles = [Patch(color=colours[k], label=labels[k]) for k in keys]
    handles.append(Line2D([], [], marker="*", ls="", color="black", label="best of our rows (★, black edge)"))
    if any(r.source != "ours" for b in blocks for r in b.rows):
        handles.append(Line2D([], [], marker="D", ls="", mfc="none", mec="black", label="paper's value"))
    fig.legend(handles=handles, loc="lower center", ncol=min(6, len(handles)), fontsize=8)
    seeds = sorted({r.n_ok for b in blocks for r in b.rows if r.source == "ours" and r.n_ok > 0})
    fig.suptitle(f"{title} — mean ± std over seeds (n = {', '.join(map(str, seeds))})", fontsize=10)
    fig.tight_layout(rect=(0, 0.08 + 0.03 * (len(handles) // 6), 1, 1))
    return fig


def block_values(table: Table, metric: str) -> dict[tuple[str, str], float]:
    """(dataset, row key) -> our mean of ``metric``: what the bars show (for checks)."""
    return {(b.dataset, r.key): _value(r.cells[metric]) for b in table.blocks for r in b.rows if r.source == "ours"
            and not np.isnan(_value(r.cells[metric]))}
