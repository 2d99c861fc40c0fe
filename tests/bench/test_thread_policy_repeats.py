"""The thread-policy benchmark's repeats: fresh processes in rounds, the median of each configuration counts."""
from __future__ import annotations

import subprocess
import sys

import pytest

from trajpred.bench import threads as bench_threads


@pytest.fixture
def fake_measure(monkeypatch):
    """Replace the fresh-process measurement by a table of times, recording the call order; no busy process."""
    calls: list[tuple] = []
    times = {("proposed", "PASSIVE"): [0.30, 0.90, 0.20], ("proposed", None): [0.50, 0.40, 0.60],
             ("seq2seq", "PASSIVE"): [0.10, 0.10, 0.40], ("seq2seq", None): [0.20, 0.30, 0.10]}

    def measure(model, n, policy, *, steps, quick):
        calls.append((model, policy, n))
        return times[(model, policy)][(sum(c == (model, policy, n) for c in calls) - 1) % 3] * n  # the same times both loads

    monkeypatch.setattr(bench_threads, "_measure", measure)
    monkeypatch.setattr(bench_threads, "_busy", lambda: subprocess.Popen([sys.executable, "-c", "pass"]))
    monkeypatch.setattr(bench_threads.os, "sched_getaffinity", lambda _pid: {0, 1}, raising=False)
    return calls


def test_each_configuration_is_the_median_of_its_processes_measured_in_rounds(fake_measure):
    result = bench_threads.run(repeats=3, log=lambda _line: None)
    assert result["repeats"] == 3 and result["cores"] == 2
    rows = {(r["load"], r["model"], r["policy"], r["threads"]): r for r in result["rows"]}
    assert len(rows) == 16 and len(fake_measure) == 48
    passive = bench_threads.POLICIES[0][0]
    spin = bench_threads.POLICIES[1][0]
    h8 = rows[("quiet", "proposed", passive, 2)]
    assert h8["samples"] == pytest.approx([0.60, 1.80, 0.40]) and h8["step_s"] == pytest.approx(0.60)
    assert h8["default"] and not rows[("quiet", "proposed", passive, 1)]["default"]
    # best of the quiet H8 configurations: passive at 1 thread, median(0.30, 0.90, 0.20) = 0.30
    assert h8["vs_best"] == pytest.approx(2.0)
    assert rows[("quiet", "proposed", spin, 1)]["step_s"] == pytest.approx(0.50)
    assert rows[("loaded", "seq2seq", passive, 1)]["step_s"] == pytest.approx(0.10)
    # rounds: every configuration of a load once before any is measured a second time
    first_round = fake_measure[:8]
    assert len(set(first_round)) == 8 and fake_measure[8:16] == first_round


def test_report_shows_the_median_and_the_range_and_repeats_below_one_are_refused(fake_measure, capsys):
    result = bench_threads.run(repeats=3, log=lambda _line: None)
    text = bench_threads.report(result)
    assert "the median of 3 fresh process(es)" in text
    assert "| quiet | proposed | trajpred default (PASSIVE) (default) | 2 | 600 | 400-1800 | 2.00x |" in text
    with pytest.raises(ValueError, match="--repeats 0"):
        bench_threads.run(repeats=0)
    with pytest.raises(SystemExit):
        bench_threads.main(["--repeats", "0"])
    assert "--repeats 0: expected at least 1" in capsys.readouterr().err
