"""Restartable registry sweeps: ``python -m trajpred.sweep table2 --datasets ... --seeds ...``.

Runs the table's experiments (``conf/experiment``) over datasets x seeds as one
Hydra multirun into a fixed directory, one sub-directory per
dataset/row/seed. ``ethucy`` runs the Table-1 rows on the five ETH/UCY
leave-one-scene-out splits (``data=eth_ucy data.scene=...``; ``--datasets``
is ignored) and prints the ETH/UCY table. Each job that finds its own finished record there returns at
once (``skip_if_done``), so re-running after an interruption or a failed job
runs only what is missing or failed. Then the table is printed and written.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from trajpred import REPO_ROOT
from trajpred.data.readers.eth_ucy import SCENES
from trajpred.errors import TrajpredError
from trajpred.ownership import exclusive
from trajpred.report import ethucy
from trajpred.report.__main__ import main as report_main
from trajpred.report.collect import status_of_runs
from trajpred.registry import rows as registry_rows
from trajpred.report.paper import TABLE1_ROWS
from trajpred.report.layout import TABLES
from trajpred.run_settings import MAX_SEED, changed_settings
from trajpred.runs.record import METRICS_FILE, RUN_LOCK, RunRecord, hold_run_dir
from trajpred.runs.supersede import set_aside

#: Held in ``--out`` while a sweep runs there (see :func:`trajpred.ownership.exclusive`).
SWEEP_LOCK = ".sweep.lock"


def experiments(table: str) -> dict[str, str]:
    """Registry row -> experiment config name (``ethucy`` runs Table 1's rows), Table 1 in the paper's order."""
    table = "table1" if table == "ethucy" else table
    found = registry_rows(table)
    order = TABLE1_ROWS if table == "table1" else found
    return {row: found[row].experiment for row in order if row in found}


def data_grid(datasets: list[str], scenes: list[str]) -> list[str]:
    """The sweep's data overrides: the datasets; ``eth_ucy`` runs every scene of ``scenes``."""
    grid = [f"data={','.join(datasets)}"]
    if "eth_ucy" in datasets:
        if len(datasets) > 1:
            raise SystemExit("eth_ucy cannot share a sweep with other datasets (its scenes are a second axis); "
                             "sweep it on its own")
        grid.append(f"data.scene={','.join(scenes)}")
    return grid


def data_overrides(dataset: str) -> list[str]:
    """The overrides that select one record dataset: ``eth_ucy_<scene>`` is a scene of ``data=eth_ucy``."""
    scene = next((s for s in SCENES if ethucy.dataset_key(s) == dataset), None)
    return ["data=eth_ucy", f"data.scene={scene}"] if scene is not None else [f"data={dataset}"]


def stale_runs(finished: list[tuple[str, str, int]], *, rows: dict[str, str], out: Path, preset: str,
               extra: list[str]) -> set[tuple[str, str, int]]:
    """The finished ``(dataset, row, seed)`` runs whose stored settings differ from what the sweep asks now.

    The same check as the one each job makes (:func:`trajpred.run_settings.changed_settings`),
    made here so that a sweep whose every run finished earlier still trains the
    stale ones again; a config that cannot be composed is left to its job, which reports it.
    """
    from hydra import compose, initialize_config_dir

    import trajpred.config  # noqa: F401  (registers the ${tp.*} resolvers)

    stale = set()
    with initialize_config_dir(config_dir=str(REPO_ROOT / "conf"), version_base="1.3"):
        for dataset, row, seed in finished:
            overrides = [f"experiment={rows[row]}", *data_overrides(dataset), f"seed={seed}", f"preset={preset}", *extra]
            try:
                cfg = compose("train", overrides=overrides)
            except Exception:
                stale.add((dataset, row, seed))
                continue
            if changed_settings(cfg, out / dataset / row / f"seed{seed}"):
                stale.add((dataset, row, seed))
    return stale


def set_aside_stale(run_dir: Path) -> None:
    """Move a stale finished run's files (its ``.hydra/`` and log too) aside before its job trains it again.

    Under the run's own lock, so a job training there by hand is never moved (it refuses instead).
    """
    with hold_run_dir(run_dir):
        aside = set_aside(run_dir, leave=(RUN_LOCK,))
    if aside is not None:
        print(f"the earlier finished record moved to {aside}", flush=True)


def sweep_command(*, table: str, datasets: list[str], seeds: list[int], preset: str, out: Path, jobs: int,
                  extra: list[str], rows: list[str] | None = None, scenes: list[str] = SCENES,
                  launcher: str | None = None) -> list[str]:
    """The one ``run.py --multirun`` command of a sweep.

    ``launcher`` names a ``hydra/launcher`` option (e.g. ``slurm``: one cluster
    job per run); without it, ``jobs > 1`` runs jobs locally with joblib.
    """
    exps = {r: e for r, e in experiments(table).items() if rows is None or r in rows}
    cmd = [
        sys.executable, str(REPO_ROOT / "run.py"), "--multirun",
        f"experiment={','.join(exps.values())}",
        *data_grid(datasets, list(scenes)),
        f"seed={','.join(str(s) for s in seeds)}",
        f"preset={preset}",
        "skip_if_done=true",
        "trainer.enable_progress_bar=false",  # sweep logs stay readable
        f"hydra.sweep.dir={out}",
        "hydra.sweep.subdir=${data.name}/${row}/seed${seed}",
    ]
    if launcher:
        cmd += [f"hydra/launcher={launcher}"]
    elif jobs > 1:
        cmd += ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={jobs}"]
    return cmd + extra


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajpred.sweep", description=__doc__)
    parser.add_argument("table", choices=("table1", "table2", "ethucy", "study"))
    parser.add_argument("--scenes", default=None,
                        help="ETH/UCY scenes for ethucy (default all five) or for the study's eth_ucy datasets")
    parser.add_argument("--datasets", default="sim_highway,sim_round")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--preset", default="sweep")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 2) // 4),
                        help="parallel jobs (Hydra joblib launcher); each trains on its own cores")
    parser.add_argument("--launcher", default=None,
                        help="a hydra/launcher option, e.g. slurm (conf/hydra/launcher/slurm.yaml; needs .[cluster])")
    parser.add_argument("--rows", default=None, help="only these registry rows, e.g. seq2seq,proposed")
    parser.add_argument("--paper", action="store_true", help="print the paper's numbers beside ours")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every job")
    args = parser.parse_intermixed_args(argv)

    datasets = [d for d in args.datasets.split(",") if d]
    scenes = [s for s in (",".join(SCENES) if args.scenes is None else args.scenes).split(",") if s]
    if args.table == "ethucy":
        datasets = ["eth_ucy"]
    # Checked here, before any job starts: a bad name would otherwise fail every job of the multirun
    # (and an empty --datasets would run Hydra's default dataset).
    known = sorted(p.stem for p in (REPO_ROOT / "conf" / "data").glob("*.yaml"))
    presets = sorted(p.stem for p in (REPO_ROOT / "conf" / "preset").glob("*.yaml"))
    checked = [("--datasets", datasets, known), ("--preset", [args.preset], presets)]
    if "eth_ucy" in datasets:  # the scenes are an axis of this sweep only then
        checked.append(("--scenes", scenes, list(SCENES)))
    for option, values, valid in checked:
        if not values:
            parser.error(f"{option}: none given; valid: {', '.join(valid)}")
        unknown = sorted(set(values) - set(valid))
        if unknown:
            parser.error(f"{option}: unknown {', '.join(unknown)}; valid: {', '.join(valid)}")
    if args.jobs < 1:
        parser.error(f"--jobs {args.jobs}: expected a positive integer")
    if (not all(s.strip().isdigit() and int(s) <= MAX_SEED for s in args.seeds.split(",") if s)
            or not args.seeds.strip(", ")):
        parser.error(f"--seeds {args.seeds!r}: expected integers from 0 to {MAX_SEED} separated by commas, "
                     "e.g. 0,1,2")
    # Record keys: an eth_ucy run is recorded under its scene's dataset name.
    keys = [k for d in datasets for k in ([ethucy.dataset_key(s) for s in scenes] if d == "eth_ucy" else [d])]
    seeds = [int(s) for s in args.seeds.split(",") if s]
    out = (args.out or Path("outputs") / args.table).resolve()
    if out.exists() and not out.is_dir():
        parser.error(f"--out {out}: exists and is not a directory")
    rows = experiments(args.table)
    if args.rows is not None:
        wanted = [r for r in args.rows.split(",") if r]
        if not wanted:
            parser.error(f"--rows {args.rows!r}: no row given; valid: {', '.join(rows)}")
        unknown = sorted(set(wanted) - set(rows))
        if unknown:
            parser.error(f"--rows: unknown row(s) {', '.join(unknown)}; valid: {', '.join(rows)}")
        rows = {r: e for r, e in rows.items() if r in wanted}
    record_table = "table1" if args.table == "ethucy" else args.table
    done = status_of_runs([out]) if out.exists() else {}
    wanted_runs = [(d, r, s) for d in keys for r in rows for s in seeds]
    finished = [run for run in wanted_runs if done.get((record_table, run[1], run[0], run[2])) == "ok"]
    stale = stale_runs(finished, rows=rows, out=out, preset=args.preset, extra=args.overrides) if finished else set()
    todo = [run for run in wanted_runs if run not in finished or run in stale]
    print(f"{args.table}: {len(finished) - len(stale)} runs finished, {len(todo)} to run"
          + (f" ({len(stale)} of them finished earlier under other settings)" if stale else "") + f" -> {out}",
          flush=True)
    if todo:
        cmd = sweep_command(table=args.table, datasets=datasets, seeds=seeds, preset=args.preset, out=out,
                            jobs=args.jobs, extra=args.overrides, rows=list(rows), scenes=scenes,
                            launcher=args.launcher)
        try:
            # Two sweeps into one --out interleave Lightning's CSV logs: the second refuses.
            with exclusive(out / SWEEP_LOCK, busy=f"--out {out}: another sweep is writing there; "
                                                  "wait for it to finish or pass another --out"):
                for dataset, row, seed in sorted(stale):
                    set_aside_stale(out / dataset / row / f"seed{seed}")
                proc = subprocess.run(cmd, cwd=REPO_ROOT)
        except TrajpredError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        if proc.returncode != 0:
            print(f"sweep exited with status {proc.returncode}; the table shows what finished", file=sys.stderr)
    # The table exactly as `python -m trajpred.report` prints and writes it (also when nothing finished).
    report_argv = [args.table, str(out), *(["--paper"] if args.paper else [])]
    if args.table in TABLES:
        report_argv += ["--datasets", ",".join(datasets)]
    report_main(report_argv)
    return unfinished_exit(out, wanted_runs)


def unfinished_exit(out: Path, wanted: list[tuple[str, str, int]]) -> int:
    """1, naming them, where any asked-for run has no ``ok`` record after the sweep; else 0.

    A failed job leaves its record and lets the multirun go on, so the multirun
    itself exits 0: without this a script (``make table2``) could not tell.
    Each run is read from its own directory (``<out>/<dataset>/<row>/seed<k>``,
    the sweep's layout), since a failed run's record has no per-scene dataset.
    """
    missing, failed = [], []
    for dataset, row, seed in wanted:
        run_dir = out / dataset / row / f"seed{seed}"
        if not (run_dir / METRICS_FILE).is_file():
            missing.append(run_dir)
            continue
        record = RunRecord.read(run_dir)
        if not record.ok:
            failed.append((run_dir, record.status, record.error))
    if not missing and not failed:
        return 0
    print(f"error: {len(missing) + len(failed)} of {len(wanted)} runs did not finish "
          "(run the same command again to retry only these):", file=sys.stderr)
    for run_dir, status, error in failed:
        print(f"  {status}: {run_dir}" + (f": {error}" if error else ""), file=sys.stderr)
    for run_dir in missing:
        print(f"  no record: {run_dir} (the job never started, or refused its settings: see its error above)",
              file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
