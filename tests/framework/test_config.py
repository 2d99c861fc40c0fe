"""Every option of every config group composes and instantiates."""
from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import open_dict

import trajpred.config  # noqa: F401
from trajpred.contract import Prediction, TrajectoryModel
from trajpred.data.synthetic import synthetic_scene

CONF = Path(__file__).resolve().parents[2] / "conf"
GROUPS = ("data", "model", "encoder", "decoder", "dynamics", "trainer", "logger", "optimizer", "scheduler", "averaging",
          "experiment", "preset",
          "hparams_search", "hydra/launcher", "hydra/sweeper")


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def compose_with(tmp_path: Path, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"hydra.runtime.output_dir={tmp_path}"], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    return cfg


def tiny_batch(obs_len: int, pred_len: int):
    """Two scenes, of 3 and 2 agents; every agent after the first enters one step late."""
    from torch_geometric.data import Batch

    g = torch.Generator().manual_seed(0)
    return Batch.from_data_list([synthetic_scene(nodes=n, obs_len=obs_len, pred_len=pred_len, dt=0.2, generator=g,
                                                 late={i: 1 for i in range(1, n)}) for n in (3, 2)])


def test_every_group_has_options():
    for group in GROUPS:
        assert options(group), f"conf/{group}/ has no options"


@pytest.mark.parametrize("option", options("data"))
def test_data_options_instantiate(option, tmp_path):
    cfg = compose_with(tmp_path, f"data={option}", f"data.raw_dir={tmp_path}", "model=cv")
    dm = instantiate(cfg.data)
    if option == "eth_ucy":  # Social GAN's protocol, one held-out scene per dataset name
        assert dm.name == "eth_ucy_eth" and dm.scene == "eth"
        assert (dm.protocol.obs_len, dm.protocol.pred_len, dm.protocol.windows) == (8, 12, "scene")
        return
    assert dm.name == option and dm.protocol.obs_len in (10, 15) and dm.protocol.pred_len == 25


@pytest.mark.parametrize("option", options("model"))
def test_model_options_instantiate_and_predict(option, tmp_path):
    cfg = compose_with(tmp_path, f"model={option}", "data=sim_round")
    model = instantiate(cfg.model)
    batch = tiny_batch(15, 25)
    pred = model(batch)
    assert isinstance(model, TrajectoryModel) and isinstance(pred, Prediction)
    assert pred.mean.shape == (5, 25, 2)
    assert torch.isfinite(pred.mean).all()


@pytest.mark.parametrize("group", ("encoder", "decoder", "dynamics"))
def test_proposed_parts_instantiate(group, tmp_path):
    for option in options(group):
        cfg = compose_with(tmp_path, "model=proposed", f"{group}={option}", "data=sim_highway")
        pred = instantiate(cfg.model)(tiny_batch(10, 25))
        assert pred.mean.shape == (5, 25, 2) and pred.cov.shape == (5, 25, 2, 2)


@pytest.mark.parametrize("group", ("trainer", "logger", "preset", "averaging"))
def test_runtime_options_instantiate(group, tmp_path):
    for option in options(group):
        cfg = compose_with(tmp_path, f"{group}={option}", "model=cv")
        if group == "trainer" and option == "gpu" and not torch.cuda.is_available():
            assert cfg.trainer.accelerator == "gpu"
            continue
        if group == "averaging" and option == "none":
            assert cfg.averaging is None  # the option that builds nothing
            continue
        obj = instantiate(cfg[group] if group != "preset" else cfg.trainer, **({"accelerator": "cpu"} if group == "preset" else {}))
        assert obj is not None


@pytest.mark.parametrize("option", options("experiment"))
def test_experiment_options_compose_with_registry_labels(option, tmp_path):
    cfg = compose_with(tmp_path, f"experiment={option}")
    assert cfg.table in ("table1", "table2", "study") and cfg.row and cfg.label
    instantiate(cfg.model)


@pytest.mark.parametrize("option", options("hparams_search"))
def test_every_search_space_names_keys_of_its_model(option, tmp_path):
    """Each <model>_optuna file selects its model, the Optuna sweeper, and only keys that exist."""
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper")
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"hparams_search={option}"], return_hydra_config=True)
    model = option.removesuffix("_optuna")
    assert cfg.hydra.runtime.choices["model"] == model and cfg.hydra.mode.name == "MULTIRUN"
    assert cfg.hydra.sweeper._target_.endswith("OptunaSweeper") and cfg.hydra.sweeper.direction == "minimize"
    params = dict(cfg.hydra.sweeper.params)
    assert "system.optimizer.lr" in params and len(params) >= 3
    for key in params:
        node = cfg
        for part in key.split("."):
            assert part in node, f"{option}: {key} is not a config key"
            node = node[part]
    instantiate(cfg.model)


def test_slurm_launcher_composes_onto_submitit(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu"],
                      return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("submitit_launcher.SlurmLauncher")
    assert launcher.partition == "gpu" and launcher.gpus_per_node == 1 and launcher.timeout_min == 240


@pytest.mark.parametrize("group", ("optimizer", "scheduler"))
def test_optimizer_and_scheduler_options_build_what_the_system_steps(group, tmp_path):
    from trajpred.lit.system import PredictionSystem

    for option in options(group):
        cfg = compose_with(tmp_path, f"{group}={option}", "model=seq2seq", "preset=sweep")
        model = instantiate(cfg.model)
        system = instantiate(cfg.system, model=model)
        assert isinstance(system, PredictionSystem)
        conf = system.configure_optimizers()
        optimizer, scheduler = conf["optimizer"], conf["lr_scheduler"]["scheduler"]
        assert type(optimizer).__name__ == cfg.system.optimizer._target_.rsplit(".", 1)[1]
        assert type(scheduler).__name__ == cfg.system.scheduler._target_.rsplit(".", 1)[1]
        assert optimizer.param_groups[0]["lr"] == 2e-3  # the sweep preset's, whatever the option
        first = [p for p in model.parameters()][0]
        assert optimizer.param_groups[0]["params"][0] is first


def test_presets_set_the_schedule_and_an_experiment_overrides_its_preset(tmp_path):
    def lr_after(cfg, epochs: int) -> float:
        scheduler = instantiate(cfg.system.scheduler)(torch.optim.SGD([torch.zeros(1, requires_grad=True)], lr=1.0))
        for _ in range(epochs):
            scheduler.step()
        return scheduler.get_last_lr()[0]

    sweep = compose_with(tmp_path, "preset=sweep", "model=seq2seq")
    assert sweep.system.optimizer.lr == 2e-3 and lr_after(sweep, 2) == pytest.approx(0.81)
    paper = compose_with(tmp_path, "preset=paper", "model=seq2seq")
    assert paper.system.optimizer.lr == 1e-4 and lr_after(paper, 5) == 1.0
    for preset in ("quick", "sweep", "paper"):
        mmt = compose_with(tmp_path, f"preset={preset}", "experiment=t1_mmtransformer")
        assert mmt.system.optimizer.lr == 5e-4, preset
    cosine = compose_with(tmp_path, "scheduler=cosine", "preset=sweep", "model=seq2seq")  # the command line wins
    assert cosine.system.scheduler.T_max == 4 == cosine.trainer.max_epochs
    assert lr_after(cosine, 2) == pytest.approx(0.5) and lr_after(cosine, 4) == pytest.approx(0.0, abs=1e-12)
