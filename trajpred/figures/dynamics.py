"""Learned dynamics at a glance: the matrices as heat maps, each discrete step's eigenvalues.

A rollout stays bounded only if every discrete step it repeats has spectral
radius at most 1: the state step ``F = d psi / d s`` of the dynamics and the
control step ``A3`` of eq. 14. Their eigenvalues are drawn against the unit
circle, so an unstable model (a trained paper-literal ``A3`` reached
ρ = 1.053) shows at once.
"""
from __future__ import annotations

import numpy as np
import torch
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from trajpred.figures.output import new_figure


@torch.no_grad()
def discrete_steps(model, dt: float) -> dict[str, np.ndarray]:
    """The square matrices a rollout repeats, by name.

    - ``"F = dψ/ds"``: the state step's Jacobian of the dynamics at rest
      (constant for the linear SSM; for Koopman the lifted linear part's
      Euler step ``I + Δt A1``);
    - ``"A3"``: the control evolution's transition as the decoder uses it.
    """
    out: dict[str, np.ndarray] = {}
    dynamics, decoder = getattr(model, "dynamics", None), getattr(model, "decoder", None)
    if dynamics is not None and hasattr(dynamics, "A1"):
        a1 = dynamics.A1.detach().double()
        out["I + Δt·A1 (lifted step)"] = (torch.eye(a1.shape[0], dtype=a1.dtype) + dt * a1).numpy()
    elif dynamics is not None and hasattr(dynamics, "jacobian"):
        param = next(dynamics.parameters())
        rest = torch.zeros(1, 4, dtype=param.dtype)
        u = torch.zeros(1, dynamics.control_dim, dtype=param.dtype)
        out["F = dψ/ds (state step)"] = dynamics.jacobian(rest, u, dt)[0].double().numpy()
    if decoder is not None and hasattr(decoder, "transition"):
        out["A3 (control step)"] = decoder.transition().detach().double().numpy()
    return out


def _heatmap(fig: Figure, ax, name: str, m: np.ndarray) -> None:
    lim = float(np.abs(m).max()) or 1.0
    image = ax.imshow(m, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest", aspect="auto")
    ax.set_title(f"{name} {m.shape[0]}×{m.shape[1]}", fontsize=9)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04)


def draw_dynamics(matrices: dict[str, np.ndarray], steps: dict[str, np.ndarray], *, title: str) -> Figure:
    """Heat maps of ``matrices`` (top) and the eigenvalues of ``steps`` in the complex plane (bottom)."""
    n_top = max(1, len(matrices))
    fig = new_figure(max(9.0, 3.2 * n_top), 7.5)
    grid = fig.add_gridspec(2, n_top)
    for i, (name, m) in enumerate(matrices.items()):
        _heatmap(fig, fig.add_subplot(grid[0, i]), name, np.atleast_2d(np.asarray(m, dtype=np.float64)))
    ax = fig.add_subplot(grid[1, :])
    ax.add_patch(Circle((0, 0), 1.0, fill=False, color="0.3", lw=1.0, ls="--", label="unit circle"))
    markers = ("o", "s", "^", "D")
    extent = 1.2
    for i, (name, m) in enumerate(steps.items()):
        ev = np.linalg.eigvals(m)
        rho = float(np.abs(ev).max())
        ax.plot(ev.real, ev.imag, markers[i % len(markers)], ms=7, alpha=0.8, ls="",
                label=f"{name}: ρ = {rho:.4f}" + (" (unstable)" if rho > 1 + 1e-9 else ""))
        extent = max(extent, 1.1 * float(np.abs(ev).max()))
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal", adjustable="box")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.axvline(0, color="0.7", lw=0.5)
    ax.set_xlabel("Re λ")
    ax.set_ylabel("Im λ")
    ax.set_title("eigenvalues of the discrete steps (bounded rollout: all inside the unit circle)", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
