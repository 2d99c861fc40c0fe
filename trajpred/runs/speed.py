"""Where a model loses to constant velocity: test error by each agent's last observed speed.

``python -m trajpred.runs.speed RUN [RUN ...] [--edges 0,0.2,0.8,1.5] [--cache-dir DIR]``

For each run directory, the test split's agents that are scored at every
future step (``system.scored``), from its best checkpoint, grouped by the
speed ``|v_0|`` of their last observed state: how many, the run's ADE and
constant velocity's from the same state, the along-track ratio of the
final displacement

.. math:: r = \\frac{(p_T - p_0) \\cdot v_0 / |v_0|}{|v_0|\\, T\\, \\Delta t}

of the run's prediction and of the truth (1: as far along the last heading as
constant velocity goes; below 1: slower), and the final displacement along
the agent's last observed *heading* feature ``(cos h, sin h)`` (m), which is
defined for standing agents too (pedestrian readers keep the last moving
heading). A model that trails constant velocity shows here whether standing
agents drift (the lowest bin) and which way: a displacement against the
heading where the truth's is not is a deceleration prior keyed on the
heading, applied to agents that have no speed left to lose.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from torch import Tensor

from trajpred.contract import NODE_FEATURES
from trajpred.errors import TrajpredError
from trajpred.runs.load import load_run, per_run, split_batches
from trajpred.text_table import Column, render

#: Speed bin edges (m/s): standing, slow, walking, fast (pedestrian scales; pass --edges for vehicles).
DEFAULT_EDGES = (0.0, 0.2, 0.8, 1.5)


def speed_breakdown(pred: Tensor, truth: Tensor, state: Tensor, *, dt: float,
                    edges: tuple[float, ...] = DEFAULT_EDGES, heading: Tensor | None = None) -> list[dict[str, float]]:
    """One row per speed bin ``[edges[i], edges[i+1])`` (the last open-ended) of fully scored agents.

    Args:
        pred, truth: predicted and true future positions [A, T, 2].
        state: last observed state ``(px, py, vx, vy)`` [A, 4].
        dt: step length (s).
        edges: increasing bin edges (m/s), from 0.
        heading: last observed heading (rad) [A], or None.

    Returns:
        rows with ``lo``, ``hi`` (inf for the last), ``n``, ``ade``, ``ade_cv``, the mean along-track
        ratios ``ratio`` (prediction) and ``ratio_true`` (NaN in a bin whose agents do not move, |v_0| = 0),
        and the mean final displacements along the heading ``along_heading`` and ``along_heading_true`` (m;
        NaN without ``heading``).
    """
    if list(edges) != sorted(edges) or edges[0] != 0:
        raise TrajpredError(f"speed bins: edges {list(edges)} must increase from 0")
    steps = torch.arange(1, pred.shape[1] + 1, dtype=state.dtype, device=state.device)
    p0, v0 = state[:, :2], state[:, 2:4]
    cv = p0[:, None] + v0[:, None] * (dt * steps)[None, :, None]
    ade = (pred - truth).norm(dim=-1).mean(1)
    ade_cv = (cv - truth).norm(dim=-1).mean(1)
    speed = v0.norm(dim=-1)
    direction = v0 / speed.clamp(min=1e-12)[:, None]
    reach = speed * pred.shape[1] * dt

    def ratio(traj: Tensor) -> Tensor:
        return ((traj[:, -1] - p0) * direction).sum(-1) / reach

    r_pred, r_true = ratio(pred), ratio(truth)
    if heading is None:
        h_pred = h_true = torch.full_like(speed, float("nan"))
    else:
        unit = torch.stack([heading.cos(), heading.sin()], dim=-1).to(state.dtype)
        h_pred, h_true = (((traj[:, -1] - p0) * unit).sum(-1) for traj in (pred, truth))
    rows = []
    for lo, hi in zip(edges, [*edges[1:], float("inf")]):
        k = (speed >= lo) & (speed < hi)
        moving = k & (speed > 0)
        rows.append({"lo": lo, "hi": hi, "n": int(k.sum()),
                     "ade": float(ade[k].mean()) if k.any() else float("nan"),
                     "ade_cv": float(ade_cv[k].mean()) if k.any() else float("nan"),
                     "ratio": float(r_pred[moving].mean()) if moving.any() else float("nan"),
                     "ratio_true": float(r_true[moving].mean()) if moving.any() else float("nan"),
                     "along_heading": float(h_pred[k].mean()) if k.any() else float("nan"),
                     "along_heading_true": float(h_true[k].mean()) if k.any() else float("nan")})
    return rows


def run_breakdown(run_dir: str | Path, *, edges: tuple[float, ...] = DEFAULT_EDGES, cache_dir: str | None = None,
                  batch_size: int = 256) -> list[dict[str, float]]:
    """:func:`speed_breakdown` of a finished run on its test split (agents scored at every future step)."""
    cfg, datamodule, system = load_run(run_dir, cache_dir=cache_dir)
    parts: list[tuple[Tensor, Tensor, Tensor, Tensor]] = []
    with torch.no_grad():
        for batch in split_batches(datamodule, "test", batch_size):
            keep = system.scored_mask(batch).all(1)
            parts.append((system(batch).mean[keep], batch.y[keep, :, :2], batch.x[keep, -1, :4],
                          batch.x[keep, -1, NODE_FEATURES.index("heading")]))
    if not parts or sum(len(p[0]) for p in parts) == 0:
        raise TrajpredError(f"{run_dir}: no test agent is scored at every future step")
    pred, truth, state, heading = (torch.cat(t) for t in zip(*parts))
    return speed_breakdown(pred, truth, state, dt=float(cfg.horizon.dt), edges=edges, heading=heading)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.runs.speed", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dirs", nargs="+", help="run directories written by run.py")
    parser.add_argument("--edges", default=",".join(str(e) for e in DEFAULT_EDGES),
                        help="speed bin edges in m/s, from 0 (default: %(default)s)")
    parser.add_argument("--cache-dir", default=None, help="override the runs' data.cache_dir")
    args = parser.parse_args(argv)
    try:
        edges = tuple(float(e) for e in args.edges.split(","))
    except ValueError:
        print(f"error: --edges={args.edges!r}: expected comma-separated numbers, e.g. 0,0.2,0.8", file=sys.stderr)
        return 2
    columns = [Column("run", "run", ""), Column("bin", "|v0| (m/s)", ""), Column("n", "agents", "d"),
               Column("ade", "ADE", ".3f"), Column("ade_cv", "CV ADE", ".3f"),
               Column("ratio", "along-track", ".3f"), Column("ratio_true", "truth's", ".3f"),
               Column("along_heading", "along heading (m)", "+.3f"), Column("along_heading_true", "truth's (m)", "+.3f")]
    results, failed = per_run(args.run_dirs, lambda run_dir: run_breakdown(run_dir, edges=edges, cache_dir=args.cache_dir))
    rows = [{**row, "run": run_dir, "bin": f"[{row['lo']:g}, {row['hi']:g})"}
            for run_dir, bins in results.items() for row in bins]
    if rows:
        print(render(rows, columns))
    return 2 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
