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
from trajpred.data.sample import make_sample

CONF = Path(__file__).resolve().parents[2] / "conf"
GROUPS = ("data", "model", "encoder", "decoder", "dynamics", "trainer", "logger", "experiment", "preset",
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
    from torch_geometric.data import Batch

    g = torch.Generator().manual_seed(0)
    samples = []
    for n in (3, 2):
        mask = torch.ones(n, obs_len, dtype=torch.bool)
        mask[1:, 0] = False
        samples.append(make_sample(
            x=torch.randn(n, obs_len, 9, generator=g) * mask[..., None], obs_mask=mask,
            y=torch.randn(n, pred_len, 6, generator=g), fut_mask=torch.ones(n, pred_len, dtype=torch.bool),
            static=torch.rand(n, 8, generator=g), origin=torch.zeros(2), flip=torch.ones(2),
            meta=torch.zeros(3, dtype=torch.long)))
    return Batch.from_data_list(samples)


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


@pytest.mark.parametrize("group", ("trainer", "logger", "preset"))
def test_runtime_options_instantiate(group, tmp_path):
    for option in options(group):
        cfg = compose_with(tmp_path, f"{group}={option}", "model=cv")
        if group == "trainer" and option == "gpu" and not torch.cuda.is_available():
            assert cfg.trainer.accelerator == "gpu"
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
    assert "system.lr" in params and len(params) >= 3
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
