"""Create figures without pyplot (no display, no global state) and write them as PNG + PDF."""
from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from trajpred.atomic import write_atomic

#: Every figure is written in these formats: PNG for screens and the README, PDF for papers.
FORMATS = ("png", "pdf")


def new_figure(width: float, height: float, *, dpi: int = 110) -> Figure:
    """A figure on its own Agg canvas."""
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, stem: str | Path, *, log=None) -> list[Path]:
    """Write ``<stem>.png`` and ``<stem>.pdf``, each atomically; returns the paths."""
    stem = Path(stem)
    paths = []
    for fmt in FORMATS:
        path = stem.with_name(f"{stem.name}.{fmt}")
        write_atomic(path, lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt))
        paths.append(path)
        if log is not None:
            log(str(path))
    return paths
