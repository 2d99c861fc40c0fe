"""Draw a finished run's figures, or a sweep's training curves, as PNG + PDF.

``python -m trajpred.runs.plot RUN [--scenes N] [--out DIR] [--every K] [--ellipse {2sigma,95}] [--compare RUN2 ...]``

For a run directory, everything that applies to its model:

- ``test_scene_XXX``: the first N test scenes with 2σ ellipses
  (:mod:`trajpred.figures.scene`; highway scenes get a stretched lateral axis);
- ``controls_scene_XXX``: the inferred controls beside the predicted
  acceleration (models whose predictions carry controls ``u``);
- ``dynamics``: the learned matrices and the eigenvalues of each discrete step
  (models with ``interpretability()``);
- ``curves``: train/val loss and val ADE/FDE per epoch (from the CSV log);
- with ``--compare``: ``compare_scene_XXX``, the same scenes predicted by RUN
  and every RUN2 ..., side by side (the runs must share the dataset).

For a sweep directory (no ``config.yaml``, runs below it): ``sweep_curves``,
the validation ADE per epoch of every run. Files go to ``RUN/plots/`` by default;
their paths are printed. Rendering is headless (Agg; pyplot is never imported).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trajpred.errors import TrajpredError
from trajpred.figures import controls, curves, dynamics
from trajpred.figures.output import save_figure
from trajpred.figures.scene import ELLIPSE_SCALES, draw_compare, draw_scene, target_score
from trajpred.runs.record import RunRecord
from trajpred.runs.load import controls_and_states, first_scenes, load_run, model_label, predict_scenes, scene_meta


def _scene_title(cfg, label: str, datamodule, sample, index: int, pred=None) -> str:
    meta = scene_meta(datamodule, sample, index)
    score = target_score(sample, pred) if pred is not None else ""
    score = f" · {score}" if score else ""
    rec = meta["recording"] if meta["recording"] is not None else meta["recording_index"]
    return (f"{cfg.data.name} · {label} · test scene {index}{score}\n"
            f"recording {rec} · first observed frame {meta['first_frame']} · target track {meta['target_track']}"
            f" · {meta['num_agents']} agents")


def plot_run(run_dir: str | Path, *, scenes: int = 4, out: str | Path | None = None, every: int = 5,
             ellipse: str = "2sigma", cache_dir: str | None = None, compare: list[str | Path] = (),
             log=print) -> list[Path]:
    """Draw every figure that applies to a run (see the module docstring); returns the paths written."""
    if every < 1:
        raise TrajpredError(f"--every={every}: expected a positive number of steps")
    if ellipse not in ELLIPSE_SCALES:
        raise TrajpredError(f"--ellipse={ellipse}: expected one of {', '.join(ELLIPSE_SCALES)}")
    run_dir = Path(run_dir)
    out_dir = Path(out) if out is not None else run_dir / "plots"
    if run_dir.is_dir() and not (run_dir / "config.yaml").exists() and any(run_dir.rglob("metrics.json")):
        runs = curves.sweep_curves(run_dir)
        return save_figure(curves.draw_sweep_curves(runs, title=f"sweep {run_dir.name}: validation ADE per epoch"),
                           out_dir / "sweep_curves", log=log)
    cfg, datamodule, system = load_run(run_dir, cache_dir=cache_dir)
    label = model_label(cfg, RunRecord.read(run_dir))
    dt = 1.0 / float(cfg.data.sample_rate)
    paths: list[Path] = []
    chosen = first_scenes(datamodule, scenes)
    samples = [s for _, s in chosen]
    preds = predict_scenes(system, samples)
    for (index, sample), pred in zip(chosen, preds):
        title = _scene_title(cfg, label, datamodule, sample, index, pred)
        paths += save_figure(draw_scene(sample, pred, title=title, every=every, ellipse=ellipse),
                             out_dir / f"test_scene_{index:03d}", log=log)
        u, state = controls_and_states(pred)
        if u is not None and state is not None:
            fig = controls.draw_controls(u=u.numpy(), velocity=state[..., 2:4].numpy(),
                                         last_velocity=sample.x[:, -1, 2:4].numpy(),
                                         target=sample.target_mask.numpy().astype(bool), dt=dt,
                                         title=f"{cfg.data.name} · {label} · test scene {index}: inferred controls")
            paths += save_figure(fig, out_dir / f"controls_scene_{index:03d}", log=log)
    model = system.model
    if callable(getattr(model, "interpretability", None)):
        mats = {k: v.detach().double().numpy() for k, v in model.interpretability().items()}
        fig = dynamics.draw_dynamics(mats, dynamics.discrete_steps(model, dt),
                                     title=f"{cfg.data.name} · {label}: learned matrices (Δt = {dt:g} s)")
        paths += save_figure(fig, out_dir / "dynamics", log=log)
    log_path = curves.find_log(run_dir)
    if log_path is not None:
        paths += save_figure(curves.draw_run_curves(curves.epoch_curves(log_path),
                                                    title=f"{cfg.data.name} · {label}: training curves"),
                             out_dir / "curves", log=log)
    if compare:
        paths += _compare(cfg, label, datamodule, chosen, preds, compare, out_dir, every=every, ellipse=ellipse,
                          cache_dir=cache_dir, log=log)
    return paths


def _compare(cfg, label, datamodule, chosen, preds, others, out_dir: Path, *, every: int, ellipse: str,
             cache_dir, log) -> list[Path]:
    """The same test scenes predicted by this run and each run of ``others``."""
    by_model = {label: preds}
    for other in others:
        other_cfg, _, other_system = load_run(other, cache_dir=cache_dir)
        for key in ("name", "obs_len", "pred_len", "sample_rate"):
            if other_cfg.data.get(key) != cfg.data.get(key):
                raise TrajpredError(f"--compare {other}: data.{key}={other_cfg.data.get(key)} differs from "
                                    f"{cfg.data.get(key)} of the first run; compared runs must share the dataset")
        other_label = model_label(other_cfg, RunRecord.read(other))
        while other_label in by_model:
            other_label += "'"
        by_model[other_label] = predict_scenes(other_system, [s for _, s in chosen])
    paths = []
    for k, (index, sample) in enumerate(chosen):
        title = _scene_title(cfg, " vs ".join(by_model), datamodule, sample, index)
        fig = draw_compare(sample, {m: p[k] for m, p in by_model.items()}, title=title, every=every, ellipse=ellipse)
        paths += save_figure(fig, out_dir / f"compare_scene_{index:03d}", log=log)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.runs.plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="a run directory written by run.py, or a sweep directory")
    parser.add_argument("--scenes", type=int, default=4, help="first N test scenes (default 4)")
    parser.add_argument("--out", default=None, help="output directory (default <run_dir>/plots)")
    parser.add_argument("--every", type=int, default=5, help="an ellipse every K predicted steps (default 5)")
    parser.add_argument("--ellipse", choices=sorted(ELLIPSE_SCALES), default="2sigma",
                        help="2sigma (default) or 95 (the chi-square 95 %% region, 2.448 σ)")
    parser.add_argument("--compare", nargs="+", default=[], metavar="RUN",
                        help="also draw these runs' predictions of the same scenes, side by side")
    parser.add_argument("--cache-dir", default=None, help="override the run's data.cache_dir")
    args = parser.parse_args(argv)
    try:
        plot_run(args.run_dir, scenes=args.scenes, out=args.out, every=args.every, ellipse=args.ellipse,
                 cache_dir=args.cache_dir, compare=args.compare)
    except TrajpredError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
