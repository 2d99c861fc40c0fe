"""The Lightning system: scored agents, the non-finite-loss stop, and resume from a checkpoint."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import lightning as L
import pytest
import torch
from torch import nn
from torch_geometric.data import Batch
from torch_geometric.loader import DataLoader

from support.synthetic import write_round_recording
from trajpred.data.sample import make_sample
from trajpred.errors import ConfigError, TrajpredError
from trajpred.lit.system import PredictionSystem
from trajpred.contract import Prediction

REPO = Path(__file__).resolve().parents[2]


def samples(n: int = 4, pred_len: int = 3):
    out = []
    for i in range(n):
        x = torch.zeros(2, 2, 9)
        x[:, :, 2] = 1.0
        y = torch.zeros(2, pred_len, 6)
        y[0, :, 0] = torch.arange(1, pred_len + 1) * 1.0  # target moves 1 m per step
        y[1, :, 0] = 10.0  # the neighbour is far from where a zero predictor puts it
        out.append(make_sample(x=x, obs_mask=torch.ones(2, 2, dtype=torch.bool), y=y,
                               fut_mask=torch.ones(2, pred_len, dtype=torch.bool), static=torch.zeros(2, 8),
                               origin=torch.zeros(2), flip=torch.ones(2), meta=torch.tensor([0, i, 0])))
    return out


class Zero(nn.Module):
    def __init__(self, value: float = 0.0) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.tensor(value))

    def forward(self, batch) -> Prediction:
        mean = torch.zeros(batch.num_nodes, 3, 2) * self.w
        return Prediction(mean=mean)



class Sampler(nn.Module):
    """Two fixed samples per agent (x = 0 and x = 2 at every step); mean and a deliberately wrong cov."""

    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.tensor(1.0))

    def forward(self, batch) -> Prediction:
        draws = torch.zeros(batch.num_nodes, 2, 3, 2)
        draws[:, 1, :, 0] = 2.0
        cov = torch.eye(2).expand(batch.num_nodes, 3, 2, 2) * 1e6
        return Prediction(mean=draws.mean(1) * self.w, cov=cov, samples=draws)

def trainer() -> L.Trainer:
    return L.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                     enable_model_summary=False, accelerator="cpu")


@pytest.mark.parametrize("scored, ade", [("target", 2.0), ("all", 6.0)])
def test_scored_agents_setting(scored, ade):
    # Zero predictor: target errors 1, 2, 3 -> ADE 2; neighbour errors 10 -> all-agents ADE (2 + 10) / 2 = 6.
    system = PredictionSystem(model=Zero(1.0), scored=scored)
    trainer().test(system, dataloaders=DataLoader(samples(), batch_size=2), verbose=False)
    assert system.test_results["ADE"] == pytest.approx(ade)
    assert system.test_results["ANLL"] is None  # no covariance -> no NLL, not a crash


def test_non_finite_loss_stops_with_step_and_batch():
    system = PredictionSystem(model=Zero(float("nan")))
    with pytest.raises(TrajpredError, match=r"non-finite train loss .* global step 0, epoch 0, batch of 2 samples"):
        trainer().fit(system, train_dataloaders=DataLoader(samples(), batch_size=2))


def test_bad_settings_are_named():
    with pytest.raises(ConfigError, match="system.scored='some'"):
        PredictionSystem(model=Zero(), scored="some")
    with pytest.raises(ConfigError, match="system.warmup_loss"):
        PredictionSystem(model=Zero(), warmup_loss="l7")
    with pytest.raises(ConfigError, match=r"system.mode_point_weight=-1.0: expected a weight >= 0"):
        PredictionSystem(model=Zero(), mode_point_weight=-1.0)
    with pytest.raises(ConfigError, match="nll_trains_mean=false needs"):
        PredictionSystem(model=Zero(), nll_trains_mean=False)
    PredictionSystem(model=Zero(), nll_trains_mean=False, mode_point_weight=1.0)  # a mixture's means: the WTA
    for beta in (-0.1, 1.5):
        with pytest.raises(ConfigError, match=rf"system.nll_beta={beta}: expected a β in \[0, 1\]"):
            PredictionSystem(model=Zero(), nll_beta=beta)


def test_resume_from_checkpoint(tmp_path):
    raw = write_round_recording(tmp_path / "raw", name="00", seed=0)
    common = [sys.executable, str(REPO / "run.py"), "data=round", f"data.raw_dir={raw}", "data.recordings=null",
              "data.stride=25", "preset=tiny", f"cache_dir={tmp_path / 'cache'}", "encoder.hidden=16",
              "data.preprocess_workers=1", "data.split_blocks=3", "trainer.limit_train_batches=2",
              "trainer.limit_val_batches=1", "trainer.limit_test_batches=1"]
    first = subprocess.run([*common, f"hydra.run.dir={tmp_path / 'a'}"], capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr[-3000:]
    ckpt = tmp_path / "a" / "checkpoints" / "last.ckpt"
    assert ckpt.exists()
    second = subprocess.run([*common, f"hydra.run.dir={tmp_path / 'b'}", f"ckpt_path={ckpt}", "trainer.max_epochs=2"],
                            capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr[-3000:]
    assert "Restoring states from the checkpoint" in second.stderr + second.stdout
    state = torch.load(tmp_path / "b" / "checkpoints" / "last.ckpt", weights_only=False)
    assert state["epoch"] == 1  # continued with the second epoch, not from scratch
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["status"] == "ok"


class Wide(Zero):
    """Zero with one more parameter: another configuration's weights."""

    def __init__(self) -> None:
        super().__init__(1.0)
        self.v = nn.Parameter(torch.ones(3))


def test_resume_checkpoint_is_checked_before_fit(tmp_path):
    from trajpred.train import resume_checkpoint

    system = PredictionSystem(model=Zero(1.0))
    fit = L.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                    enable_model_summary=False, accelerator="cpu", default_root_dir=str(tmp_path))
    fit.fit(system, train_dataloaders=DataLoader(samples(), batch_size=2))
    good = tmp_path / "last.ckpt"
    fit.save_checkpoint(good)
    assert resume_checkpoint(None, system) is None
    assert resume_checkpoint(str(good), system) == str(good)
    with pytest.raises(ConfigError, match=r"ckpt_path=.*nope.ckpt: no such file"):
        resume_checkpoint(str(tmp_path / "nope.ckpt"), system)
    text = tmp_path / "notes.txt"
    text.write_text("not a checkpoint")
    with pytest.raises(ConfigError, match=r"ckpt_path=.*notes.txt: .*cannot read the checkpoint"):
        resume_checkpoint(str(text), system)
    weights_only = tmp_path / "weights.ckpt"
    fit.save_checkpoint(weights_only, weights_only=True)
    with pytest.raises(ConfigError, match="not a Lightning training checkpoint"):
        resume_checkpoint(str(weights_only), system)
    with pytest.raises(ConfigError, match=r"not this configuration's \(1 differ; first model.v: checkpoint missing"):
        resume_checkpoint(str(good), PredictionSystem(model=Wide()))
    # a pickle that would run code on load is refused, and nothing runs
    evil = tmp_path / "evil.ckpt"
    marker = tmp_path / "ran"
    torch.save({"state_dict": {}, "optimizer_states": [], "x": Boom(str(marker))}, evil)
    with pytest.raises(ConfigError, match="cannot read the checkpoint"):
        resume_checkpoint(str(evil), system)
    assert not marker.exists()


class Boom:
    """Unpickling it would create a file (what a malicious checkpoint could do)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def test_samples_are_scored_by_their_kernel_density_not_by_cov():
    from trajpred.distributions import kde_nll_2d

    system = PredictionSystem(model=Sampler(), scored="target")
    trainer().test(system, dataloaders=DataLoader(samples(), batch_size=2), verbose=False)
    draws = torch.zeros(1, 2, 3, 2)
    draws[:, 1, :, 0] = 2.0
    gt = torch.zeros(1, 3, 2)
    gt[0, :, 0] = torch.arange(1, 4) * 1.0  # the target's future
    expect = kde_nll_2d(draws, gt)[0]
    assert system.test_results["ANLL"] == pytest.approx(expect.mean().item(), rel=1e-6)
    assert system.test_results["FNLL"] == pytest.approx(expect[-1].item(), rel=1e-6)
    assert system.test_results["ADE"] == pytest.approx((0.0 + 1.0 + 2.0) / 3)


class TwoModes(nn.Module):
    """Mode 0 (prob 0.7) at rest, mode 1 on the target's path; unit covariances."""

    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.tensor(1.0))

    def forward(self, batch) -> Prediction:
        modes = torch.zeros(batch.num_nodes, 2, 3, 2)
        modes[:, 1, :, 0] = torch.arange(1, 4) * 1.0
        cov = torch.eye(2).expand(batch.num_nodes, 2, 3, 2, 2)
        prob = torch.tensor([0.7, 0.3]).expand(batch.num_nodes, 2)
        return Prediction.from_modes(modes * self.w, prob, cov)


def test_a_mixture_is_scored_by_its_density_and_its_most_probable_mode():
    from trajpred.distributions import mixture_nll_2d

    system = PredictionSystem(model=TwoModes(), scored="target")
    trainer().test(system, dataloaders=DataLoader(samples(), batch_size=2), verbose=False)
    pred = TwoModes()(Batch.from_data_list(samples(1)))
    gt = torch.zeros(1, 3, 2)
    gt[0, :, 0] = torch.arange(1, 4) * 1.0
    expect = mixture_nll_2d(pred.mode_mean[:1], pred.mode_cov[:1], pred.mode_prob[:1], gt)[0]
    assert system.test_results["ANLL"] == pytest.approx(expect.mean().item(), rel=1e-6)
    assert system.test_results["FNLL"] == pytest.approx(expect[-1].item(), rel=1e-6)
    assert system.test_results["ADE"] == pytest.approx(2.0)  # the most probable mode (at rest)


def test_differing_weights_names_absent_keys_before_shapes():
    from trajpred.runs.load import MISSING, NOT_IN_MODEL, differing_weights

    ours = {"a": torch.zeros(2, 3), "b": torch.zeros(4), "c": torch.zeros(1)}
    assert differing_weights(ours, {k: v.clone() for k, v in ours.items()}) == []
    # a shape difference alone
    assert differing_weights(ours, {**ours, "b": torch.zeros(5)}) == [("b", (5,), (4,))]
    # names either side lacks come first (sorted), and hide shape differences
    theirs = {"a": torch.zeros(9), "b": torch.zeros(4), "z": torch.zeros(2)}
    assert differing_weights(ours, theirs) == [("c", MISSING, (1,)), ("z", (2,), NOT_IN_MODEL)]
