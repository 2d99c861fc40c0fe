"""One run: data, model, Lightning system, fit, test, and the run record.

Every run directory (Hydra's output dir) ends up holding:

- ``.hydra/`` (Hydra's own: composed config, overrides, choices)
- ``config.yaml`` the fully resolved config
- ``metrics.json`` the run record (:class:`trajpred.runs.record.RunRecord`:
  status, registry labels, choices, seed, git commit, the test metrics per
  dataset; the only file the reports read)
- ``checkpoints/``, ``logs/`` (CSV / TensorBoard)
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import traceback
import warnings
from pathlib import Path

import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf, open_dict

from trajpred import REPO_ROOT
from trajpred.atomic import write_text_atomic
from trajpred.errors import ConfigError, TrajpredError, user_error
from trajpred.lit.averaging import check_averaging, weight_averaging
from trajpred.lit.fit_offline import FitOffline
from trajpred.metric_names import METRICS
from trajpred.models.arguments import require_int_in, require_positive_int
from trajpred.text_table import aligned
from trajpred.registry import PART_GROUPS
from trajpred.run_settings import MAX_SEED, changed_settings
from trajpred.runs.supersede import set_aside
from trajpred.runs.load import differing_weights, load_checkpoint_state
from trajpred.runs.record import CONFIG_FILE, RUN_LOCK, RunRecord, hold_run_dir


def git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO_ROOT,
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    commit = out.stdout.strip()
    return (commit + ("+dirty" if dirty else "")) if out.returncode == 0 and commit else None


def format_metrics(dataset: str, label: str, results: dict[str, float | None]) -> str:
    """One run's test metrics as a one-row table (``—``: not available, e.g. a point predictor's NLL)."""
    cells = ["—" if results.get(m) is None else f"{results[m]:.3f}" for m in METRICS]
    return "\n".join(aligned(["dataset", "model", *METRICS], [[dataset, label, *cells]],
                              [False, False, *(True for _ in METRICS)]))


def check_run_settings(cfg: DictConfig) -> None:
    """The top-level settings every run reads before it builds anything (:class:`ConfigError` naming the bad one)."""
    require_int_in(0, MAX_SEED, group="", seed=cfg.seed)
    if cfg.get("threads") is not None:
        require_positive_int(group="", threads=cfg.threads)
    check_averaging(cfg)


def fit_and_test(cfg: DictConfig, run_dir: Path) -> tuple[dict[str, float | None], float | None]:
    """Build everything from ``cfg``, train (if the model learns), test.

    Returns the test metrics and the best validation ADE (the checkpoint's
    score; None for a model that does not train): the objective of a
    hyper-parameter search, which must never see the test split.
    """
    if cfg.get("threads") is not None:  # checked by main (check_run_settings) before anything runs
        torch.set_num_threads(int(cfg.threads))
    L.seed_everything(cfg.seed, workers=True, verbose=False)  # the seed is in metrics.json; stderr stays for errors
    datamodule = instantiate(cfg.data)
    datamodule.prepare_data()
    datamodule.setup()
    model = instantiate(cfg.model)
    system = instantiate(cfg.system, model=model)
    logger = instantiate(cfg.logger) if cfg.get("logger") else False
    checkpoint = ModelCheckpoint(dirpath=run_dir / "checkpoints", monitor="val/ADE", mode="min", save_last=True,
                                 filename="best-epoch{epoch:03d}", auto_insert_metric_name=False)
    callbacks = [checkpoint, FitOffline(), *weight_averaging(cfg, trainable=system.trainable)]
    trainer = instantiate(cfg.trainer, logger=logger, callbacks=callbacks, default_root_dir=str(run_dir))
    if system.trainable:
        resume = resume_checkpoint(cfg.ckpt_path, system)
        trainer.fit(system, datamodule=datamodule, ckpt_path=resume, weights_only=True)
        best = own_checkpoint(checkpoint.best_model_path, run_dir / "checkpoints")
        trainer.test(system, datamodule=datamodule, ckpt_path=best, weights_only=True)
        score = checkpoint.best_model_score
        best_val = None if score is None or not torch.isfinite(score) else float(score)
    else:
        with warnings.catch_warnings():  # "no optimizer" is the point here, not a mistake to warn about
            warnings.filterwarnings("ignore", message=".*configure_optimizers.* returned `None`")
            trainer.fit(system, datamodule=datamodule)  # FitOffline fits the model and stops before the first epoch
        trainer.save_checkpoint(run_dir / "checkpoints" / "last.ckpt", weights_only=True)
        trainer.test(system, datamodule=datamodule)
        best_val = None
    return dict(system.test_results), best_val


def resume_checkpoint(path: str | None, system: torch.nn.Module) -> str | None:
    """``ckpt_path``, checked before Lightning resumes from it.

    It must be a file that loads without running code from it (``weights_only``)
    and holds a Lightning checkpoint of this configuration's weights (the same
    parameter names and shapes), so a wrong file stops with its name and what
    differs, not a traceback from deep inside ``fit``. Raises ConfigError.
    """
    if path is None:
        return None
    file = Path(str(path)).expanduser()
    if not file.is_file():
        raise ConfigError(f"ckpt_path={path}: no such file (expected a checkpoint, e.g. <run dir>/checkpoints/last.ckpt)")
    try:
        state = load_checkpoint_state(file)
    except TrajpredError as err:
        raise ConfigError(f"ckpt_path={path}: {err}") from None
    weights = state.get("state_dict")
    if not isinstance(weights, dict) or "optimizer_states" not in state:
        raise ConfigError(f"ckpt_path={path}: not a Lightning training checkpoint (no state_dict and optimizer "
                          "states to resume from)")
    differ = differing_weights(system.state_dict(), weights)
    if differ:
        key, got, want = differ[0]
        raise ConfigError(f"ckpt_path={path}: its weights are not this configuration's ({len(differ)} differ; first "
                          f"{key}: checkpoint {got}, this model {want}); resume with the settings it was trained with")
    return str(file)


def own_checkpoint(path: str | None, checkpoints: Path) -> str | None:
    """``path`` if it is a file inside this run's ``checkpoints/``, else None with a one-line warning.

    A resumed checkpoint restores ModelCheckpoint's ``best_model_path`` from
    its own (editable) state; a path elsewhere is never loaded.
    """
    if not path:
        return None
    resolved = Path(path).resolve()
    if resolved.is_file() and resolved.is_relative_to(checkpoints.resolve()):
        return str(resolved)
    print(f"warning: ignoring best checkpoint {path}: not a file in this run's {checkpoints}; "
          "testing the current weights", file=sys.stderr)
    return None


def moved_checkpoint(cfg: DictConfig, run_dir: Path, aside: Path) -> None:
    """Point ``cfg.ckpt_path`` at its new place when it was a file of ``run_dir`` that moved to ``aside``.

    Resuming a finished run in its own directory (to train it further) names a
    checkpoint the superseded record took with it.
    """
    path = cfg.get("ckpt_path")
    if not path:
        return
    resolved = Path(str(path)).expanduser().resolve()
    if resolved.is_relative_to(run_dir.resolve()) and not resolved.exists():
        moved = aside / resolved.relative_to(run_dir.resolve())
        if moved.exists():
            with open_dict(cfg):
                cfg.ckpt_path = str(moved)


#: Rank variables of the launchers DDP runs under: Lightning's own (LOCAL_RANK, NODE_RANK), torchrun (RANK),
#: SLURM with several tasks (SLURM_PROCID).
RANK_VARIABLES = ("LOCAL_RANK", "NODE_RANK", "RANK", "SLURM_PROCID")


def is_ddp_worker() -> bool:
    """Whether this process is a DDP worker of rank > 0 (rank 0 writes the run directory)."""
    return any(int(os.environ.get(var, "0") or 0) > 0 for var in RANK_VARIABLES)


def main(cfg: DictConfig) -> dict:
    """Hydra entry: run, then write ``metrics.json`` whatever happened.

    One process at a time per run directory: two sweeps into the same place
    would interleave Lightning's CSV logs and overwrite each other's record.
    """
    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    if is_ddp_worker():
        # Lightning re-ran this command for DDP rank > 0: it trains and tests its shard; rank 0 owns the run's files
        # (and checked the same settings before it started the workers).
        fit_and_test(cfg, run_dir)
        return {}
    try:
        check_run_settings(cfg)  # before the record: a run that cannot start leaves nothing behind
        with hold_run_dir(run_dir):
            return _run(cfg, hc, run_dir)
    except TrajpredError as err:  # the settings and the lock raise this far; the run's own errors are recorded in _run
        print(f"error: {err}", file=sys.stderr)
        if hc.mode != RunMode.MULTIRUN:
            sys.exit(2)
        return {"status": "failed", "error": str(err)}


def _run(cfg: DictConfig, hc, run_dir: Path) -> dict:
    # Hydra composes every group; a model that never builds a part (a baseline's encoder) does not list it.
    choices = {k: v for k, v in hc.runtime.choices.items()
               if not k.startswith("hydra") and (k not in PART_GROUPS or k in cfg.model)}
    previous = RunRecord.read(run_dir)
    if previous.ok:
        if cfg.get("skip_if_done"):
            changed = changed_settings(cfg, run_dir)
            if not changed:
                print(f"finished earlier, skipped: {run_dir}")
                return previous.to_json()
            more = f" (+{len(changed) - 3} more)" if len(changed) > 3 else ""
            print(f"finished earlier with other settings, training again: {run_dir} ({'; '.join(changed[:3])}{more})")
        # Hydra wrote this job's .hydra/ and log before the task started; everything else is the earlier run's.
        aside = set_aside(run_dir, leave=(RUN_LOCK, ".hydra", f"{hc.job.name}.log"))
        if aside is not None:
            print(f"the earlier finished record moved to {aside}")
            moved_checkpoint(cfg, run_dir, aside)
    record = RunRecord(
        table=cfg.get("table"), row=cfg.get("row"), label=cfg.get("label") or choices.get("model"),
        model=choices.get("model"), choices=choices, seed=int(cfg.seed), scored=cfg.system.get("scored", "all"),
        git_commit=git_commit(), pid=os.getpid(), host=socket.gethostname(),
    )
    record.write(run_dir)
    dataset = str(cfg.data.name)
    try:
        write_text_atomic(run_dir / CONFIG_FILE, OmegaConf.to_yaml(cfg, resolve=True))
        results, best_val = fit_and_test(cfg, run_dir)
        record.status, record.metrics, record.best_val_ADE = "ok", {dataset: results}, best_val
        print(format_metrics(dataset, str(record.label), results))
    except Exception as err:  # a failed sweep job must still leave its record (written in finally, exits too)
        user = user_error(err)
        record.status = "failed"
        if user is not None:
            record.error = str(user)
            print(f"error: {user}", file=sys.stderr)
            if hc.mode != RunMode.MULTIRUN:
                sys.exit(2)
            return record.to_json()
        record.error = f"{type(err).__name__}: {err}".splitlines()[0]
        if hc.mode != RunMode.MULTIRUN:
            raise
        traceback.print_exc()
    finally:
        record.write(run_dir)
    return record.to_json()
