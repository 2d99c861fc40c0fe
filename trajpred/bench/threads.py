"""Thread policy on a quiet and on a loaded machine: ``python -m trajpred.bench.threads [--quick]``.

torch's CPU ops run on OpenMP threads (one per core by default). Threads that
spin-wait at each barrier collapse when another process holds a core: one
descheduled thread stalls the others at every small op (an H8 step went from
0.8 s to 16 s beside one busy process). trajpred's default, ``threads: null``
with ``OMP_WAIT_POLICY=PASSIVE`` (set on import of :mod:`trajpred` unless the
user set it), keeps torch's thread count but lets waiting threads sleep.

For H8 and Seq2Seq training steps (batch 64 x 11 agents, sim_highway shapes),
each in a fresh interpreter (the wait policy is read when OpenMP loads), this
measures the median step time for every (wait policy, thread count) on a quiet
machine and beside one busy process that the benchmark starts and stops
itself, and prints each against the best fixed configuration of the same
load: the policy goal is the default within 1.5x of the best, both ways.
One fresh process's time swings from run to run (the quiet Seq2Seq case gave
1.30x, 2.01x and 2.84x on three days), so each configuration runs in
``--repeats`` fresh processes (default 3), in rounds, and the median counts.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from trajpred import REPO_ROOT
from trajpred.atomic import write_json_atomic
from trajpred.bench import machine_info, machine_line

#: The child imports torch before trajpred, so the wait policy it gets is exactly the one given.
_CHILD = """
import json, sys
import torch
threads, model, steps, quick = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1"
torch.set_num_threads(threads)
torch.manual_seed(0)
from trajpred.bench import median_time
from trajpred.bench.model import QUICK, build_model, compose_model_config, make_train_step, model_overrides
from trajpred.data.synthetic import highway_batch
cfg = compose_model_config(data="sim_highway", model=model, overrides=model_overrides(QUICK, model) if quick else ())
net = build_model(cfg)
batch = highway_batch(samples=8 if quick else 64, nodes=11, obs_len=int(cfg.data.obs_len),
                        pred_len=int(cfg.data.pred_len), dt=0.2, seed=1)
step = make_train_step(net, batch, [p for p in net.parameters() if p.requires_grad], name=model)
print(json.dumps({"step_s": median_time(step, reps=steps, warmup=1)[0]}))
"""

#: (label, OMP_WAIT_POLICY or None for torch's own default).
POLICIES = (("trajpred default (PASSIVE)", "PASSIVE"), ("torch default (spin)", None))


def _busy() -> subprocess.Popen:
    """One CPU-bound process (a pure-Python loop), as another user's job would be."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def _measure(model: str, threads: int, policy: str | None, *, steps: int, quick: bool) -> float:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if policy is not None:
        env["OMP_WAIT_POLICY"] = policy
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(threads), model, str(steps), "1" if quick else "0"],
                          cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"thread benchmark child failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])["step_s"]


def check_repeats(repeats: int) -> None:
    """Refuse a repeat count below 1 by name (ValueError)."""
    if repeats < 1:
        raise ValueError(f"--repeats {repeats}: expected at least 1 fresh process per configuration")


def run(*, quick: bool = False, repeats: int = 3, log=print) -> dict:
    """Every (load, model, policy, thread count) measured ``repeats`` times, each in a fresh process, in rounds
    (every configuration once per round), so a drift of the machine's load over the run hits them all alike;
    a configuration's ``step_s`` is the median of its samples, ``samples`` the samples themselves."""
    check_repeats(repeats)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    counts = sorted({1, cores})
    steps = 1 if quick else 3
    models = ("proposed",) if quick else ("proposed", "seq2seq")
    rows = []
    for load in ("quiet", "loaded"):
        configs = [(model, label, policy, n) for model in models for label, policy in POLICIES for n in counts]
        samples: dict[tuple, list[float]] = {config: [] for config in configs}
        busy = _busy() if load == "loaded" else None
        try:
            if busy is not None:
                time.sleep(0.5)
            for rep in range(repeats):
                for config in configs:
                    model, label, policy, n = config
                    samples[config].append(_measure(model, n, policy, steps=steps, quick=quick))
                    log(f"  {load:6s} {model:8s} {label:27s} threads={n} (process {rep + 1}/{repeats}): "
                        f"{1e3 * samples[config][-1]:8.0f} ms/step")
        finally:
            if busy is not None:
                busy.kill()
                busy.wait()
        for (model, label, policy, n), times in samples.items():
            rows.append({"load": load, "model": model, "policy": label, "threads": n,
                         "step_s": statistics.median(times), "samples": times,
                         "default": policy == "PASSIVE" and n == cores})
    for row in rows:
        best = min(r["step_s"] for r in rows if r["load"] == row["load"] and r["model"] == row["model"])
        row["vs_best"] = row["step_s"] / best
    return {"cores": cores, "repeats": repeats, "rows": rows}


def report(result: dict) -> str:
    repeats = result.get("repeats", 1)
    lines = [f"Thread policy ({result['cores']} cores; 'loaded' = beside one busy process started by the benchmark; "
             f"ms/step: the median of {repeats} fresh process(es), range: their fastest and slowest)",
             "", "| load | model | OMP wait policy | threads | ms/step | range | vs best of this load |",
             "|---|---|---|--:|--:|--:|--:|"]
    for r in result["rows"]:
        mark = " (default)" if r["default"] else ""
        times = r.get("samples", [r["step_s"]])
        lines.append(f"| {r['load']} | {r['model']} | {r['policy']}{mark} | {r['threads']} | {1e3 * r['step_s']:.0f} "
                     f"| {1e3 * min(times):.0f}-{1e3 * max(times):.0f} | {r['vs_best']:.2f}x |")
    worst = max(r["vs_best"] for r in result["rows"] if r["default"])
    lines += ["", f"default within {worst:.2f}x of the best fixed configuration on every load (goal: 1.5x)"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(prog="python -m trajpred.bench.threads", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one small model, one step (smoke test)")
    parser.add_argument("--repeats", type=int, default=None,
                        help="fresh processes per configuration, their median reported (default 3; 1 with --quick)")
    parser.add_argument("--out", type=Path, help="also write the results as JSON (atomically)")
    args = parser.parse_args(argv)
    repeats = args.repeats if args.repeats is not None else (1 if args.quick else 3)
    try:
        check_repeats(repeats)
    except ValueError as exc:
        parser.error(str(exc))
    info = machine_info()
    print(machine_line(info))
    result = {"machine": info, **run(quick=args.quick, repeats=repeats)}
    print()
    print(report(result), flush=True)
    if args.out:
        write_json_atomic(args.out, result)
        print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
