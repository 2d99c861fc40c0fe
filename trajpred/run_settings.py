"""What a finished run was computed under, and whether a new request is the same run.

One check, used where a run is started (``train``: ``skip_if_done``) and where
a sweep decides what is left to run, so a restart never reuses a result
computed under other settings. Plain OmegaConf, no torch.
"""
from __future__ import annotations

from pathlib import Path

import yaml
from omegaconf import DictConfig, OmegaConf

from trajpred import REPO_ROOT
from trajpred.registry import PART_GROUPS
from trajpred.runs.record import CONFIG_FILE

#: The largest ``seed`` a run takes: numpy's seed range, which Lightning's ``seed_everything`` needs.
MAX_SEED = 2**32 - 1
#: Settings that say where or how visibly a run works, not what it computes: a finished run with
#: other values of these is still the same run. The dense attention switches choose between two
#: evaluations of the same function (tested equal to the edge list), as the CPU kernels do.
PLACE_SETTINGS = ("skip_if_done", "cache_dir", "ckpt_path", "data.cache_dir", "data.raw_dir", "data.num_workers",
                  "data.preprocess_workers", "trainer.enable_progress_bar", "logger",
                  "model.encoder.dense_attention", "model.decoder.dense_attention")
#: Top-level nodes that state nothing of their own: ``horizon`` is derived from ``data.*``, and the part
#: groups (``encoder``, ``decoder``, ``dynamics``) reach a run only through ``model.*`` (resolved there for
#: the proposed model; never built by a baseline, whose run they must not invalidate).
DERIVED_SETTINGS = ("horizon", *PART_GROUPS)
#: The value shown for a setting one side does not have.
ABSENT = "<absent>"
#: Settings added after runs were made, with the value that reproduces what those runs computed: a finished
#: run without the key is the same run as a request with this value (and only with it), so adding an option
#: does not retrain every finished run. A setting missing here counts as changed whenever it is absent.
BEFORE_IT_EXISTED: dict[str, object] = {
    # the raw weights (averaging=none); the default since 22 Dec 2026 is an EMA, a different run
    "averaging": None,
    "data.augment_rotation": False,
    # the rotation turned ETH/UCY's zero ctx1 as a polar angle, so it carried the angle (fixed 20 Dec 2026)
    "data.rotation_angle_input": True,
    "data.val_location": None,
    "model.agent_frame": False,
    "model.comoving": False,
    "model.context_dim": 0,
    "model.dynamics.damping_init": None,
    "model.dynamics.max_turn_rate": None,
    "model.encoder.neighbours": True,
    "model.encoder.read_heading": True,
    "model.infer_start_velocity": False,
    "model.read_heading": True,
    "system.nll_beta": 0.0,
    "system.nll_trains_mean": True,
    "system.warmup_trains_cov": False,
}
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: Settings that change how a run's checkpoint was chosen, not the model, with their defaults: reports
#: name the ones a run set, and say when one table mixes them (so does the weight averaging, averaging_of).
PROTOCOL_SETTINGS: dict[str, object] = {
    "data.val_location": None,
}
#: Settings removed after runs were made, with the value at which those runs computed what the code does now:
#: a finished run that has the key at this value is the same run as a request without it.
AFTER_IT_WAS_REMOVED: dict[str, object] = {
    "compile": False,  # a run.py option for one session (17 Dec 2026); eager is what every run computed
}


def _flat(node, prefix: str = "") -> dict[str, object]:
    if isinstance(node, dict):
        out: dict[str, object] = {}
        for key, value in node.items():
            out.update(_flat(value, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: node}


def _is_place(key: str) -> bool:
    return any(key == p or key.startswith(p + ".") for p in PLACE_SETTINGS)


def comparable(cfg: DictConfig) -> dict[str, object]:
    """The resolved settings of a run config, flattened, without the place settings.

    The logger is dropped before resolving: its save dir interpolates Hydra's
    runtime output dir, which a sweep composing a job's config does not have;
    so are the :data:`DERIVED_SETTINGS`.
    """
    node = {k: cfg[k] for k in cfg if k != "logger"}  # reading keys leaves cfg (and its struct flag) as it is
    resolved = OmegaConf.to_container(OmegaConf.create(node), resolve=True)
    resolved = {k: v for k, v in resolved.items() if k not in DERIVED_SETTINGS}
    return {k: v for k, v in _flat(resolved).items() if not _is_place(k)}


def upgrade_system(system: dict) -> dict:
    """An old run's ``system`` node with its ``lr``/``weight_decay``/``lr_decay`` as the optimizer and
    scheduler groups that compute the same (Adam; no decay = the constant scheduler, else exponential);
    a node that already has them, unchanged. Shapes: a plain (resolved) dict -> a new dict."""
    if "lr" not in system or "optimizer" in system:
        return system
    new = dict(system)
    new["optimizer"] = {"_target_": "torch.optim.Adam", "_partial_": True, "lr": new.pop("lr"),
                        "weight_decay": new.pop("weight_decay", 0.0)}
    gamma = new.pop("lr_decay", 1.0)
    if gamma == 1.0:
        new["scheduler"] = {"_target_": "torch.optim.lr_scheduler.ConstantLR", "_partial_": True,
                            "factor": 1.0, "total_iters": 0}
    else:
        new["scheduler"] = {"_target_": "torch.optim.lr_scheduler.ExponentialLR", "_partial_": True, "gamma": gamma}
    return new


def _upgrade_optimiser(old: dict[str, object]) -> None:
    """:func:`upgrade_system` on the flattened settings, in place."""
    if "system.lr" not in old or "system.optimizer._target_" in old:
        return
    names = ("lr", "weight_decay", "lr_decay")
    legacy = {name: old.pop(f"system.{name}") for name in names if f"system.{name}" in old}
    old.update(_flat(upgrade_system(legacy), "system."))


def changed_settings(cfg: DictConfig, run_dir: Path) -> list[str]:
    """Settings of ``cfg`` that differ from the finished run's ``config.yaml`` (``key: old -> new``).

    A setting the earlier run did not have counts as changed: a restartable
    sweep must not reuse a result computed under other settings (say, ETH/UCY
    before ``data.augment_rotation``), unless :data:`BEFORE_IT_EXISTED` says
    the requested value is what runs computed before the setting existed. A
    record without ``config.yaml`` has
    nothing to compare with and is reused.
    """
    stored = Path(run_dir) / CONFIG_FILE
    if not stored.exists():
        return []  # a record without its config (written by hand or by another tool): nothing to compare with
    try:
        old = comparable(OmegaConf.load(stored))
    except Exception:  # unreadable: the settings it ran under are unknown, so it is not the same run
        return ["config.yaml: unreadable"]
    new = comparable(cfg)
    _upgrade_optimiser(old)  # runs from before the optimizer/scheduler groups computed the same under new names
    for key, value in BEFORE_IT_EXISTED.items():
        if key in new and key not in old:
            old[key] = value
    for key, value in AFTER_IT_WAS_REMOVED.items():
        if key in old and key not in new and old[key] == value:
            del old[key]
    keys = sorted(k for k in set(old) | set(new) if old.get(k, ABSENT) != new.get(k, ABSENT))
    return [f"{k}: {old.get(k, ABSENT)} -> {new.get(k, ABSENT)}" for k in keys]


def protocol_of(config_file: Path) -> str:
    """The :data:`PROTOCOL_SETTINGS` a run's ``config.yaml`` sets away from their defaults (``key=value; ...``).

    ``""``: the defaults, which is also what a run without a readable config
    (one made before the file, or by another tool) is taken to have used.
    """
    try:
        # plain safe YAML (the file is resolved), C-parsed where PyYAML has it: OmegaConf.load costs ~35 ms a run
        flat = _flat(yaml.load(Path(config_file).read_text(encoding="utf-8"), Loader=_YAML_LOADER))
    except Exception:  # missing or unreadable: no evidence of a protocol other than the default
        return ""
    if not isinstance(flat, dict) or not flat or "" in flat:  # not a mapping: nothing it says is known
        return ""
    parts = [f"{key}={flat[key]}" for key, default in PROTOCOL_SETTINGS.items() if key in flat and flat[key] != default]
    averaging = averaging_of(flat)
    if averaging != DEFAULT_AVERAGING:
        parts.append(averaging)
    return "; ".join(parts)


#: What :func:`averaging_of` says of the default weight averaging, and that option's decay (read from its file).
DEFAULT_AVERAGING = "averaging=ema"
_DEFAULT_DECAY = yaml.safe_load((REPO_ROOT / "conf" / "averaging" / "ema.yaml").read_text(encoding="utf-8"))["decay"]


def averaging_of(flat: dict[str, object]) -> str:
    """Which weights a run validated, kept and tested, from its flattened config: ``averaging=none`` for the
    raw weights (a config without the group: ``averaging=none``, and every run before 22 Dec 2026), else
    ``averaging=ema`` with its decay where that is not the default's."""
    if flat.get("averaging._target_") is None:
        return "averaging=none"
    decay = flat.get("averaging.decay", _DEFAULT_DECAY)
    return DEFAULT_AVERAGING if decay == _DEFAULT_DECAY else f"{DEFAULT_AVERAGING}, decay {decay}"


def describe_protocols(protocols) -> str | None:
    """One line on the validation protocols of a group of runs (``None``: all the defaults).

    A table from one group is one protocol; a group that mixes them is said to,
    since its means would silently mix checkpoints chosen in different ways.
    """
    found = sorted(set(protocols))
    if found == [""] or not found:
        return None
    named = [p or "the default validation" for p in found]
    if len(found) == 1:
        return f"checkpoints chosen under {named[0]}"
    return (f"mixes validation protocols ({'; '.join(named)}): a row with runs under more than one "
            "is shown once for each, its label naming the protocol")
