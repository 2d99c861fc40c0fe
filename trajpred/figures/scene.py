"""Test scenes: history, ground truth, predicted means and covariance ellipses; several models side by side.

Per agent: observed history (solid), ground-truth future (dashed), predicted
mean (red for the target, blue for neighbours) with covariance ellipses every
``K`` predicted steps (and at the last). The target agent is drawn thicker and
starred at its last observed position. A multi-modal prediction's mean is its
most probable mode; the target's every mode is drawn beside it (dotted, more
opaque the more probable), its probability written at its end.

Axes are in metres of the sample frame (``p_recording = p * flip + origin``)
and equal, unless the scene is far longer than wide (a highway: 200 m along,
a few metres across, where a lane change would be a flat line): then the
lateral axis is stretched to fill the panel, and the panel says by how much.

Ellipses: from the 2x2 position covariance by eigen-decomposition, semi-axes
``k * sqrt(eigenvalue)`` along the eigenvectors. The default ``k = 2`` is the
2σ ellipse (it holds 1 - exp(-2) ≈ 86.5 % of a 2-D Gaussian);
``ellipse="95"`` uses ``k = sqrt(chi2_2(0.95)) = sqrt(-2 ln 0.05) ≈ 2.448``,
the 95 % region.
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, Patch

from trajpred.figures.output import new_figure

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


def target_score(sample, pred) -> str:
    """``"target ADE a m, FDE f m"`` over the target's valid future steps ("" when it has none)."""
    t = int(sample.target_mask.nonzero()[0, 0])
    err = np.linalg.norm(pred.mean[t].numpy() - sample.y[t, :, :2].numpy(), axis=-1)[sample.fut_mask[t].numpy()]
    return f"target ADE {err.mean():.2f} m, FDE {err[-1]:.2f} m" if err.size else ""


def _trajectory_points(sample, means) -> np.ndarray:
    """Finite observed, true future and predicted positions [P, 2]: what the window must show.

    Not the ellipses, which may be huge for a poorly trained model.
    """
    hist, obs = sample.x[..., :2].numpy(), sample.obs_mask.numpy().astype(bool)
    gt, fut = sample.y[..., :2].numpy(), sample.fut_mask.numpy().astype(bool)
    pts = np.concatenate([hist[obs], gt[fut], *(m.numpy().reshape(-1, 2) for m in means)])
    return pts[np.isfinite(pts).all(axis=1)]


def _shown_means(sample, pred) -> list:
    """The predicted positions a panel draws: every agent's mean and the target's modes."""
    if pred.mode_mean is None:
        return [pred.mean]
    return [pred.mean, pred.mode_mean[sample.target_mask.bool()]]


#: Stretch the lateral axis once a scene is this many times longer than wide.
STRETCH_ABOVE = 4.0


def scene_limits(points: np.ndarray, *, aspect: float = 1.0) -> tuple[tuple[float, float], tuple[float, float], float]:
    """Axis limits of a panel of width/height ``aspect`` around ``points`` [P, 2], and the lateral stretch.

    Equal axes (stretch 1) unless the points are more than
    :data:`STRETCH_ABOVE` times longer (x) than wide (y): then y gets its own,
    tighter window and ``stretch`` says how much more a metre of y takes
    than a metre of x on screen.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2
    span = np.maximum(hi - lo, 1e-6)
    half_x = 0.5 * span[0] + max(5.0, 0.08 * 0.5 * span[0])
    half_y = 0.5 * span[1] + max(1.0, 0.15 * 0.5 * span[1])
    if span[0] > STRETCH_ABOVE * max(span[1], 1.0):
        stretch = max(1.0, (half_x / aspect) / half_y)
        half_y = (half_x / aspect) / stretch
    else:
        stretch = 1.0
        half = max(half_x, half_y * aspect)
        half_x, half_y = half, half / aspect
    return (centre[0] - half_x, centre[0] + half_x), (centre[1] - half_y, centre[1] + half_y), stretch


def legend_handles(*, with_cov: bool, every: int, scale_label: str, with_modes: bool = False) -> list:
    handles = [
        Line2D([], [], color=HISTORY_TARGET, lw=2.4, label="observed history"),
        Line2D([], [], color=HISTORY_TARGET, lw=2.4, ls="--", label="ground-truth future"),
        Line2D([], [], color=TARGET_COLOUR, lw=2.4, label="predicted mean (target)"),
        Line2D([], [], color=NEIGHBOUR_COLOUR, lw=1.2, label="predicted mean (neighbours)"),
        Line2D([], [], color=HISTORY_TARGET, marker="*", ms=12, ls="", markeredgecolor="white",
               label="target agent (last observed)"),
        Line2D([], [], color=HISTORY_NEIGHBOUR, lw=1.2, label="neighbours: history / future (grey)"),
    ]
    if with_cov:
        handles.append(Patch(facecolor=TARGET_COLOUR, alpha=0.3, label=f"{scale_label} ellipse every {every} steps"))
    if with_modes:
        handles.append(Line2D([], [], color=TARGET_COLOUR, lw=1.2, ls=":", label="modes (target), probability at end"))
    return handles


def mode_alphas(prob: np.ndarray) -> np.ndarray:
    """Line opacity of each mode [K] from its probability: 0.25 for an improbable mode, 1 for the most probable."""
    return 0.25 + 0.75 * prob / max(float(prob.max()), 1e-12)


def _draw_modes(ax, start: np.ndarray, modes: np.ndarray, prob: np.ndarray, *, z: int) -> None:
    """The target's modes ``modes`` [K, T, 2] from its last observed position, each labelled with its probability."""
    for k, alpha in enumerate(mode_alphas(prob)):
        m = np.concatenate([start[None], modes[k]])
        ax.plot(m[:, 0], m[:, 1], ":", color=TARGET_COLOUR, lw=1.2, alpha=float(alpha), zorder=z)
        ax.annotate(f"{prob[k]:.2f}", tuple(m[-1]), fontsize=7, color=TARGET_COLOUR, alpha=float(alpha),
                    xytext=(2, 2), textcoords="offset points", zorder=z)


def draw_scene_on(ax, sample, pred, *, title: str, every: int = 5, ellipse: str = "2sigma",
                  aspect: float = 1.0, limits=None) -> float:
    """Draw one scene's prediction into ``ax``; returns the lateral stretch (1 = equal axes).

    ``limits`` (``(xlim, ylim, stretch)`` of :func:`scene_limits`) shares one
    window between panels that compare models.
    """
    scale, _ = ELLIPSE_SCALES[ellipse]
    hist = sample.x[..., :2].numpy()
    obs = sample.obs_mask.numpy().astype(bool)
    gt = sample.y[..., :2].numpy()
    fut = sample.fut_mask.numpy().astype(bool)
    mean = pred.mean.numpy()
    cov = None if pred.cov is None else pred.cov.numpy()
    target = sample.target_mask.numpy().astype(bool)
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
        if is_t and pred.mode_mean is not None and pred.mode_prob is not None:
            _draw_modes(ax, hist[a, -1], pred.mode_mean[a].numpy(), pred.mode_prob[a].numpy(), z=z)
        if cov is not None:
            for k in steps:
                major, minor, angle = ellipse_axes(cov[a, k], scale)
                ax.add_patch(Ellipse(tuple(mean[a, k]), 2 * major, 2 * minor, angle=angle, facecolor=pc,
                                     edgecolor=pc, alpha=0.18 if is_t else 0.10, lw=0.8, zorder=z))
    if limits is None:
        limits = scene_limits(_trajectory_points(sample, _shown_means(sample, pred)), aspect=aspect)
    xlim, ylim, stretch = limits
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    if stretch == 1.0:
        ax.set_aspect("equal", adjustable="box")
        ax.set_ylabel("y (m, sample frame)")
    else:
        ax.set_ylabel(f"y (m, sample frame; lateral axis stretched ×{stretch:.0f})")
        ax.text(0.01, 0.02, f"lateral scale ×{stretch:.0f}: not equal axes", transform=ax.transAxes, fontsize=8,
                color="0.3", ha="left", va="bottom")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_xlabel("x (m, sample frame)")
    ax.set_title(title, fontsize=9)
    return stretch


def draw_scene(sample, pred, *, title: str, every: int = 5, ellipse: str = "2sigma") -> Figure:
    """One scene as a figure, with its legend."""
    fig = new_figure(9, 8)
    ax = fig.subplots()
    draw_scene_on(ax, sample, pred, title=title, every=every, ellipse=ellipse, aspect=9 / 8)
    ax.legend(handles=legend_handles(with_cov=pred.cov is not None, every=every,
                                     scale_label=ELLIPSE_SCALES[ellipse][1], with_modes=pred.mode_mean is not None),
              loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    return fig


def draw_compare(sample, preds: dict[str, object], *, title: str, every: int = 5,
                 ellipse: str = "2sigma") -> Figure:
    """The same scene predicted by several models (label -> Prediction), one panel each, one shared window."""
    n = len(preds)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = new_figure(5.5 * cols, 4.8 * rows + 0.8)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    limits = scene_limits(_trajectory_points(sample, [m for p in preds.values() for m in _shown_means(sample, p)]),
                          aspect=5.5 / 4.8)
    for ax, (label, pred) in zip(axes, preds.items()):
        score = target_score(sample, pred)
        draw_scene_on(ax, sample, pred, title=f"{label}: {score}" if score else label, every=every,
                      ellipse=ellipse, limits=limits)
    for ax in axes[n:]:
        ax.set_visible(False)
    with_cov = any(p.cov is not None for p in preds.values())
    with_modes = any(p.mode_mean is not None for p in preds.values())
    fig.legend(handles=legend_handles(with_cov=with_cov, every=every, scale_label=ELLIPSE_SCALES[ellipse][1],
                                      with_modes=with_modes),
               loc="lower center", ncol=4, fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig
