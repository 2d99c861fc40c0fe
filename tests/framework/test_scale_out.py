"""Scale-out through existing engines: Lightning DDP (2 CPU processes, gloo), Hydra's submitit launcher
(local executor) and Hydra's Optuna sweeper, each on a tiny real run. The DDP equality check runs in
``make test``; fast_dev_run, submitit and Optuna (a minute or more together) in ``make test-slow``."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from support.cli import run_py as run
from support.synthetic import write_round_recordings
from trajpred.data.datamodule import EvalShardSampler

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def raw(tmp_path_factory) -> Path:
    return write_round_recordings(tmp_path_factory.mktemp("raw_scale"))


def data_args(raw: Path, cache: Path) -> list[str]:
    return ["data=round", f"data.raw_dir={raw}", "data.recordings=null", "data.stride=25", "data.num_workers=0",
            "data.preprocess_workers=1", "threads=1", f"cache_dir={cache}", "trainer.enable_progress_bar=false"]


def test_eval_shards_cover_every_sample_once():
    shards = [list(EvalShardSampler(77, rank=r, world_size=2)) for r in range(2)]
    assert sorted(shards[0] + shards[1]) == list(range(77)) and len(shards[0]) == 39 and len(shards[1]) == 38
    assert list(EvalShardSampler(1, rank=1, world_size=2)) == []


def test_two_process_ddp_gives_the_test_metrics_of_one_process(raw, tmp_path):
    """Train 1 epoch with trainer=ddp (2 gloo processes), then score the same checkpoint in one process.

    The test split has an odd number of samples, so a sampler that pads (repeats a sample) or a metric
    reduced per rank instead of summed over ranks would show in the 1e-5 comparison.
    """
    run_dir = tmp_path / "ddp"
    proc = run("trainer=ddp", "preset=tiny", "model=proposed", "encoder.hidden=16", "model.control_dim=8",
               "trainer.limit_val_batches=1.0", "trainer.limit_test_batches=1.0", *data_args(raw, tmp_path / "cache"),
               f"hydra.run.dir={run_dir}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    (manifest,) = (tmp_path / "cache" / "processed" / "round").glob("*/manifest.json")
    assert json.loads(manifest.read_text())["counts"]["test"] % 2 == 1
    assert (run_dir / "train_ddp_process_1.log").exists()  # a second process really ran
    ddp = json.loads((run_dir / "metrics.json").read_text())
    assert ddp["status"] == "ok" and ddp["best_val_ADE"] is not None
    from trajpred.runs.rescore import main as rescore_main

    assert rescore_main([str(run_dir)]) == 0  # one process, same checkpoint, whole test split
    single = json.loads((run_dir / "metrics.json").read_text())["metrics"]["round"]
    for name, value in ddp["metrics"]["round"].items():
        assert single[name] == pytest.approx(value, rel=1e-5, abs=1e-6), name


@pytest.mark.slow  # each of these starts fresh interpreters and trains: make test-slow
def test_ddp_fast_dev_run(raw, tmp_path):
    proc = run("trainer=ddp", "preset=tiny", "+trainer.fast_dev_run=true", "model=seq2seq",
               *data_args(raw, tmp_path / "cache"), f"hydra.run.dir={tmp_path / 'fdr'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads((tmp_path / "fdr" / "metrics.json").read_text())["status"] == "ok"


@pytest.mark.slow
def test_submitit_local_executor_runs_a_job(raw, tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    proc = run("-m", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10", "model=cv", "preset=tiny",
               *data_args(raw, tmp_path / "cache"), f"hydra.sweep.dir={tmp_path / 'sub'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    (record,) = (tmp_path / "sub").rglob("metrics.json")
    doc = json.loads(record.read_text())
    assert doc["status"] == "ok" and doc["metrics"]["round"]["ADE"] > 0
    assert list((tmp_path / "sub" / ".submitit").rglob("*_submitted.pkl"))  # it went through submitit


@pytest.mark.slow
def test_optuna_search_runs_two_trials_on_the_validation_objective(raw, tmp_path):
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper")
    out = tmp_path / "search"
    proc = run("hparams_search=proposed_optuna", "hydra.sweeper.n_trials=2", "preset=tiny",
               *data_args(raw, tmp_path / "cache"), f"hydra.sweep.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = [json.loads(p.read_text()) for p in sorted(out.rglob("metrics.json"))]
    assert len(records) == 2 and all(r["status"] == "ok" for r in records)
    import yaml

    result = yaml.safe_load((out / "optimization_results.yaml").read_text())
    # the best value Optuna reports is the lowest best-validation ADE of the trials, not a test metric
    assert result["best_value"] == pytest.approx(min(r["best_val_ADE"] for r in records))
    assert set(result["best_params"]) == {"system.optimizer.lr", "encoder.hidden", "model.control_dim"}
