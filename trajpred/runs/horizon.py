"""Displacement error per predicted step of finished runs: where in the horizon a model wins or loses.

``python -m trajpred.runs.horizon RUN [RUN ...] [--every K] [--figure STEM] [--cache-dir DIR]``

For each run directory, the test split's mean Euclidean error at every future
step ``k`` over the agents the run's metrics score there (``system.scored``),
from its best checkpoint (:func:`~trajpred.runs.load.load_run`). ADE averages
each agent's steps first, so the mean of these curves weighs agents with long
futures more; the curve is for comparing runs on the same data, step by step.
Prints one line per run, the error every ``K`` steps and at the last one, then
one line per (dataset, registry row) with the mean ± std over its seeds (and, for
ETH/UCY scenes, the scenes' average per seed, as the model study averages);
``--figure STEM`` draws those rows (:func:`~trajpred.figures.horizon.draw_horizon`)
as ``STEM.png`` and ``STEM.pdf``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from torch import Tensor

from trajpred.errors import TrajpredError
from trajpred.report.layout import fmt_mean_std
from trajpred.runs.record import RunRecord
from trajpred.metrics.functional import _masked_errors, _norm2
from trajpred.runs.load import load_run, per_run, read_config, split_batches
from trajpred.text_table import Column, render


def step_errors(pred: Tensor, target: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
    r"""Summed error and count per future step, float64.

    .. math:: e_k = \sum_a m_{a,k} \lVert \hat p_{a,k} - p_{a,k} \rVert_2, \qquad n_k = \sum_a m_{a,k}

    Shapes:
        pred, target: [A, T, 2]; mask: [A, T] bool. returns: ([T], [T]).
    """
    err = _norm2(_masked_errors(pred, target, mask))
    return err.sum(0), mask.sum(0).to(torch.float64)


@torch.no_grad()
def horizon_curve(run_dir: str | Path, *, cache_dir: str | None = None, batch_size: int = 256) -> Tensor:
    """Mean error per future step [T] (m) of a run on its test split; NaN where no agent is scored."""
    _, datamodule, system = load_run(run_dir, cache_dir=cache_dir)
    total = count = None
    for batch in split_batches(datamodule, "test", batch_size):
        e, n = step_errors(system(batch).mean, batch.y[..., :2], system.scored_mask(batch))
        total, count = (e, n) if total is None else (total + e, count + n)
    if total is None:
        raise TrajpredError(f"{run_dir}: the test split is empty")
    return torch.where(count > 0, total / count.clamp(min=1), float("nan"))


def row_curves(curves: dict[str, Tensor]) -> dict[tuple[str, str], Tensor]:
    """Runs' curves pooled by (dataset, registry row label), in the order first given: -> [seeds, T].

    The label and dataset come from each run's ``metrics.json`` (the report's
    keys, never the directory names); a run without them is its own row.
    """
    groups: dict[tuple[str, str], list[Tensor]] = {}
    for run_dir, curve in curves.items():
        record = RunRecord.read(run_dir)
        dataset = next(iter(record.metrics), "?")
        label = record.label or record.row or str(run_dir)
        groups.setdefault((dataset, label), []).append(curve)
    out = {}
    for key, members in groups.items():
        if len({len(c) for c in members}) > 1:
            raise TrajpredError(f"{key[1]} on {key[0]}: its runs predict different horizons "
                                f"({sorted({len(c) for c in members})} steps)")
        out[key] = torch.stack(members)
    return out


def eth_ucy_averages(curves: dict[str, Tensor]) -> dict[tuple[str, str], Tensor]:
    """Per registry label, the mean curve over the ETH/UCY scenes of each seed that has every scene: -> [seeds, T].

    The model study's rule (:func:`trajpred.report.study._with_eth_ucy_average`): one scene set,
    every scene any of the runs has, so the averages compare like with like; a seed that misses
    a scene is left out. Empty when no run is on an ETH/UCY scene.
    """
    from trajpred.report.study import eth_ucy_average_name

    by_label: dict[str, dict[int, dict[str, Tensor]]] = {}
    for run_dir, curve in curves.items():
        record = RunRecord.read(run_dir)
        dataset = next(iter(record.metrics), "")
        if dataset.startswith("eth_ucy_") and record.seed is not None:
            label = record.label or record.row or str(run_dir)
            found = by_label.setdefault(label, {}).setdefault(int(record.seed), {})
            if dataset in found:
                raise TrajpredError(f"{label} on {dataset}: two runs of seed {record.seed} given; give one of them")
            found[dataset] = curve
    scenes = sorted({d for seeds in by_label.values() for found in seeds.values() for d in found})
    out = {}
    for label, seeds in by_label.items():
        full = [found for _, found in sorted(seeds.items()) if set(found) == set(scenes)]
        if not full:
            continue
        lengths = {len(found[d]) for found in full for d in scenes}
        if len(lengths) > 1:
            raise TrajpredError(f"{label} on ETH/UCY: its scenes' runs predict different horizons ({sorted(lengths)} steps)")
        out[(eth_ucy_average_name(len(scenes)), label)] = torch.stack(
            [torch.stack([found[d] for d in scenes]).mean(0) for found in full])
    return out


def _mean_std(seeds: Tensor, k: int) -> str:
    values = seeds[:, k]
    return fmt_mean_std(float(values.mean()), float(values.std(correction=1)) if len(values) > 1 else None, 3)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.runs.horizon", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dirs", nargs="+", help="run directories written by run.py")
    parser.add_argument("--every", type=int, default=5, help="print every K-th step (and the last)")
    parser.add_argument("--figure", default=None, metavar="STEM",
                        help="draw the rows' mean ± std per step as STEM.png and STEM.pdf")
    parser.add_argument("--cache-dir", default=None, help="override the runs' data.cache_dir")
    args = parser.parse_args(argv)
    if args.every < 1:
        print(f"error: --every={args.every}: expected a positive number of steps", file=sys.stderr)
        return 2
    curves, failed = per_run(args.run_dirs, lambda run_dir: horizon_curve(run_dir, cache_dir=args.cache_dir))
    if curves:
        length = max(len(c) for c in curves.values())
        steps = sorted({*range(args.every - 1, length, args.every), length - 1})
        columns = [Column("run", "run", "")] + [Column(f"k{k + 1}", f"step {k + 1}", ".3f") for k in steps]
        rows = [{"run": str(run), **{f"k{k + 1}": float(c[k]) for k in steps if k < len(c)}} for run, c in curves.items()]
        print(render(rows, columns))
        try:
            pooled = {**row_curves(curves), **eth_ucy_averages(curves)}
        except TrajpredError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        columns = [Column("dataset", "dataset", ""), Column("row", "row", ""), Column("n", "seeds", "d")]
        columns += [Column(f"k{k + 1}", f"step {k + 1}", "") for k in steps]
        print()
        print(render([{"dataset": d, "row": label, "n": len(seeds),
                       **{f"k{k + 1}": _mean_std(seeds, k) for k in steps if k < seeds.shape[1]}}
                      for (d, label), seeds in pooled.items()], columns))
        if args.figure and failed:
            print(f"error: {failed} run(s) failed to load, so no figure was written to {args.figure}.*", file=sys.stderr)
        elif args.figure:
            from trajpred.figures.horizon import draw_horizon
            from trajpred.figures.output import save_figure

            dt = _step_length(next(iter(curves)))
            save_figure(draw_horizon(pooled, dt=dt, title="error per predicted step"), args.figure, log=print)
    return 2 if failed else 0


def _step_length(run_dir: str) -> float | None:
    """The run's ``horizon.dt`` (s), or None where its config does not say."""
    try:
        return float(read_config(run_dir).horizon.dt)
    except (TrajpredError, AttributeError, KeyError, TypeError, ValueError):  # no horizon.dt: the axis is in steps
        return None


if __name__ == "__main__":
    sys.exit(main())
