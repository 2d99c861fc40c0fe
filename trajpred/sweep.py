"""Restartable registry sweeps: ``python -m trajpred.sweep table2 --datasets ... --seeds ...``.

Runs the table's experiments (``conf/experiment``) over datasets x seeds as one
Hydra multirun into a fixed directory, one sub-directory per
dataset/row/seed. Each job that finds its own finished record there returns at
once (``skip_if_done``), so re-running after an interruption or a failed job
runs only what is missing or failed. Then the table is printed and written.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from trajpred.report.collect import collect_runs, status_of_runs
from trajpred.report.paper import TABLE1_ROWS, TABLE2_ROWS
from trajpred.report.tables import build_table, render_terminal, write_table

REPO = Path(__file__).resolve().parents[1]


def experiments(table: str) -> dict[str, str]:
    """Registry row -> experiment config name, for the rows that have a config."""
    conf = REPO / "conf" / "experiment"
    if table == "table2":
        rows = {row: row for row in TABLE2_ROWS}
    else:
        rows = {row: f"t1_{row}" for row in TABLE1_ROWS}
    return {row: exp for row, exp in rows.items() if (conf / f"{exp}.yaml").exists()}


def sweep_command(*, table: str, datasets: list[str], seeds: list[int], preset: str, out: Path, jobs: int,
                  extra: list[str]) -> list[str]:
    exps = experiments(table)
    cmd = [
        sys.executable, str(REPO / "run.py"), "--multirun",
        f"experiment={','.join(exps.values())}",
        f"data={','.join(datasets)}",
        f"seed={','.join(str(s) for s in seeds)}",
        f"preset={preset}",
        "skip_if_done=true",
        "trainer.enable_progress_bar=false",  # sweep logs stay readable
        f"hydra.sweep.dir={out}",
        "hydra.sweep.subdir=${data.name}/${row}/seed${seed}",
    ]
    if jobs > 1:
        cmd += ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={jobs}"]
    return cmd + extra


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.sweep", description=__doc__)
    parser.add_argument("table", choices=("table1", "table2"))
    parser.add_argument("--datasets", default="sim_highway,sim_round")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--preset", default="sweep")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 2) // 4),
                        help="parallel jobs (Hydra joblib launcher); each trains on its own cores")
    parser.add_argument("--paper", action="store_true", help="print the paper's numbers beside ours")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every job")
    args = parser.parse_intermixed_args(argv)

    datasets = [d for d in args.datasets.split(",") if d]
    seeds = [int(s) for s in args.seeds.split(",") if s]
    out = (args.out or Path("outputs") / args.table).resolve()
    rows = experiments(args.table)
    done = status_of_runs([out]) if out.exists() else {}
    todo = [(d, r, s) for d in datasets for r in rows for s in seeds if done.get((args.table, r, d, s)) != "ok"]
    print(f"{args.table}: {len(rows) * len(datasets) * len(seeds) - len(todo)} runs finished, "
          f"{len(todo)} to run -> {out}", flush=True)
    if todo:
        cmd = sweep_command(table=args.table, datasets=datasets, seeds=seeds, preset=args.preset, out=out,
                            jobs=args.jobs, extra=args.overrides)
        proc = subprocess.run(cmd, cwd=REPO)
        if proc.returncode != 0:
            print(f"sweep exited with status {proc.returncode}; the table shows what finished", file=sys.stderr)
    table = build_table(collect_runs([out]), args.table, datasets=datasets, paper=args.paper)
    print(render_terminal(table))
    for path in write_table(table, out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
