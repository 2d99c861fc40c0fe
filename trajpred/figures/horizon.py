"""Error per predicted step of registry rows, seeds pooled: where in the horizon a model wins or loses.

Input is :func:`trajpred.runs.horizon.row_curves`'s ``(dataset, row label) ->
[seeds, T]``. One panel pair per dataset: the mean error per step with a
±1 std band over seeds (left), and each row's mean relative to the first
row's (right), where differences of a few percent at the start of the
horizon are visible at all.
"""
from __future__ import annotations

import textwrap

import numpy as np
from matplotlib.figure import Figure
from torch import Tensor

from trajpred.errors import TrajpredError
from trajpred.figures.output import new_figure

#: Characters a row's label keeps in a legend or panel title: study labels are sentences, and a label wider
#: than its panel covered the curves and the neighbouring panel.
LABEL_WIDTH = 48


def short_label(label: str) -> str:
    """``label`` cut at a word to :data:`LABEL_WIDTH` characters, marked with an ellipsis where cut."""
    return textwrap.shorten(label, LABEL_WIDTH, placeholder=" …")


def draw_horizon(curves: dict[tuple[str, str], Tensor], *, dt: float | None = None, title: str = "") -> Figure:
    """Mean ± std error per step (left) and the ratio to the first row given (right), per dataset.

    Args:
        curves: (dataset, row label) -> per-seed curves [S, T] (m).
        dt: step length (s): the x axis in seconds; None: in steps.
        title: the figure's title.
    """
    if not curves:
        raise TrajpredError("no run to draw")
    datasets = list(dict.fromkeys(d for d, _ in curves))
    fig = new_figure(10.0, 3.8 * len(datasets))
    axes = np.asarray(fig.subplots(len(datasets), 2, squeeze=False))
    for (left, right), dataset in zip(axes, datasets):
        rows = [(label, c.double().numpy()) for (d, label), c in curves.items() if d == dataset]
        reference = np.nanmean(rows[0][1], axis=0)
        for i, (label, seeds) in enumerate(rows):
            steps = np.arange(1, seeds.shape[1] + 1) * (dt if dt else 1.0)
            mean = np.nanmean(seeds, axis=0)
            std = np.nanstd(seeds, axis=0, ddof=1) if seeds.shape[0] > 1 else np.zeros_like(mean)
            colour = f"C{i % 10}"
            name = f"{short_label(label)} ({seeds.shape[0]} seed{'s' if seeds.shape[0] != 1 else ''})"
            left.plot(steps, mean, "-", lw=1.4, color=colour, label=name)
            left.fill_between(steps, mean - std, mean + std, color=colour, alpha=0.2, lw=0)
            n = min(len(mean), len(reference))
            right.plot(steps[:n], mean[:n] / reference[:n], "-", lw=1.4, color=colour)
        left.set_ylabel("mean error (m)")
        right.set_ylabel("error / the first row's")
        right.axhline(1.0, color="0.5", lw=0.8)
        left.set_title(dataset, fontsize=9)
        right.set_title(f"relative to {short_label(rows[0][0])}", fontsize=8)
        for ax in (left, right):
            ax.set_xlabel("prediction time (s)" if dt else "future step")
            ax.grid(True, lw=0.4, alpha=0.5)
        left.legend(fontsize=7, loc="upper left", framealpha=0.8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
