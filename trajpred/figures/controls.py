"""Inferred controls over the horizon, beside the predicted acceleration they cause.

The paper's control ``u_t`` [d_u] is abstract; its physical reading is the
acceleration it drives through ``B``. For one scene, the controls of all
agents and steps are projected on their two principal components (computed
over that scene), so the plot shows the directions in which the controls
actually vary; beside them, each agent's predicted acceleration, the finite
difference of the predicted velocity.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from trajpred.figures.output import new_figure
from trajpred.figures.scene import NEIGHBOUR_COLOUR, TARGET_COLOUR


def control_components(u: np.ndarray, k: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Projection of controls on their first ``k`` principal components.

    Args:
        u: [A, T, d_u] controls of one scene.
        k: components kept (fewer if ``d_u`` or the data have fewer).

    Returns:
        ``scores`` [A, T, k] (centred controls projected on the components) and
        ``explained`` [k], each component's share of the total variance.
    """
    flat = u.reshape(-1, u.shape[-1]).astype(np.float64)
    centred = flat - flat.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    k = min(k, vt.shape[0])
    total = float((sv**2).sum())
    explained = (sv[:k] ** 2) / total if total > 0 else np.zeros(k)
    return (centred @ vt[:k].T).reshape(*u.shape[:2], k), explained


def predicted_acceleration(velocity: np.ndarray, last_velocity: np.ndarray, dt: float) -> np.ndarray:
    """Backward differences of predicted velocity [A, T, 2] from the last observed one [A, 2]; -> [A, T, 2]."""
    v = np.concatenate([last_velocity[:, None], velocity], axis=1)
    return np.diff(v, axis=1) / dt


def draw_controls(*, u: np.ndarray, velocity: np.ndarray, last_velocity: np.ndarray, target: np.ndarray,
                  dt: float, title: str) -> Figure:
    """Controls (top: principal components) and predicted acceleration (bottom: ax, ay) per agent.

    Shapes:
        u [A, T, d_u]; velocity [A, T, 2] predicted; last_velocity [A, 2];
        target [A] bool.
    """
    scores, explained = control_components(u)
    accel = predicted_acceleration(velocity, last_velocity, dt)
    t = dt * np.arange(1, u.shape[1] + 1)
    fig = new_figure(10, 6.5)
    axes = fig.subplots(2, 2, sharex=True)
    order = sorted(range(len(target)), key=lambda a: bool(target[a]))  # target drawn last, on top
    for col in range(2):
        top, bottom = axes[0, col], axes[1, col]
        for a in order:
            colour, lw = (TARGET_COLOUR, 2.2) if target[a] else (NEIGHBOUR_COLOUR, 0.9)
            alpha = 1.0 if target[a] else 0.55
            if col < scores.shape[-1]:
                top.plot(t, scores[a, :, col], color=colour, lw=lw, alpha=alpha)
            bottom.plot(t, accel[a, :, col], color=colour, lw=lw, alpha=alpha)
        share = f" ({100 * explained[col]:.0f} % of variance)" if col < len(explained) else " (none)"
        top.set_title(f"control, principal component {col + 1}{share}", fontsize=9)
        top.set_ylabel(f"u · PC{col + 1}")
        bottom.set_title(f"predicted acceleration {'ax' if col == 0 else 'ay'} (sample frame)", fontsize=9)
        bottom.set_ylabel(f"{'ax' if col == 0 else 'ay'} (m/s²)")
        bottom.set_xlabel("prediction time (s)")
        for ax in (top, bottom):
            ax.grid(True, lw=0.4, alpha=0.5)
    handles = [Line2D([], [], color=TARGET_COLOUR, lw=2.2, label="target agent"),
               Line2D([], [], color=NEIGHBOUR_COLOUR, lw=0.9, label="neighbours")]
    axes[0, 0].legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
