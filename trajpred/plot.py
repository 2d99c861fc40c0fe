"""Draw a few test scenes of a finished run as PNG files.

``python -m trajpred.plot <run_dir> [--scenes N] [--out DIR] [--every K] [--ellipse {2sigma,95}]``

Per agent: observed history (solid), ground-truth future (dashed), predicted
mean (red for the target, blue for neighbours) with covariance ellipses every
``K`` predicted steps (and at the last). The target agent is drawn thicker and
starred at its last observed position. Axes are equal, in metres of the sample
frame (``p_recording = p * flip + origin``).

Ellipses: from the 2x2 position covariance by eigen-decomposition, semi-axes
``k * sqrt(eigenvalue)`` along the eigenvectors. The default ``k = 2`` is the
2σ ellipse (it holds 1 - exp(-2) ≈ 86.5 % of a 2-D Gaussian);
``--ellipse 95`` uses ``k = sqrt(chi2_2(0.95)) = sqrt(-2 ln 0.05) ≈ 2.448``,
the 95 % region.

Rendering is headless (the Agg canvas; pyplot is never imported). Files go to
``<run_dir>/plots/`` by default, each written atomically; their paths are
printed.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, Patch

from trajpred.errors import TrajpredError
from trajpred.inspect_run import (first_scenes, load_run, model_label, predict_scenes, read_record, scene_meta,
                                  write_atomic)

#: ``sqrt(chi2.ppf(0.95, df=2))``: the 95 % ellipse of a 2-D Gaussian in standard deviations.
CHI2_95_2DOF_SCALE = math.sqrt(-2.0 * math.log(0.05))
ELLIPSE_SCALES = {"2sigma": (2.0, "2σ"), "95": (CHI2_95_2DOF_SCALE, "95 %")}

TARGET_COLOUR, NEIGHBOUR_COLOUR = "tab:red", "tab:blue"
HISTORY_TARGET, HISTORY_NEIGHBOUR = "black", "0.45"


def ellipse_axes(cov, scale: float = 2.0) -> tuple[float, float, float]:
    """Semi-axes and orientation of the ``scale``-σ ellipse of a 2x2 covariance.

    Args:
        cov: [2, 2] covariance (array-like; symmetrised, negative eigenvalues clipped to 0).
        scale: number of standard deviations (2 for 2σ, :data:`CHI2_95_2DOF_SCALE` for 95 %).

    Returns:
        ``(semi_major, semi_minor, angle_deg)``: semi-axis lengths (same unit as
        the positions) and the major axis' angle from +x, counter-clockwise, in degrees.
    """
    c = np.asarray(cov, dtype=np.float64).reshape(2, 2)
    vals, vecs = np.linalg.eigh(0.5 * (c + c.T))  # ascending
    vals = np.clip(vals, 0.0, None)
    major = vecs[:, 1]
    angle = math.degrees(math.atan2(major[1], major[0]))
    return scale * math.sqrt(vals[1]), scale * math.sqrt(vals[0]), angle


def _masked(points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = points.astype(np.float64).copy()
    out[~mask] = np.nan  # gaps break the line instead of jumping to (0, 0)
    return out


def ellipse_steps(pred_len: int, every: int) -> list[int]:
    """Predicted steps that get an ellipse: every ``every``-th and the last."""
    steps = list(range(every - 1, pred_len, every))
    if not steps or steps[-1] != pred_len - 1:
        steps.append(pred_len - 1)
    return steps


def draw_scene(sample, pred, *, title: str, every: int = 5, ellipse: str = "2sigma") -> Figure:
    """One scene as a matplotlib ``Figure`` (Agg canvas)."""
    scale, scale_label = ELLIPSE_SCALES[ellipse]
    hist = sample.x[..., :2].numpy()
    obs = sample.obs_mask.numpy().astype(bool)
    gt = sample.y[..., :2].numpy()
    fut = sample.fut_mask.numpy().astype(bool)
    mean = pred.mean.numpy()
    cov = None if pred.cov is None else pred.cov.numpy()
    target = sample.target_mask.numpy().astype(bool)

    fig = Figure(figsize=(9, 8), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    steps = ellipse_steps(mean.shape[1], every)
    # Neighbours first, so the target is drawn on top.
    for a in sorted(range(len(target)), key=lambda i: bool(target[i])):
        is_t = bool(target[a])
        hc, pc = (HISTORY_TARGET, TARGET_COLOUR) if is_t else (HISTORY_NEIGHBOUR, NEIGHBOUR_COLOUR)
        lw, z = (2.4, 4) if is_t else (1.2, 2)
        h = _masked(hist[a], obs[a])
        ax.plot(h[:, 0], h[:, 1], "-", color=hc, lw=lw, zorder=z)
        if fut[a].any():
            g = _masked(np.concatenate([hist[a, -1:], gt[a]]), np.concatenate([[True], fut[a]]))
            ax.plot(g[:, 0], g[:, 1], "--", color=hc, lw=lw, zorder=z)
        m = np.concatenate([hist[a, -1:], mean[a]])
        ax.plot(m[:, 0], m[:, 1], "-", color=pc, lw=lw, alpha=0.95, zorder=z + 1)
        ax.plot(*hist[a, -1], marker="*" if is_t else "o", ms=14 if is_t else 5, color=hc,
                markeredgecolor="white" if is_t else hc, zorder=z + 2)
        if cov is not None:
            for k in steps:
                major, minor, angle = ellipse_axes(cov[a, k], scale)
                ax.add_patch(Ellipse(tuple(mean[a, k]), 2 * major, 2 * minor, angle=angle, facecolor=pc,
                                     edgecolor=pc, alpha=0.18 if is_t else 0.10, lw=0.8, zorder=z))
    # Limits from the trajectories (not the ellipses, which may be huge for a poorly trained model).
    pts = np.concatenate([hist[obs], gt[fut], mean.reshape(-1, 2)])
    pts = pts[np.isfinite(pts).all(axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, float((hi - lo).max()) / 2
    half += max(5.0, 0.08 * half)  # a square window: equal axes without resizing the limits
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_xlabel("x (m, sample frame)")
    ax.set_ylabel("y (m, sample frame)")
    ax.set_title(title, fontsize=10)
    handles = [
        Line2D([], [], color=HISTORY_TARGET, lw=2.4, label="observed history"),
        Line2D([], [], color=HISTORY_TARGET, lw=2.4, ls="--", label="ground-truth future"),
        Line2D([], [], color=TARGET_COLOUR, lw=2.4, label="predicted mean (target)"),
        Line2D([], [], color=NEIGHBOUR_COLOUR, lw=1.2, label="predicted mean (neighbours)"),
        Line2D([], [], color=HISTORY_TARGET, marker="*", ms=12, ls="", markeredgecolor="white",
               label="target agent (last observed)"),
        Line2D([], [], color=HISTORY_NEIGHBOUR, lw=1.2, label="neighbours: history / future (grey)"),
    ]
    if cov is not None:
        handles.append(Patch(facecolor=TARGET_COLOUR, alpha=0.3, label=f"{scale_label} ellipse every {every} steps"))
    ax.legend(handles=handles, loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    return fig


def plot_run(run_dir: str | Path, *, scenes: int = 4, out: str | Path | None = None, every: int = 5,
             ellipse: str = "2sigma", cache_dir: str | None = None, log=print) -> list[Path]:
    """Draw the first ``scenes`` test scenes of a run; returns the PNG paths."""
    if every < 1:
        raise TrajpredError(f"--every={every}: expected a positive number of steps")
    if ellipse not in ELLIPSE_SCALES:
        raise TrajpredError(f"--ellipse={ellipse}: expected one of {', '.join(ELLIPSE_SCALES)}")
    run_dir = Path(run_dir)
    cfg, datamodule, system = load_run(run_dir, cache_dir=cache_dir)
    label = model_label(cfg, read_record(run_dir))
    out_dir = Path(out) if out is not None else run_dir / "plots"
    paths = []
    chosen = first_scenes(datamodule, scenes)
    for (index, sample), pred in zip(chosen, predict_scenes(system, [s for _, s in chosen])):
        meta = scene_meta(datamodule, sample, index)
        t = int(sample.target_mask.nonzero()[0, 0])
        err = np.linalg.norm(pred.mean[t].numpy() - sample.y[t, :, :2].numpy(), axis=-1)[sample.fut_mask[t].numpy()]
        score = f" · target ADE {err.mean():.2f} m, FDE {err[-1]:.2f} m" if err.size else ""
        rec = meta["recording"] if meta["recording"] is not None else meta["recording_index"]
        title = (f"{cfg.data.name} · {label} · test scene {index}{score}\n"
                 f"recording {rec} · first observed frame {meta['first_frame']} · target track {meta['target_track']}"
                 f" · {meta['num_agents']} agents")
        fig = draw_scene(sample, pred, title=title, every=every, ellipse=ellipse)
        path = out_dir / f"test_scene_{index:03d}.png"
        write_atomic(path, lambda tmp, fig=fig: fig.savefig(tmp, format="png"))
        paths.append(path)
        log(str(path))
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="a run directory written by run.py")
    parser.add_argument("--scenes", type=int, default=4, help="first N test scenes (default 4)")
    parser.add_argument("--out", default=None, help="output directory (default <run_dir>/plots)")
    parser.add_argument("--every", type=int, default=5, help="an ellipse every K predicted steps (default 5)")
    parser.add_argument("--ellipse", choices=sorted(ELLIPSE_SCALES), default="2sigma",
                        help="2sigma (default) or 95 (the chi-square 95 %% region, 2.448 σ)")
    parser.add_argument("--cache-dir", default=None, help="override the run's data.cache_dir")
    args = parser.parse_args(argv)
    try:
        plot_run(args.run_dir, scenes=args.scenes, out=args.out, every=args.every, ellipse=args.ellipse,
                 cache_dir=args.cache_dir)
    except TrajpredError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
