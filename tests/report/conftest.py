"""Fixture run directories (metrics.json files) built in tmp_path."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Optional

import pytest

METRIC_NAMES = ("ADE", "FDE", "MR", "APDE", "ANLL", "FNLL")
SWITCHES = {
    "H1": ("mixed", "nograph", "ssm"), "H2": ("single", "graph", "ssm"),
    "H3": ("mixed", "nograph", "koopman"), "H4": ("single", "graph", "koopman"),
    "H5": ("single", "nograph", "ssm"), "H6": ("mixed", "graph", "koopman"),
    "H7": ("single", "nograph", "koopman"), "H8": ("mixed", "graph", "ssm"),
}

MakeRun = Callable[..., Path]
Metrics = Callable[..., dict[str, Any]]


def _metrics(ade: float, fde: float = 1.0, mr: float = 0.1, apde: float = 0.3,
            anll: Optional[float] = -1.0, fnll: Optional[float] = 2.0) -> dict[str, Any]:
    """One dataset's metrics in contract order."""
    return dict(zip(METRIC_NAMES, (ade, fde, mr, apde, anll, fnll)))


@pytest.fixture
def metrics() -> Metrics:
    """``metrics(ade, fde=..., ...)`` -> one dataset's metrics dict."""
    return _metrics


@pytest.fixture
def make_run(tmp_path: Path) -> MakeRun:
    """Write ``<tmp>/outputs/<subdir>/metrics.json``; returns the run dir.

    ``row`` + ``table`` default to a Table 2 run whose choices follow DESIGN §1.
    """
    def _make(subdir: str, *, table: Optional[str] = "table2", row: str = "H8",
              seed: Optional[int] = 0, data: str = "sim_highway", status: str = "ok",
              error: Optional[str] = None, values: Optional[dict[str, Any]] = None,
              scored: str = "all", choices: Optional[dict[str, str]] = None,
              **extra: Any) -> Path:
        run_dir = tmp_path / "outputs" / subdir
        run_dir.mkdir(parents=True)
        if choices is None:
            enc, dec, dyn = SWITCHES.get(row, ("mixed", "graph", "ssm"))
            choices = {"data": data, "model": "proposed", "encoder": enc, "decoder": dec,
                       "dynamics": dyn}
        doc: dict[str, Any] = {
            "status": status, "error": error, "table": table, "row": row,
            "label": f"label of {row}", "model": choices.get("model"), "choices": choices,
            "seed": seed, "scored": scored, "git_commit": "abc123",
        }
        if values is not None:
            doc["metrics"] = {data: values}
        doc.update(extra)
        (run_dir / "metrics.json").write_text(json.dumps(doc), encoding="utf-8")
        return run_dir
    return _make


@pytest.fixture
def table2_runs(tmp_path: Path, make_run: MakeRun, metrics: Metrics) -> Path:
    """A Table 2 sweep on sim_highway (+ one sim_round run) with every kind of trouble.

    - H8: 3 seeds, ADE 0.30 / 0.32 / 0.37 -> 0.33 ± 0.036 (best ADE, tied with H1)
    - H1: 1 seed, ADE 0.33 (tie), FDE 0.90 (best)
    - H2: seed 0 ok, seed 1 failed (OOM)
    - H3: only failed
    - H4: not run
    - H5: no covariance (ANLL/FNLL null); lowest MR 0.05 tied with H7
    - H6: one seed still running
    - H7: 1 seed
    - a corrupt (truncated) metrics.json
    """
    for seed, ade in enumerate((0.30, 0.32, 0.37)):
        make_run(f"multirun/h8_{seed}", row="H8", seed=seed,
                 values=metrics(ade, fde=1.0 + seed / 10, mr=0.10, apde=0.29, anll=-2.0, fnll=1.5))
    make_run("multirun/h1", row="H1", values=metrics(0.33, fde=0.90, mr=0.08, apde=0.31,
                                                    anll=-1.5, fnll=1.8))
    make_run("multirun/h2_0", row="H2", values=metrics(0.40, fde=1.20, mr=0.12, apde=0.35,
                                                      anll=-1.8, fnll=1.7))
    make_run("multirun/h2_1", row="H2", seed=1, status="failed",
             error="CUDA out of memory.\nTried to allocate 2 GiB")
    make_run("multirun/h3", row="H3", status="failed", error="loss is NaN at epoch 3")
    make_run("multirun/h5", row="H5", values=metrics(0.50, fde=1.5, mr=0.05, apde=0.45,
                                                    anll=None, fnll=None))
    make_run("multirun/h6", row="H6", status="running")
    make_run("multirun/h7", row="H7", values=metrics(0.45, fde=1.4, mr=0.05, apde=0.40,
                                                    anll=-2.5, fnll=1.6))
    make_run("multirun/round_h8", row="H8", data="sim_round",
             values=metrics(1.10, fde=3.2, mr=0.3, apde=0.6, anll=-0.4, fnll=3.1))
    broken = tmp_path / "outputs" / "multirun" / "broken"
    broken.mkdir()
    (broken / "metrics.json").write_text('{"status": "ok", "table": "tab', encoding="utf-8")
    return tmp_path / "outputs"
