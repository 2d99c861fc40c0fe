"""Per-epoch training curves from Lightning's CSV log (``<run>/logs/**/metrics.csv``).

One run: train and validation loss, validation ADE and FDE per epoch. A sweep
directory: validation ADE per epoch of every run found below it, one colour
per registry row, one line per seed.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from trajpred.errors import TrajpredError
from trajpred.figures.output import new_figure
from trajpred.report.collect import collect_runs

#: Logged column -> what the curve shows.
CURVES = {"train/loss_epoch": "train loss", "val/loss": "validation loss", "val/ADE": "validation ADE",
          "val/FDE": "validation FDE"}


def find_log(run_dir: Path) -> Path | None:
    """The run's CSV metrics log (the newest, if Lightning wrote several versions)."""
    logs = sorted((run_dir / "logs").rglob("metrics.csv"), key=lambda p: p.stat().st_mtime) \
        if (run_dir / "logs").is_dir() else []
    return logs[-1] if logs else None


def epoch_curves(log: Path) -> pd.DataFrame:
    """One row per epoch, one column per logged curve of :data:`CURVES` (NaN where not logged).

    Lightning writes one CSV row per logging call (steps, epoch ends, the
    test); per epoch, each column's last logged value is kept.
    """
    try:
        frame = pd.read_csv(log)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise TrajpredError(f"{log}: not a readable CSV metrics log ({type(err).__name__})") from None
    if "epoch" not in frame:
        raise TrajpredError(f"{log}: no 'epoch' column; expected Lightning's CSVLogger metrics.csv")
    cols = [c for c in CURVES if c in frame]
    per_epoch = frame[["epoch", *cols]].dropna(how="all", subset=cols).groupby("epoch").last()
    return per_epoch.reindex(columns=list(CURVES))


def draw_run_curves(curves: pd.DataFrame, *, title: str) -> Figure:
    """Loss (left) and validation ADE/FDE (right) per epoch of one run."""
    fig = new_figure(10, 4)
    left, right = fig.subplots(1, 2)
    epochs = curves.index.to_numpy() + 1
    for col, ax, style in (("train/loss_epoch", left, "-o"), ("val/loss", left, "-s"), ("val/ADE", right, "-o"),
                           ("val/FDE", right, "-s")):
        values = curves[col].to_numpy(dtype=float)
        if np.isfinite(values).any():
            ax.plot(epochs, values, style, ms=4, label=CURVES[col])
    left.set_ylabel("loss")
    right.set_ylabel("m")
    for ax in (left, right):
        ax.set_xlabel("epoch")
        ax.grid(True, lw=0.4, alpha=0.5)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def sweep_curves(root: Path) -> dict[tuple[str, str, str], pd.DataFrame]:
    """(dataset, row label, seed) -> per-epoch curves, for every run with a log below ``root``."""
    runs = collect_runs([root])
    out = {}
    for run in runs.drop_duplicates("run_dir").itertuples(index=False):
        log = find_log(Path(run.run_dir))
        if log is None:
            continue
        label = run.label if isinstance(run.label, str) else (run.row if isinstance(run.row, str) else "?")
        seed = "?" if pd.isna(run.seed) else str(int(run.seed))
        curves = epoch_curves(log)
        if curves["val/ADE"].notna().any():
            out[(str(run.dataset), label, seed)] = curves
    return out


def draw_sweep_curves(runs: dict[tuple[str, str, str], pd.DataFrame], *, title: str) -> Figure:
    """Validation ADE per epoch: one panel per dataset, one colour per row, one line per seed."""
    if not runs:
        raise TrajpredError("no run with a validation ADE in its CSV log")
    datasets = sorted({d for d, _, _ in runs})
    labels = sorted({r for _, r, _ in runs})
    colours = {r: f"C{i % 10}" for i, r in enumerate(labels)}
    fig = new_figure(max(6.0, 5.0 * len(datasets)), 4.5)
    axes = np.atleast_1d(fig.subplots(1, len(datasets)))
    for ax, dataset in zip(axes, datasets):
        shown = set()
        for (d, row, seed), curves in sorted(runs.items()):
            if d != dataset:
                continue
            values = curves["val/ADE"].dropna()
            ax.plot(values.index.to_numpy() + 1, values.to_numpy(), "-o", ms=3, lw=1.2, color=colours[row],
                    alpha=0.8, label=None if row in shown else row)
            shown.add(row)
        ax.set_title(dataset, fontsize=9)
        ax.set_xlabel("epoch")
        ax.set_ylabel("validation ADE (m)")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
