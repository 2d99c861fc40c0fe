"""End-to-end runs of ``run.py`` on a small synthetic rounD-format dataset."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from support.cli import run_py as run
from support.synthetic import write_round_recordings

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def raw_round(tmp_path_factory) -> Path:
    return write_round_recordings(tmp_path_factory.mktemp("raw_round"))


def round_overrides(raw: Path, tmp: Path, run_dir: str) -> list[str]:
    return [f"data=round", f"data.raw_dir={raw}", "data.recordings=null", "data.stride=25", "preset=tiny",
            f"cache_dir={tmp / 'cache'}", f"hydra.run.dir={tmp / run_dir}", "data.preprocess_workers=1"]


def test_cv_baseline_run_writes_record_and_matches_hand_computation(raw_round, tmp_path):
    proc = run(*round_overrides(raw_round, tmp_path, "cv"), "model=cv", "trainer.limit_test_batches=1.0")
    assert proc.returncode == 0, proc.stderr[-3000:]
    record = json.loads((tmp_path / "cv" / "metrics.json").read_text())
    assert record["status"] == "ok" and record["model"] == "cv" and record["choices"]["data"] == "round"
    assert not {"encoder", "decoder", "dynamics"} & set(record["choices"])  # parts CV never built
    assert (tmp_path / "cv" / "config.yaml").exists() and (tmp_path / "cv" / ".hydra" / "overrides.yaml").exists()
    metrics = record["metrics"]["round"]
    assert set(metrics) == {"ADE", "FDE", "MR", "APDE", "ANLL", "FNLL"}
    assert all(np.isfinite(v) for v in metrics.values())
    assert "ADE" in proc.stdout and "round" in proc.stdout
    # One checkpoint format: CV's fitted noise covariance is in a Lightning checkpoint, and rescoring it
    # reproduces the metrics.
    assert sorted(p.name for p in (tmp_path / "cv" / "checkpoints").iterdir()) == ["last.ckpt"]
    state = torch.load(tmp_path / "cv" / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]
    assert bool(state["model.fitted"]) and not torch.equal(state["model.noise_cov"][0], torch.eye(2))
    from trajpred.runs.rescore import rescore_run

    assert rescore_run(tmp_path / "cv", cache_dir=str(tmp_path / "cache")) == pytest.approx(metrics, rel=1e-6)

    # Independent ADE of constant velocity over the test split, in float64.
    from trajpred.data.dataset import ShardDataset

    (manifest,) = (tmp_path / "cache" / "processed" / "round").glob("*/manifest.json")
    ds = ShardDataset(manifest.parent, "test")
    per_agent = []
    for i in range(len(ds)):
        s = ds[i]
        x = s.x.double().numpy()
        t = 0.2 * np.arange(1, 26)[None, :, None]
        pred = x[:, -1, None, :2] + x[:, -1, None, 2:4] * t
        err = np.linalg.norm(pred - s.y[..., :2].double().numpy(), axis=-1)
        m = s.fut_mask.numpy()
        per_agent += [err[a][m[a]].mean() for a in range(len(m)) if m[a].any()]
    assert metrics["ADE"] == pytest.approx(float(np.mean(per_agent)), rel=1e-5)


def test_out_of_range_setting_fails_before_training_with_one_line(raw_round, tmp_path):
    proc = run(*round_overrides(raw_round, tmp_path, "bad"), "model=cv", "data.pred_len=-1")
    assert proc.returncode == 2
    assert "data.pred_len=-1" in proc.stderr and "Traceback" not in proc.stderr
    record = json.loads((tmp_path / "bad" / "metrics.json").read_text())
    assert record["status"] == "failed" and "pred_len" in record["error"]


def test_mistyped_option_gets_hydras_list_of_options(tmp_path):
    proc = run("model=cvv", f"hydra.run.dir={tmp_path / 'x'}")
    assert proc.returncode != 0
    assert "cvv" in proc.stderr and "Available options" in proc.stderr and "ca" in proc.stderr


def test_missing_raw_dir_is_named(tmp_path):
    proc = run("data=highd", "model=cv", f"hydra.run.dir={tmp_path / 'x'}", f"cache_dir={tmp_path}")
    assert proc.returncode == 2
    assert "data.raw_dir" in proc.stderr and "Traceback" not in proc.stderr


def test_every_part_option_trains_from_the_command_line(raw_round, tmp_path):
    """Table 2's H2 and H3 through one Hydra multirun: between them each encoder, decoder and dynamics option.
    All eight combinations compose and instantiate in test_config and run forward/backward in test_proposed,
    so the CLI part (training, testing and the record) needs each option, not each product."""
    proc = run("--multirun", "experiment=H2,H3",
               "data=round", f"data.raw_dir={raw_round}", "data.recordings=null", "data.stride=25", "preset=tiny",
               "trainer.limit_train_batches=2", "trainer.limit_val_batches=1", "trainer.limit_test_batches=1",
               "encoder.hidden=16", "data.preprocess_workers=1", f"cache_dir={tmp_path / 'cache'}",
               f"hydra.sweep.dir={tmp_path / 'sweep'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = [json.loads(p.read_text()) for p in (tmp_path / "sweep").glob("*/metrics.json")]
    combos = {(r["choices"]["encoder"], r["choices"]["decoder"], r["choices"]["dynamics"]) for r in records}
    assert combos == {("single", "graph", "ssm"), ("mixed", "nograph", "koopman")}
    assert len(records) == 2 and all(r["status"] == "ok" for r in records)
    for r in records:
        assert all(np.isfinite(v) for v in r["metrics"]["round"].values())


def test_best_checkpoint_outside_the_run_is_never_loaded(tmp_path, capsys):
    from trajpred.train import own_checkpoint

    ckpts = tmp_path / "run" / "checkpoints"
    ckpts.mkdir(parents=True)
    (ckpts / "best.ckpt").write_bytes(b"x")
    evil = tmp_path / "evil.pt"
    evil.write_bytes(b"x")
    assert own_checkpoint(str(ckpts / "best.ckpt"), ckpts) == str((ckpts / "best.ckpt").resolve())
    assert own_checkpoint(None, ckpts) is None and own_checkpoint("", ckpts) is None
    for outside in (str(evil), str(ckpts / ".." / ".." / "evil.pt"), str(ckpts / "missing.ckpt")):
        assert own_checkpoint(outside, ckpts) is None
        assert "ignoring best checkpoint" in capsys.readouterr().err


def test_skip_if_done_reuses_a_finished_run_only_under_the_same_settings(raw_round, tmp_path):
    base = [*round_overrides(raw_round, tmp_path, "cv_skip"), "model=cv", "skip_if_done=true"]
    assert run(*base).returncode == 0
    first = json.loads((tmp_path / "cv_skip" / "metrics.json").read_text())
    again = run(*base, "trainer.enable_progress_bar=false")  # how visibly it runs: the same run
    assert again.returncode == 0 and "finished earlier, skipped" in again.stdout
    assert json.loads((tmp_path / "cv_skip" / "metrics.json").read_text()) == first
    other = run(*base, "system.miss_threshold=1.0")  # what it computes: trained and scored again
    assert other.returncode == 0, other.stderr[-2000:]
    assert "finished earlier with other settings, training again" in other.stdout
    assert "system.miss_threshold: 2.0 -> 1.0" in other.stdout
    redone = json.loads((tmp_path / "cv_skip" / "metrics.json").read_text())
    assert redone["status"] == "ok" and redone["metrics"]["round"]["MR"] >= first["metrics"]["round"]["MR"]
    # nothing lost: the first record, its config and checkpoint moved aside whole, named as superseded
    (aside,) = tmp_path.glob("cv_skip.superseded-*")
    assert f"moved to {aside}" in other.stdout
    assert json.loads((aside / "metrics.json").read_text()) == first
    assert "miss_threshold: 2.0" in (aside / "config.yaml").read_text()
    assert (aside / "checkpoints" / "last.ckpt").is_file() and (tmp_path / "cv_skip" / "checkpoints" / "last.ckpt").is_file()
    assert "miss_threshold: 1.0" in (tmp_path / "cv_skip" / "config.yaml").read_text()

