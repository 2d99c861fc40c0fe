"""The ``averaging`` group: an EMA of the weights that validation, the kept checkpoint and the test all use."""
from __future__ import annotations

import json
import math

import lightning as L
import pytest
import torch
from omegaconf import OmegaConf
from torch.utils.data import DataLoader, TensorDataset

from trajpred.errors import ConfigError
from trajpred.lit.averaging import EMAWeights, check_averaging, weight_averaging

TARGET, LR, W0, STEPS = 3.0, 0.1, 0.5, 5


class OneWeight(L.LightningModule):
    """``loss = (w - 3)^2`` by plain SGD: every raw iterate is known by hand, ``w' = w - 0.2 (w - 3)``.

    ``seen`` records the weight validation and test saw.
    """

    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.tensor(W0, dtype=torch.float64))
        self.seen: dict[str, float] = {}

    def training_step(self, batch, batch_idx):
        return (self.w - TARGET) ** 2

    def validation_step(self, batch, batch_idx):
        self.seen["val"] = float(self.w)
        self.log("val/w", self.w.detach().float())

    def test_step(self, batch, batch_idx):
        self.seen["test"] = float(self.w)

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=LR)


def hand_ema(decay: float) -> tuple[list[float], float]:
    """The raw weight after each of the steps, and the average Lightning's AveragedModel keeps of them
    (its first update copies the weight, each later one is ``decay * avg + (1 - decay) * w``)."""
    raw, w = [], W0
    for _ in range(STEPS):
        w = w - LR * 2 * (w - TARGET)
        raw.append(w)
    avg = raw[0]
    for w in raw[1:]:
        avg = decay * avg + (1 - decay) * w
    return raw, avg


def loader():
    return DataLoader(TensorDataset(torch.zeros(STEPS, 1)), batch_size=1)


def fit(tmp_path, decay: float):
    model = OneWeight()
    ckpt = L.pytorch.callbacks.ModelCheckpoint(dirpath=tmp_path, monitor="val/w", mode="min", filename="best")
    trainer = L.Trainer(max_epochs=1, callbacks=[ckpt, EMAWeights(decay=decay, use_buffers=False)],
                        logger=False, enable_progress_bar=False, enable_model_summary=False, accelerator="cpu")
    trainer.fit(model, train_dataloaders=loader(), val_dataloaders=loader())
    return model, trainer, ckpt


def test_validation_checkpoint_and_test_all_see_the_hand_computed_average(tmp_path):
    raw, avg = hand_ema(0.5)
    model, trainer, ckpt = fit(tmp_path, 0.5)
    assert model.seen["val"] == pytest.approx(avg, abs=1e-12)
    assert not math.isclose(avg, raw[-1], abs_tol=1e-3)  # the average is not the last iterate
    state = torch.load(ckpt.best_model_path, weights_only=True)
    assert float(state["state_dict"]["w"]) == pytest.approx(avg, abs=1e-12)
    assert float(state["current_model_state"]["w"]) == pytest.approx(raw[-1], abs=1e-12)
    # Lightning's own callback loads the raw weights back at this point; the test must score the average
    trainer.test(model, dataloaders=loader(), ckpt_path=ckpt.best_model_path, weights_only=True)
    assert model.seen["test"] == pytest.approx(avg, abs=1e-12)


def test_a_decay_near_zero_is_the_raw_weights(tmp_path):
    raw, avg = hand_ema(1e-9)
    assert avg == pytest.approx(raw[-1], abs=1e-8)
    model, _, _ = fit(tmp_path, 1e-9)
    assert model.seen["val"] == pytest.approx(raw[-1], abs=1e-8)


def test_resuming_a_fit_restores_the_average(tmp_path):
    raw, avg = hand_ema(0.5)
    _, _, ckpt = fit(tmp_path, 0.5)
    model = OneWeight()
    callback = EMAWeights(decay=0.5, use_buffers=False)
    trainer = L.Trainer(max_epochs=1, callbacks=[callback], logger=False, enable_progress_bar=False,
                        enable_model_summary=False, accelerator="cpu")
    trainer.fit(model, train_dataloaders=loader(), val_dataloaders=loader(), ckpt_path=ckpt.best_model_path,
                weights_only=True)  # one epoch was asked for and is done: nothing is trained
    assert float(callback._average_model.module.w.detach()) == pytest.approx(avg, abs=1e-12)


def cfg(**averaging):
    base = {"_target_": "trajpred.lit.averaging.EMAWeights", "decay": 0.95, "update_every_n_steps": 1,
            "update_starting_at_step": None, "update_starting_at_epoch": None, "use_buffers": False}
    return OmegaConf.create({"averaging": {**base, **averaging}})


@pytest.mark.parametrize("key,value,message", [
    ("decay", 0, "averaging.decay=0: expected a number in (0, 1)"),
    ("decay", 1.0, "averaging.decay=1.0: expected a number in (0, 1)"),
    ("decay", -0.5, "averaging.decay=-0.5"),
    ("decay", "0.9", "averaging.decay=0.9"),
    ("decay", True, "averaging.decay=True"),
    ("decay", float("nan"), "averaging.decay=nan"),
    ("update_every_n_steps", 0, "averaging.update_every_n_steps=0: expected a positive integer"),
    ("update_every_n_steps", 2.5, "averaging.update_every_n_steps=2.5"),
    ("update_starting_at_step", -1, "averaging.update_starting_at_step=-1: expected null or an integer >= 0"),
    ("update_starting_at_epoch", "1", "averaging.update_starting_at_epoch=1"),
])
def test_bad_settings_are_refused_by_name(key, value, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_averaging(cfg(**{key: value}))


def test_the_callback_is_built_for_trainable_models_only():
    (built,) = weight_averaging(cfg(decay=0.9), trainable=True)
    assert isinstance(built, EMAWeights)
    # CV/CA fit buffers before the first epoch; an average taken at setup would overwrite them at the end
    assert weight_averaging(cfg(decay=0.9), trainable=False) == []
    assert weight_averaging(OmegaConf.create({"averaging": None}), trainable=True) == []
    assert weight_averaging(OmegaConf.create({}), trainable=True) == []


def test_a_run_records_the_test_of_the_averaged_checkpoint(tmp_path):
    """run.py with ``averaging=ema``: the recorded test metrics are the kept checkpoint's (the average,
    rescored from its ``state_dict``), not the raw weights' (the same run without averaging)."""
    from support.cli import run_py as run
    from support.synthetic import write_round_recordings
    from trajpred.runs.rescore import rescore_run

    raw = write_round_recordings(tmp_path / "raw")
    common = ("data=round", f"data.raw_dir={raw}", "data.recordings=null", "data.stride=25", "preset=tiny",
              "data.preprocess_workers=1", "threads=1", "trainer.limit_test_batches=1.0",
              f"cache_dir={tmp_path / 'cache'}")
    results = {}
    for name, extra in (("ema", ("averaging=ema", "averaging.decay=0.5")), ("raw", ())):
        proc = run(*common, *extra, f"hydra.run.dir={tmp_path / name}")
        assert proc.returncode == 0, proc.stderr[-3000:]
        record = json.loads((tmp_path / name / "metrics.json").read_text())
        results[name] = record["metrics"]["round"]["ADE"]
    rescored = rescore_run(tmp_path / "ema", cache_dir=str(tmp_path / "cache"))["ADE"]
    assert results["ema"] == pytest.approx(rescored, rel=1e-6)
    assert abs(results["ema"] - results["raw"]) > 1e-3
