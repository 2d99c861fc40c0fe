"""The throughput goals in one table, from the benchmarks' own results of the same ``make bench`` run.

``python -m trajpred.bench.goals [--data F] [--model F] [--threads F]`` reads
the JSON that ``trajpred.bench.data``, ``trajpred.bench.model`` and
``trajpred.bench.threads`` wrote (``--out``; ``make bench`` puts them in
``outputs/bench/``) and prints each goal with the figure measured, its
target and whether it is met. A result file that is missing leaves its rows
blank and says so; nothing is measured here.

Goals (every ratio from one run, on one machine, at one load):

- training: H8's training samples/s over Seq2Seq's at equal batch, >= 0.5;
- inference: H8's inference cost per 11-agent scene, scenes batched 64 at a
  time, one thread, <= 2 ms (the single-scene latency is printed beside it);
- loaded machine: the default thread policy's step time over the best fixed
  configuration's, quiet and beside a busy process, <= 1.5;
- preprocessing: ``build_dataset`` end to end (read, preprocess, pack, save)
  over the time to only read the same CSVs, <= 3;
- DDP: 2-process CPU DDP gives the test metrics of 1 process to 1e-5, checked
  by ``make test`` (``tests/framework/test_scale_out.py``), not timed here.
"""
from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from trajpred.text_table import Column, render

#: The benchmark rows the goals compare: the default proposed model and the baseline the issue names.
H8 = "mixed/graph/ssm"
SEQ2SEQ = "seq2seq"
#: Where ``make bench`` writes each benchmark's JSON.
RESULTS = {"data": Path("outputs/bench/data.json"), "model": Path("outputs/bench/model.json"),
           "threads": Path("outputs/bench/threads.json")}


@dataclass(frozen=True)
class Goal:
    """One goal: the figure ``measure`` reads from one benchmark's result, and its bound."""

    name: str
    source: str  # which benchmark's result the figure comes from (a key of RESULTS)
    target: str
    measure: Callable[[dict], tuple[float, str]]  # (value, how it was measured) from that result
    met: Callable[[float], bool]


def _model_row(result: dict, name: str) -> dict:
    for row in result["models"]:
        if row["model"] == name:
            return row
    raise KeyError(f"'{name}' row")


def _training_ratio(result: dict) -> tuple[float, str]:
    h8, s2s = _model_row(result, H8), _model_row(result, SEQ2SEQ)
    return (h8["train_samples_per_s"] / s2s["train_samples_per_s"],
            f"H8 {h8['train_samples_per_s']:.0f} / Seq2Seq {s2s['train_samples_per_s']:.0f} samples/s, "
            f"batch {h8['batch_samples']} x {h8['nodes']}, {h8['torch_threads']} thread(s)")


def _inference(result: dict) -> tuple[float, str]:
    h8 = _model_row(result, H8)
    return (h8["batched_ms_per_scene"],
            f"{h8['inference_batch']} scenes a batch, {h8['torch_threads']} thread(s); one scene alone: "
            f"{h8['latency_ms']:.1f} ms")


def _thread_policy(result: dict) -> tuple[float, str]:
    default = [r for r in result["rows"] if r["default"]]
    worst = max(default, key=lambda r: r["vs_best"])
    return worst["vs_best"], (f"worst: {worst['model']} {worst['load']} ({len(default)} cases, "
                              f"median of {result.get('repeats', 1)} process(es) each)")


def _preprocessing(result: dict) -> tuple[float, str]:
    ratios = [(s["build_w1_s"] / s["read_s"], s) for s in result["sources"]]
    worst, source = max(ratios, key=lambda r: r[0])
    return worst, f"worst: {source['source']}, build {source['build_w1_s']:.2f} s / read {source['read_s']:.2f} s"


GOALS: tuple[Goal, ...] = (
    Goal("training: H8 / Seq2Seq samples/s", "model", ">= 0.5", _training_ratio, lambda v: v >= 0.5),
    Goal("inference: H8 ms per 11-agent scene", "model", "<= 2 ms", _inference, lambda v: v <= 2.0),
    Goal("loaded machine: default / best thread setting", "threads", "<= 1.5x", _thread_policy, lambda v: v <= 1.5),
    Goal("preprocessing: build / CSV read time", "data", "<= 3x", _preprocessing, lambda v: v <= 3.0),
)
#: The goal a test checks rather than a benchmark times.
TESTED = {"goal": "DDP: 2 processes = 1 process (test metrics)", "measured": None, "target": "1e-5",
          "met": "make test", "how": "tests/framework/test_scale_out.py (gloo, 2 processes)"}

COLUMNS = (
    Column("goal", "goal"),
    Column("measured", "measured", ".2f"),
    Column("target", "target"),
    Column("met", "met"),
    Column("how", "how"),
)


def goal_rows(results: dict[str, dict | None]) -> list[dict]:
    """One row per goal from the loaded results (``None``: that benchmark's file was not there)."""
    rows = []
    for goal in GOALS:
        result = results.get(goal.source)
        if result is None:
            rows.append({"goal": goal.name, "measured": None, "target": goal.target, "met": "not run",
                         "how": f"no {goal.source} benchmark result"})
            continue
        try:
            value, how = goal.measure(result)
        except KeyError as err:  # a result from an older benchmark, or one run with other models
            rows.append({"goal": goal.name, "measured": None, "target": goal.target, "met": "not run",
                         "how": f"the {goal.source} result has no {err.args[0]}: run that benchmark again"})
            continue
        rows.append({"goal": goal.name, "measured": value, "target": goal.target,
                     "met": "yes" if goal.met(value) else "no", "how": how})
    return [*rows, TESTED]


def load_results(paths: dict[str, Path]) -> dict[str, dict | None]:
    """Each benchmark's JSON, or None where the file is missing. A file that is not JSON is an error."""
    out: dict[str, dict | None] = {}
    for key, path in paths.items():
        if not path.is_file():
            out[key] = None
            continue
        try:
            out[key] = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise SystemExit(f"error: {path}: not a benchmark result (JSON: {err})") from None
    return out


def report(results: dict[str, dict | None]) -> str:
    machines = {r["machine"]["load_avg_1_5_15"][0] for r in results.values()
                if r is not None and (r.get("machine") or {}).get("load_avg_1_5_15")}
    load = ", ".join(f"{x:.2f}" for x in sorted(machines)) or "unknown"
    return render(goal_rows(results), COLUMNS, title="Throughput goals (issue 16), from the benchmarks' results",
                  notes=(f"1-minute load average at the start of each benchmark: {load}.",))


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(prog="python -m trajpred.bench.goals", description=__doc__.split("\n\n")[0])
    for key, default in RESULTS.items():
        parser.add_argument(f"--{key}", type=Path, default=default, help=f"trajpred.bench.{key}'s JSON (default {default})")
    args = parser.parse_args(argv)
    text = report(load_results({key: getattr(args, key) for key in RESULTS}))
    print(text)
    return text


if __name__ == "__main__":
    main()
