"""Score finished runs again from their checkpoints, without training.

``python -m trajpred.runs.rescore RUN_DIR [RUN_DIR ...] [--cache-dir DIR]``

For each run directory written by ``run.py`` (or a sweep), rebuilds the model
and system from its ``config.yaml``, loads its best checkpoint
(:func:`~trajpred.runs.load.load_run`), runs the test split through
Lightning and replaces the run's test metrics in ``metrics.json`` (written
atomically; the previous metrics and the commit that rescored them are kept
under ``rescored``). Use it after a metric changes, so tables need no retraining.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import lightning as L

from trajpred.errors import TrajpredError
from trajpred.runs.load import load_run
from trajpred.runs.record import METRICS_FILE, RunRecord
from trajpred.train import format_metrics, git_commit


def rescore_run(run_dir: str | Path, *, cache_dir: str | None = None) -> dict[str, float | None]:
    """Test ``run_dir``'s checkpoint again and update its ``metrics.json``; returns the new metrics."""
    run_dir = Path(run_dir)
    record = RunRecord.read(run_dir)
    if not record.ok:
        reason = f" ({record.error})" if record.error else ""
        raise TrajpredError(f"{run_dir / METRICS_FILE}: status {record.status!r}{reason}; only finished runs can be rescored")
    cfg, datamodule, system = load_run(run_dir, splits=("test",), cache_dir=cache_dir)
    # The run's own test protocol (e.g. a smoke run's limit_test_batches), on the CPU.
    trainer = L.Trainer(accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, limit_test_batches=cfg.trainer.get("limit_test_batches", 1.0))
    trainer.test(system, dataloaders=datamodule.test_dataloader(), verbose=False)
    results = dict(system.test_results)
    dataset = str(cfg.data.name)
    record.rescored = {"git_commit": git_commit(), "previous_metrics": record.metrics}
    record.metrics = {dataset: results}
    record.write(run_dir)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.runs.rescore", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dirs", nargs="+", help="run directories written by run.py")
    parser.add_argument("--cache-dir", default=None, help="override the runs' data.cache_dir")
    args = parser.parse_args(argv)
    failed = 0
    for run_dir in args.run_dirs:
        try:
            results = rescore_run(run_dir, cache_dir=args.cache_dir)
        except TrajpredError as err:
            print(f"error: {err}", file=sys.stderr)
            failed += 1
            continue
        record = RunRecord.read(run_dir)
        print(f"{run_dir}\n{format_metrics(next(iter(record.metrics)), str(record.label), results)}")
    return 2 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
