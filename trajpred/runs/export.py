"""Export what a trained model learned and inferred, for inspection outside the framework.

``python -m trajpred.runs.export <run_dir> [--scenes N] [--out DIR]``

Writes into ``DIR`` (default ``<run_dir>/export``), each file atomically:

``interpretability.pt``  (``torch.load(path, weights_only=True)``) a dict:
    ``matrices``: ``{name: Tensor}`` from the model's ``interpretability()``
    (proposed model: ``A`` [4, 4], ``B`` [4, d_u] for the linear SSM, or
    ``A1``, ``B1``, ``C`` for Koopman; ``A3`` [d_u, d_u], ``B3`` [d_u, g] of
    the control evolution); empty for a model without ``interpretability()``.
    ``scenes``: one dict per test scene (A agents, node 0 the target) with
    ``meta`` (recording, first frame, target track, origin, flip), ``x``
    [A, T_obs, 9] and ``obs_mask`` [A, T_obs] (observed history), ``y``
    [A, T_pred, 6] and ``gt`` [A, T_pred, 2] (ground-truth future),
    ``fut_mask`` [A, T_pred], ``target_mask`` [A], ``static`` [A, 8],
    ``mean`` [A, T_pred, 2], ``cov`` [A, T_pred, 2, 2] (or None), ``u``
    [A, T_pred, d_u] (the control driving each predicted step, of the most
    probable mode for a multi-modal model; None if the model has none),
    ``mode_mean`` [A, K, T_pred, 2], ``mode_cov`` and ``mode_prob`` [A, K]
    (None for a single Gaussian) and ``extras`` (every tensor of
    ``Prediction.extras``, e.g. ``Q``, ``state``, ``P``). Positions are in the sample frame:
    ``p_recording = p * flip + origin``.
``interpretability.json``  a human-readable summary: run, metrics, each
    matrix with its values and (square ones) eigenvalues, and per scene its
    meta, agents (class, observed/future steps, ADE/FDE) and control norms.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import torch
from torch import Tensor

from trajpred.data.recording import AGENT_CLASSES
from trajpred.errors import TrajpredError
from trajpred.atomic import write_atomic
from trajpred.runs.record import RunRecord
from trajpred.runs.load import (controls_and_states, find_checkpoint, first_scenes, load_run, model_label,
                                  predict_scenes, scene_meta)

FORMAT = "trajpred.export/1"

#: What each known matrix means (for the JSON summary).
MATRIX_NOTES: dict[str, str] = {
    "A": "state matrix of the linear SSM, continuous time: s_{t+1} = s_t + (A s_t + B u_t) dt, s = (px, py, vx, vy)",
    "B": "control matrix of the linear SSM: how each control channel drives (px, py, vx, vy)",
    "Bv": "velocity command of the linear SSM (discrete): v_{t+1} = Bv u_t in the co-moving frame, p_{t+1} = p_t + v_{t+1} dt",
    "A1": ("Koopman state matrix on the lifted state phi(s) = [s || MLP(s)]: "
           "s_{t+1} = s_t + (C A1 phi(s_t) + C B1 u_t) dt"),
    "B1": "Koopman control matrix on the lifted state",
    "C": "fixed truncation back to s = (px, py, vx, vy) (not learned)",
    "A3": "control evolution, discrete time: u_{t+1} = A3 u_t + B3 g(s_t, u_t)",
    "B3": "control evolution: how the interaction term g(s_t, u_t) changes the controls",
}


def matrices_of(model) -> dict[str, Tensor] | None:
    """The model's learned constant matrices, or None if it has no ``interpretability()``."""
    fn = getattr(model, "interpretability", None)
    if not callable(fn):
        return None
    return {k: v.detach().cpu().clone() for k, v in fn().items()}


def _round(values, digits: int = 6):
    if isinstance(values, list):
        return [_round(v, digits) for v in values]
    return None if not math.isfinite(values) else round(float(values), digits)


_FLAT_LIST = re.compile(r"\[\s*((?:-?[\d.eE+-]+|null)(?:,\s*(?:-?[\d.eE+-]+|null))*)\s*\]")


def dumps_readable(obj) -> str:
    """JSON with every innermost list of numbers (a matrix row, a vector) on one line."""
    text = json.dumps(obj, indent=2)
    return _FLAT_LIST.sub(lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]", text) + "\n"


def matrix_summary(name: str, m: Tensor) -> dict:
    out: dict = {"shape": list(m.shape)}
    if name in MATRIX_NOTES:
        out["meaning"] = MATRIX_NOTES[name]
    out["values"] = _round(m.double().tolist())
    if m.ndim == 2 and m.shape[0] == m.shape[1] and torch.isfinite(m).all():
        ev = torch.linalg.eigvals(m.double())
        order = torch.argsort(ev.abs(), descending=True)
        out["eigenvalues"] = [[_round(float(e.real)), _round(float(e.imag))] for e in ev[order]]
        out["spectral_radius"] = _round(float(ev.abs().max()))
    return out


def agent_summaries(sample, mean: Tensor) -> list[dict]:
    """Per agent: class, observed/future steps and ADE/FDE (m) over its valid future steps."""
    err = (mean - sample.y[..., :2]).norm(dim=-1)
    out = []
    for a in range(sample.num_nodes):
        fm = sample.fut_mask[a]
        cls = int(sample.static[a, : len(AGENT_CLASSES)].argmax())
        row = {"agent": a, "target": bool(sample.target_mask[a]), "class": AGENT_CLASSES[cls],
               "observed_steps": int(sample.obs_mask[a].sum()), "future_steps": int(fm.sum())}
        if fm.any():
            row["ADE"] = _round(float(err[a][fm].mean()), 4)
            row["FDE"] = _round(float(err[a][fm.nonzero()[-1, 0]]), 4)
        out.append(row)
    return out


def export_run(run_dir: str | Path, *, scenes: int = 8, out: str | Path | None = None,
               cache_dir: str | None = None, log=print) -> dict[str, Path]:
    """Export the first ``scenes`` test scenes of a run; returns ``{"pt": path, "json": path}``."""
    run_dir = Path(run_dir)
    cfg, datamodule, system = load_run(run_dir, cache_dir=cache_dir)
    ckpt = find_checkpoint(run_dir)
    record = RunRecord.read(run_dir)
    out_dir = Path(out) if out is not None else run_dir / "export"
    model = system.model
    matrices = matrices_of(model)
    label = model_label(cfg, record)

    tensors_scenes, json_scenes = [], []
    chosen = first_scenes(datamodule, scenes)
    for (index, sample), pred in zip(chosen, predict_scenes(system, [s for _, s in chosen])):
        extras = dict(pred.extras or {})
        u, _ = controls_and_states(pred)  # a multi-modal model's: its most probable mode's
        meta = scene_meta(datamodule, sample, index)
        tensors_scenes.append({
            "meta": meta,
            "x": sample.x, "obs_mask": sample.obs_mask, "y": sample.y, "gt": sample.y[..., :2].clone(),
            "fut_mask": sample.fut_mask, "target_mask": sample.target_mask, "static": sample.static,
            "origin": sample.origin.reshape(2), "flip": sample.flip.reshape(2),
            "mean": pred.mean, "cov": pred.cov, "u": u, "extras": extras,
            "mode_mean": pred.mode_mean, "mode_cov": pred.mode_cov, "mode_prob": pred.mode_prob,
        })
        shapes = {"mean": list(pred.mean.shape), "cov": None if pred.cov is None else list(pred.cov.shape),
                  "gt": list(sample.y[..., :2].shape), "u": None if u is None else list(u.shape),
                  "mode_mean": None if pred.mode_mean is None else list(pred.mode_mean.shape)}
        summary = {**meta, "target_agent": int(sample.target_mask.nonzero()[0, 0]), "shapes": shapes,
                   "agents": agent_summaries(sample, pred.mean)}
        if u is not None:
            summary["u_target_norm_per_step"] = _round(u[0].norm(dim=-1).tolist(), 4)
            summary["u_target_first_step"] = _round(u[0, 0].tolist(), 4)
        json_scenes.append(summary)

    note = ("model has interpretability(): exported its matrices and the inferred controls u"
            if matrices is not None else
            f"model {type(model).__name__} has no interpretability(): exported predictions only (no matrices)")
    if matrices is not None and not any(s["u"] is not None for s in tensors_scenes):
        note += " (its predictions carry no controls u)"
    common = {
        "format": FORMAT,
        "run_dir": str(run_dir.resolve()),
        "checkpoint": str(ckpt.resolve()),
        "dataset": str(cfg.data.name),
        "model": label,
        "model_class": f"{type(model).__module__}.{type(model).__qualname__}",
        "has_interpretability": matrices is not None,
        "note": note,
        "frame": "sample frame (m); recording frame: p_rec = p * flip + origin",
        "dt": 1.0 / float(cfg.data.sample_rate),
        "obs_len": int(cfg.data.obs_len),
        "pred_len": int(cfg.data.pred_len),
    }
    payload = {**common, "matrices": matrices or {}, "scenes": tensors_scenes}
    summary = {**common, "status": record.status, "metrics": record.metrics,
               "tensors": "interpretability.pt", "num_scenes": len(json_scenes),
               "matrices": {k: matrix_summary(k, v) for k, v in (matrices or {}).items()},
               "scenes": json_scenes}

    paths = {"pt": out_dir / "interpretability.pt", "json": out_dir / "interpretability.json"}
    write_atomic(paths["pt"], lambda tmp: torch.save(payload, tmp))
    write_atomic(paths["json"], lambda tmp: tmp.write_text(dumps_readable(summary)))
    log(note)
    for p in paths.values():
        log(str(p))
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.runs.export", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="a run directory written by run.py")
    parser.add_argument("--scenes", type=int, default=8, help="first N test scenes (default 8)")
    parser.add_argument("--out", default=None, help="output directory (default <run_dir>/export)")
    parser.add_argument("--cache-dir", default=None, help="override the run's data.cache_dir")
    args = parser.parse_args(argv)
    try:
        export_run(args.run_dir, scenes=args.scenes, out=args.out, cache_dir=args.cache_dir)
    except TrajpredError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
