"""Files from disk never run code: a run config naming a non-trajpred ``_target_`` is refused."""
from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from trajpred.errors import TrajpredError
from trajpred.runs.load import read_config

REPO = Path(__file__).resolve().parents[2]


def hostile_run(tmp_path: Path, payload: dict, where: str = "model") -> tuple[Path, Path]:
    """A run directory whose config.yaml hides ``payload`` in ``where``; returns (run_dir, marker file)."""
    marker = tmp_path / "PAYLOAD_RAN"
    cfg = {
        "data": {"_target_": "trajpred.data.datamodule.TrajectoryDataModule", "name": "x", "source": "round"},
        "model": {"_target_": "trajpred.models.baselines.kinematic.ConstantVelocity", "pred_len": 2, "dt": 0.2},
        "system": {"_target_": "trajpred.lit.system.PredictionSystem"},
    }
    node = cfg
    for part in where.split("."):
        node = node.setdefault(part, {})
    node["evil"] = payload
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    OmegaConf.save(OmegaConf.create(cfg), run_dir / "config.yaml")
    (run_dir / "metrics.json").write_text(json.dumps({"status": "ok", "metrics": {"x": {}}}))
    return run_dir, marker


@pytest.mark.parametrize("target", ["torch.load", "os.system", "builtins.exec", "subprocess.run",
                                    "trajpred.runs.load.torch.load", "trajpred.train.subprocess.run",
                                    # torch.optim allows optimiser and scheduler classes only
                                    "torch.optim.adam.torch.load", "torch.optim.swa_utils.AveragedModel"])
@pytest.mark.parametrize("where", ["model", "data", "system", "model.encoder"])
def test_run_config_with_foreign_target_is_refused(tmp_path, target, where):
    run_dir, _ = hostile_run(tmp_path, {"_target_": target, "f": "evil.pt"}, where)
    with pytest.raises(TrajpredError) as err:
        read_config(run_dir)
    assert f"{where}.evil._target_='{target}'" in str(err.value) and "\n" not in str(err.value)


def test_hidden_instantiate_keys_are_refused(tmp_path):
    run_dir, _ = hostile_run(tmp_path, {"_target_": "trajpred.lit.system.PredictionSystem", "_weird_": 1})
    with pytest.raises(TrajpredError, match=r"key model\.evil\._weird_ is not allowed"):
        read_config(run_dir)


class _Payload:
    """Unpickling this creates the marker file: proof that code from disk ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_the_payload_runs_when_instantiated_unchecked(tmp_path):
    """The hostile node below is live: Hydra's own block list lets it through."""
    from hydra.utils import instantiate

    run_dir, marker = hostile_run(tmp_path, {})
    evil = tmp_path / "evil.pt"
    evil.write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(Exception):
        instantiate({"_target_": "torch.load", "f": str(evil), "weights_only": False})
    assert marker.exists()


@pytest.mark.parametrize("command", ["trajpred.runs.rescore", "trajpred.runs.export", "trajpred.runs.plot"])
def test_clis_refuse_a_hostile_run_without_running_its_payload(tmp_path, command):
    marker = tmp_path / "PAYLOAD_RAN"
    evil = tmp_path / "evil.pt"
    evil.write_bytes(pickle.dumps(_Payload(marker)))
    payload = {"_target_": "torch.load", "f": str(evil), "weights_only": False}
    run_dir, _ = hostile_run(tmp_path, payload)
    proc = subprocess.run([sys.executable, "-m", command, str(run_dir)], cwd=REPO, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "is not a trajpred class" in proc.stderr and "Traceback" not in proc.stderr
    assert not marker.exists()


def test_optimiser_and_scheduler_classes_pass_the_check(tmp_path):
    from trajpred.runs.load import check_targets

    for target in ("torch.optim.Adam", "torch.optim.AdamW", "torch.optim.lr_scheduler.CosineAnnealingLR"):
        check_targets({"system": {"optimizer": {"_target_": target, "_partial_": True}}}, path=tmp_path)
