"""How well a multi-modal model picks its mode: the most probable mode against the best of all.

``python -m trajpred.runs.modes RUN [RUN ...] [--cache-dir DIR]``

For each run directory of a model with ``mode_mean``/``mode_prob`` (MTP-GO,
mmTransformer, ``model.n_modes>1``), on its test split's scored agents, from
its best checkpoint: the ADE/FDE of the most probable mode (what the metrics
score), the best-of-K ADE/FDE

.. math:: \\mathrm{minADE}_K = \\frac1N \\sum_a \\min_k \\frac{1}{|T_a|}\\sum_{t \\in T_a}
          \\lVert \\mu_{a,k,t} - p_{a,t} \\rVert

(minFDE_K the same at each agent's last valid step), the share of agents whose
most probable mode is their best-ADE mode, and the mean largest probability.
A small minADE_K beside a large ADE says the modes cover the futures but the
probabilities do not pick the right one.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from torch import Tensor

from trajpred.contract import Prediction
from trajpred.errors import TrajpredError
from trajpred.metrics.functional import _at_last, _masked_errors, _norm2
from trajpred.runs.load import load_run, per_run, split_batches
from trajpred.text_table import Column, render

#: the sums :func:`mode_pick_update` accumulates; :func:`mode_pick_compute` divides them by ``n``.
_SUMS = ("ade", "fde", "min_ade", "min_fde", "picked_best", "max_prob")


def mode_pick_update(pred: Prediction, target: Tensor, mask: Tensor) -> dict[str, float]:
    """Per-batch sums over the agents with a valid future step.

    Args:
        pred: a multi-modal prediction (``mode_mean`` [A, K, T, 2], ``mode_prob`` [A, K]).
        target: [A, T, >=2]; mask: [A, T] bool, the scored points.

    Returns:
        ``{"n": agents, "ade", "fde", "min_ade", "min_fde", "picked_best", "max_prob": sums}``.
    """
    if pred.mode_mean is None or pred.mode_prob is None:
        raise TrajpredError("not a multi-modal prediction (no mode_mean / mode_prob): nothing to pick")
    m = mask.bool()
    agents = m.any(1)
    m, mu, prob, y = m[agents], pred.mode_mean[agents], pred.mode_prob[agents], target[agents, :, :2]
    k = mu.shape[1]
    # every mode as an agent of its own, agent-major, so the metrics' masked errors and last valid step apply
    m_k = m.repeat_interleave(k, dim=0)
    dist = _norm2(_masked_errors(mu.flatten(0, 1), y.repeat_interleave(k, dim=0), m_k))  # [A' K, T]
    ade = (dist.sum(-1) / m_k.sum(-1)).view(-1, k)  # [A', K]
    fde = _at_last(dist, m_k)[0].view(-1, k)
    pick = prob.argmax(1, keepdim=True)
    return {"n": int(agents.sum()), "ade": ade.gather(1, pick).sum().item(), "fde": fde.gather(1, pick).sum().item(),
            "min_ade": ade.min(1).values.sum().item(), "min_fde": fde.min(1).values.sum().item(),
            "picked_best": (ade.argmin(1, keepdim=True) == pick).sum().item(),
            "max_prob": prob.max(1).values.sum().item()}


def mode_pick_compute(sums: list[dict[str, float]]) -> dict[str, float]:
    """Means of the :func:`mode_pick_update` sums over all batches (an empty split raises)."""
    n = sum(s["n"] for s in sums)
    if n == 0:
        raise TrajpredError("no scored agent with a valid future step")
    return {"n": n, **{key: sum(s[key] for s in sums) / n for key in _SUMS}}


def run_mode_pick(run_dir: str | Path, *, cache_dir: str | None = None, batch_size: int = 256) -> dict[str, float]:
    """:func:`mode_pick_compute` of a finished run on its test split."""
    _, datamodule, system = load_run(run_dir, cache_dir=cache_dir)
    with torch.no_grad():
        sums = [mode_pick_update(system(batch), batch.y, system.scored_mask(batch))
                for batch in split_batches(datamodule, "test", batch_size)]
    try:
        return mode_pick_compute(sums)
    except TrajpredError as err:
        raise TrajpredError(f"{run_dir}: {err}") from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.runs.modes", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dirs", nargs="+", help="run directories written by run.py")
    parser.add_argument("--cache-dir", default=None, help="override the runs' data.cache_dir")
    args = parser.parse_args(argv)
    columns = [Column("run", "run", ""), Column("n", "agents", "d"), Column("ade", "ADE (most probable)", ".3f"),
               Column("min_ade", "minADE_K", ".3f"), Column("fde", "FDE (most probable)", ".3f"),
               Column("min_fde", "minFDE_K", ".3f"), Column("picked_best", "picks its best mode", ".3f"),
               Column("max_prob", "mean largest prob.", ".3f")]
    results, failed = per_run(args.run_dirs, lambda run_dir: run_mode_pick(run_dir, cache_dir=args.cache_dir))
    if results:
        print(render([{**stats, "run": run_dir} for run_dir, stats in results.items()], columns))
    return 2 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
