"""Reopen a finished run directory: config, data and trained weights.

A run directory (see :mod:`trajpred.train`) holds ``config.yaml`` (the resolved
config) and ``checkpoints/``. :func:`load_run` rebuilds the datamodule, the
model and the :class:`~trajpred.lit.system.PredictionSystem` from the config
with ``hydra.utils.instantiate`` and loads the weights of the best checkpoint
(``best-*.ckpt``; else ``last.ckpt``, the one checkpoint of a fitted CV/CA).

Only the splits asked for are loaded (default: test), so inspecting a run on a
large dataset does not read the training shards. If the preprocessed cache is
already there with the run's protocol, the raw recordings are not needed.

Used by ``python -m trajpred.runs.export`` and ``python -m trajpred.runs.plot``.
"""
from __future__ import annotations

import inspect

import json
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import NamedTuple, TypeVar

import torch
from torch import Tensor
from hydra.utils import get_object, instantiate
from omegaconf import DictConfig, OmegaConf
from torch_geometric.data import Batch, Data

from trajpred import REPO_ROOT
import trajpred.config  # noqa: F401  (registers the ${tp.*} resolvers, should a config still use them)
from trajpred.errors import TrajpredError
from trajpred.contract import Prediction
from trajpred.run_settings import upgrade_system
from trajpred.runs.record import RunRecord

T = TypeVar("T")



class LoadedRun(NamedTuple):
    """``cfg, datamodule, system = load_run(run_dir)``."""

    cfg: DictConfig
    datamodule: object
    system: object


def read_config(run_dir: str | Path) -> DictConfig:
    """The resolved ``config.yaml`` of a run; :class:`TrajpredError` if ``run_dir`` is not a run."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise TrajpredError(f"{run_dir}: no such directory (expected a run directory written by run.py)")
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise TrajpredError(f"{run_dir}: not a run directory (no config.yaml; expected the output dir of run.py)")
    try:
        cfg = OmegaConf.load(path)
    except Exception as err:  # yaml errors come in many types
        msg = f"{path}: cannot read the run config ({type(err).__name__}: {err})"
        raise TrajpredError(msg.splitlines()[0]) from err
    if not isinstance(cfg, DictConfig) or "model" not in cfg or "data" not in cfg or "system" not in cfg:
        raise TrajpredError(f"{path}: not a run config (expected the keys data, model and system)")
    check_targets(OmegaConf.to_container(cfg, resolve=False), path=path)
    return cfg


#: Classes outside ``trajpred`` and ``torch.optim`` that a run config may name as ``_target_``.
ALLOWED_TARGETS = frozenset({
    "lightning.pytorch.Trainer",
    "lightning.pytorch.loggers.CSVLogger",
    "lightning.pytorch.loggers.TensorBoardLogger",
})


#: Hydra's instantiate keys besides ``_target_`` (none of them names code to run).
_HYDRA_KEYS = frozenset({"_args_", "_partial_", "_convert_", "_recursive_"})


def check_targets(node, *, path: Path, key: str = "") -> None:
    """Refuse a config whose ``_target_`` is not a class of ``trajpred`` (or :data:`ALLOWED_TARGETS`).

    A run directory is a file on disk: a ``_target_`` such as ``torch.load``
    in it would run code when the run is rebuilt. The name is resolved
    without calling it, and must be a class defined in a ``trajpred`` module
    (``trajpred.x.torch.load`` reaches a function through an attribute, and is
    refused), a ``torch.optim`` optimiser or learning-rate scheduler class
    (the optimizer/scheduler groups), or one of the few Lightning classes the
    configs use.
    """
    if isinstance(node, dict):
        for k, v in node.items():
            where = f"{key}.{k}" if key else str(k)
            if k == "_target_":
                _check_target(v, path=path, key=where)
            elif str(k).startswith("_") and k not in _HYDRA_KEYS:
                raise TrajpredError(f"{path}: key {where} is not allowed in a run config")
            else:
                check_targets(v, path=path, key=where)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            check_targets(v, path=path, key=f"{key}[{i}]")


def _check_target(target, *, path: Path, key: str) -> None:
    name = str(target)
    if name in ALLOWED_TARGETS:
        return
    refused = TrajpredError(f"{path}: {key}={name!r} is not a trajpred class; a run config may only build "
                            "trajpred classes, torch optimisers and schedulers, and Lightning's Trainer and loggers")
    package = name.split(".", 1)[0]
    if not (name.startswith("trajpred.") or name.startswith("torch.optim.")):
        raise refused
    try:
        obj = get_object(name)
    except Exception:
        raise refused from None
    if not (inspect.isclass(obj) and obj.__module__.startswith(package + ".") and obj.__qualname__ == name.rsplit(".", 1)[1]):
        raise refused
    if package == "torch" and not issubclass(obj, (torch.optim.Optimizer, torch.optim.lr_scheduler.LRScheduler)):
        raise refused


def find_checkpoint(run_dir: str | Path) -> Path:
    """The weights to load: the best Lightning checkpoint, else ``last.ckpt`` (a fitted CV/CA's only one).

    With several ``best-*.ckpt`` (a resumed run), the one ``last.ckpt`` names as
    best wins, else the newest.
    """
    ckpt_dir = Path(run_dir) / "checkpoints"
    best = sorted(ckpt_dir.glob("best-*.ckpt")) if ckpt_dir.is_dir() else []
    if len(best) == 1:
        return best[0]
    if best:
        named = _best_named_in_last(ckpt_dir)
        if named is not None and named in best:
            return named
        return max(best, key=lambda p: p.stat().st_mtime)
    if (ckpt_dir / "last.ckpt").is_file():
        return ckpt_dir / "last.ckpt"
    raise TrajpredError(f"{run_dir}: run has no checkpoint (expected checkpoints/best-*.ckpt or last.ckpt; "
                        "did the run finish?)")


def _best_named_in_last(ckpt_dir: Path) -> Path | None:
    try:
        state = torch.load(ckpt_dir / "last.ckpt", map_location="cpu", weights_only=True)
    except Exception:
        return None
    for key, value in (state.get("callbacks") or {}).items():
        if key.startswith("ModelCheckpoint") and isinstance(value, dict) and value.get("best_model_path"):
            return ckpt_dir / Path(value["best_model_path"]).name
    return None


def _resolve_path(value: str | None, run_dir: Path) -> str | None:
    """A relative path of the config was relative to the working directory of the run,
    which is not recorded: try the current directory, then the repository root."""
    if value is None:
        return None
    p = Path(os.path.expanduser(str(value)))
    if p.is_absolute():
        return str(p)
    for base in (Path.cwd(), REPO_ROOT, run_dir):
        if (base / p).exists():
            return str((base / p).resolve())
    return str(p)


def _instantiate(config, **kwargs):
    """``hydra.utils.instantiate``, with the user-facing error unwrapped from Hydra's wrapper."""
    from trajpred.errors import user_error

    try:
        return instantiate(config, **kwargs)
    except Exception as err:
        user = user_error(err)
        if user is not None and user is not err:
            raise user from err
        raise


#: :func:`differing_weights`' placeholders for a name one side lacks.
MISSING, NOT_IN_MODEL = "missing", "not in this model"


def differing_weights(ours: dict[str, Tensor], theirs: dict[str, Tensor]) -> list[tuple[str, object, object]]:
    """Where a checkpoint's ``state_dict`` (``theirs``) does not fit a model's (``ours``), as
    ``(key, checkpoint shape or MISSING, model shape or NOT_IN_MODEL)``: the names either side lacks
    (sorted), else the keys whose shapes differ (in the model's order); empty when it fits."""
    keys = sorted(set(ours) ^ set(theirs)) or [k for k in ours if tuple(ours[k].shape) != tuple(theirs[k].shape)]
    return [(k, tuple(theirs[k].shape) if k in theirs else MISSING, tuple(ours[k].shape) if k in ours else NOT_IN_MODEL)
            for k in keys]


def load_checkpoint_state(path: Path) -> dict:
    """A checkpoint's dict, read without running code from the file (``weights_only``); TrajpredError if not."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        msg = f"{path}: cannot read the checkpoint ({type(err).__name__}: {err})"
        raise TrajpredError(msg.splitlines()[0]) from err
    if not isinstance(state, dict):
        raise TrajpredError(f"{path}: not a checkpoint (expected a dict of tensors)")
    return state


def load_run(run_dir: str | Path, *, splits: Sequence[str] = ("test",), cache_dir: str | None = None,
             checkpoint: str | Path | None = None) -> LoadedRun:
    """Rebuild a finished run.

    Args:
        run_dir: the run directory (Hydra output dir of ``run.py``).
        splits: dataset splits to load into ``datamodule.datasets``.
        cache_dir: override of the run's ``data.cache_dir`` (e.g. the cache moved).
        checkpoint: weights file to load instead of :func:`find_checkpoint`'s.

    Returns:
        ``(cfg, datamodule, system)``; the system is in eval mode on the CPU.

    Raises:
        TrajpredError: not a run directory, no checkpoint, weights that do not
            fit the model, or data that cannot be found.
    """
    from trajpred.data.dataset import ShardDataset
    from trajpred.data.shards import read_manifest

    run_dir = Path(run_dir)
    cfg = read_config(run_dir)
    ckpt = Path(checkpoint) if checkpoint is not None else find_checkpoint(run_dir)

    data_cfg = OmegaConf.to_container(cfg.data, resolve=True)
    data_cfg["cache_dir"] = cache_dir if cache_dir is not None else _resolve_path(data_cfg.get("cache_dir"), run_dir)
    if data_cfg.get("raw_dir") is not None:
        data_cfg["raw_dir"] = _resolve_path(data_cfg["raw_dir"], run_dir)
    data_cfg["num_workers"] = 0
    datamodule = _instantiate(data_cfg)
    manifest = read_manifest(datamodule.processed_dir)
    # Reuse the cache when it was built with this protocol (no raw data needed); else (re)build it.
    if manifest is None or manifest.get("protocol") != json.loads(json.dumps(datamodule.protocol.to_dict())) or (
            datamodule.recordings is not None and manifest.get("recordings") != datamodule.recordings):
        datamodule.prepare_data()
    for split in splits:
        datamodule.datasets[split] = ShardDataset(datamodule.processed_dir, split)

    # a run from before the optimizer/scheduler groups names its learning rate the old way
    system_cfg = OmegaConf.create(upgrade_system(OmegaConf.to_container(cfg.system, resolve=True)))
    system = _instantiate(system_cfg, model=_instantiate(cfg.model))
    state = load_checkpoint_state(ckpt)
    if not isinstance(state.get("state_dict"), dict):
        raise TrajpredError(f"{ckpt}: not a Lightning checkpoint (no state_dict)")
    differ = differing_weights(system.state_dict(), state["state_dict"])
    if differ:
        missing = [k for k, got, _ in differ if got == MISSING]
        unexpected = [k for k, _, want in differ if want == NOT_IN_MODEL]
        parts = [f"{label} {', '.join(keys[:3])}{' ...' if len(keys) > 3 else ''}"
                 for label, keys in (("missing", missing), ("unexpected", unexpected)) if keys]
        key, got, want = differ[0]
        detail = "; ".join(parts) or f"size mismatch for {key}: checkpoint {got}, this model {want}"
        raise TrajpredError(f"{ckpt}: weights do not fit the model built from {run_dir / 'config.yaml'} ({detail}); "
                            "has the model code changed since the run?")
    system.load_state_dict(state["state_dict"])
    system.eval()
    return LoadedRun(cfg, datamodule, system)


def per_run(run_dirs: Sequence[str], compute: Callable[[str], T]) -> tuple[dict[str, T], int]:
    """``compute(run_dir)`` for each run directory of a command line; a run that raises
    :class:`TrajpredError` gets its one line on stderr (``error: ...``) and is left out.

    Returns:
        ``({run_dir: result}, number of runs that failed)``, in the order given.
    """
    results, failed = {}, 0
    for run_dir in run_dirs:
        try:
            results[run_dir] = compute(run_dir)
        except TrajpredError as err:
            print(f"error: {err}", file=sys.stderr)
            failed += 1
    return results, failed


# --- helpers shared by export and plot ---------------------------------------------------------------------------


def first_scenes(datamodule, n: int, split: str = "test") -> list[tuple[int, Data]]:
    """The first ``n`` samples (scenes) of ``split`` as ``(index, Data)``."""
    if n < 1:
        raise TrajpredError(f"--scenes={n}: expected a positive number of scenes")
    ds = datamodule.datasets[split]
    return [(i, ds[i]) for i in range(min(n, len(ds)))]


def split_batches(datamodule, split: str = "test", batch_size: int = 256) -> Iterator[Batch]:
    """The samples of ``split`` in order, as PyG batches of at most ``batch_size`` samples."""
    ds = datamodule.datasets[split]
    for lo in range(0, len(ds), batch_size):
        yield Batch.from_data_list([ds[i] for i in range(lo, min(lo + batch_size, len(ds)))])


@torch.no_grad()
def predict_scenes(system, samples: Sequence[Data]) -> list[Prediction]:
    """The model's predictions for several scenes (one batched forward), split per scene,
    detached, on the CPU. Node-indexed tensors (first dim = number of nodes) are sliced
    per scene; any other extras are passed to every scene whole."""
    if not samples:
        return []
    batch = Batch.from_data_list(list(samples))
    pred = system(batch)
    n, ptr = int(batch.num_nodes), batch.ptr.tolist()

    def part(t: Tensor | None, lo: int, hi: int) -> Tensor | None:
        if t is None:
            return None
        t = t.detach().cpu()
        return t[lo:hi].clone() if t.ndim and t.shape[0] == n else t

    out = []
    for lo, hi in zip(ptr[:-1], ptr[1:]):
        extras = {k: part(v, lo, hi) for k, v in (pred.extras or {}).items() if isinstance(v, Tensor)}
        out.append(Prediction(mean=part(pred.mean, lo, hi), cov=part(pred.cov, lo, hi),
                              mode_mean=part(pred.mode_mean, lo, hi), mode_cov=part(pred.mode_cov, lo, hi),
                              mode_prob=part(pred.mode_prob, lo, hi), extras=extras or None))
    return out


def controls_and_states(pred: Prediction) -> tuple[Tensor | None, Tensor | None]:
    """The inferred controls [A, T, d_u] and states [A, T, 4] of a prediction's extras, or ``(None, None)``;
    a multi-modal model's per-mode extras ([A, K, T, ...], MTP-GO's) at each agent's most probable mode."""
    extras = pred.extras or {}
    u, state = extras.get("u"), extras.get("state")
    if u is None or state is None:
        return None, None
    if u.ndim == 4 and pred.mode_prob is not None:
        return pred.most_probable(u), pred.most_probable(state)
    return u, state


def predict_scene(system, sample: Data) -> Prediction:
    """The model's prediction for one scene (all its agents), detached, on the CPU."""
    return predict_scenes(system, [sample])[0]


def scene_meta(datamodule, sample: Data, index: int, split: str = "test") -> dict:
    """Where a scene comes from: recording (index and name), first observed frame, target track."""
    rec, frame, track = (int(v) for v in sample.meta.reshape(-1).tolist())
    names = datamodule.datasets[split].manifest.get("recordings") or []
    return {
        "split": split,
        "index": int(index),
        "recording_index": rec,
        "recording": names[rec] if 0 <= rec < len(names) else None,
        "first_frame": frame,
        "target_track": track,
        "num_agents": int(sample.num_nodes),
        "origin": [float(v) for v in sample.origin.reshape(-1)],
        "flip": [float(v) for v in sample.flip.reshape(-1)],
    }


def model_label(cfg: DictConfig, record: RunRecord) -> str:
    """A short model name: the run's registry label, else its model choice, else the class name."""
    label = record.label or record.model
    if label:
        return str(label)
    return str(cfg.model.get("_target_", "model")).rsplit(".", 1)[-1]
