"""The run record: ``metrics.json``, the one file every report, sweep and tool reads.

One writer (:meth:`RunRecord.write`, atomic) and one reader
(:meth:`RunRecord.read`). The reader never raises for a bad file: a report
must neither crash on one broken run nor drop it silently, so whatever breaks
the schema becomes a ``failed`` record carrying a one-line reason, with every
identifying field that could still be read.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trajpred.atomic import write_json_atomic
from trajpred.metric_names import METRICS
from trajpred.ownership import exclusive, owner_is_gone

METRICS_FILE = "metrics.json"
#: The run's fully resolved config, written beside the record.
CONFIG_FILE = "config.yaml"
#: Held in a run directory while a process runs there (:func:`trajpred.ownership.exclusive`).
RUN_LOCK = ".run.lock"
STATUSES = ("ok", "failed", "running")


def hold_run_dir(run_dir: Path):
    """Hold ``run_dir``'s :data:`RUN_LOCK` for a block, or refuse at once (:func:`trajpred.ownership.exclusive`).

    One process at a time works in a run directory: two would interleave
    Lightning's CSV logs and overwrite each other's record.
    """
    return exclusive(Path(run_dir) / RUN_LOCK, busy=f"{run_dir}: another process is running this configuration here")


class _Malformed(ValueError):
    """The file breaks the schema; the message says how."""


@dataclass
class RunRecord:
    """What one run computed and under which registry labels (the ``metrics.json`` schema).

    Attributes:
        status: ``"ok"``, ``"failed"`` or ``"running"``.
        error: one line when failed, else ``None``.
        table, row, label: registry labels (``conf/experiment``); reports key rows by them.
        model: the model option; choices: Hydra's group choices (data, encoder, ...).
        seed, scored: the seed, and which agents were scored (``"all"`` / ``"target"``).
        git_commit: the code it ran (``+dirty`` for uncommitted changes).
        metrics: dataset -> metric -> value (``None``: not available, e.g. the NLLs of a point predictor).
        best_val_ADE: the best checkpoint's validation ADE (a search objective; never the test split).
        pid, host: who runs it, so a killed run (process gone) reads as failed.
        rescored: set by ``trajpred rescore``: the previous metrics and the commit that rescored them.
    """

    status: str = "running"
    error: str | None = None
    table: str | None = None
    row: str | None = None
    label: str | None = None
    model: str | None = None
    choices: dict[str, str] = field(default_factory=dict)
    seed: int | None = None
    scored: str | None = None
    git_commit: str | None = None
    metrics: dict[str, dict[str, float | None]] = field(default_factory=dict)
    best_val_ADE: float | None = None
    pid: int | None = None
    host: str | None = None
    rescored: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        doc = dataclasses.asdict(self)
        if doc["rescored"] is None:
            del doc["rescored"]  # only rescored runs carry it
        return doc

    def write(self, run_dir: str | Path) -> Path:
        """Write ``run_dir/metrics.json`` atomically."""
        path = Path(run_dir) / METRICS_FILE
        write_json_atomic(path, self.to_json())
        return path

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @classmethod
    def read(cls, run_dir: str | Path) -> RunRecord:
        """The record of ``run_dir`` (or of a ``metrics.json`` path); never raises.

        A missing, unreadable, non-UTF-8 or non-object file, a field of the
        wrong type or an unknown status gives ``status="failed"`` with the
        reason in ``error``; a ``running`` record whose process is gone is
        ``failed`` ("killed: ...").
        """
        path = Path(run_dir)
        path = path if path.name == METRICS_FILE and not path.is_dir() else path / METRICS_FILE
        try:
            doc = _read_json(path)
        except _Malformed as err:
            return cls(status="failed", error=_one_line(err))
        return cls.from_json(doc)

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> RunRecord:
        """A record from a parsed ``metrics.json`` object, schema breaks as ``failed`` (see :meth:`read`)."""
        choices = doc.get("choices") if isinstance(doc.get("choices"), dict) else {}
        record = cls(
            table=_opt_str(doc, "table"), row=_opt_str(doc, "row"), label=_opt_str(doc, "label"),
            model=_opt_str(doc, "model") or _opt_str(choices, "model"),
            choices={str(k): str(v) for k, v in choices.items() if v is not None},
            seed=_seed(doc.get("seed")), scored=_opt_str(doc, "scored"), git_commit=_opt_str(doc, "git_commit"),
            best_val_ADE=_number_or_none(doc.get("best_val_ADE")),
            pid=doc.get("pid") if isinstance(doc.get("pid"), int) else None, host=_opt_str(doc, "host"),
            rescored=doc.get("rescored") if isinstance(doc.get("rescored"), dict) else None,
        )
        status, error = doc.get("status"), doc.get("error")
        if status not in STATUSES:
            status, error = "failed", f"unknown status {status!r} in {METRICS_FILE}"
        elif status == "running" and owner_is_gone(doc.get("pid"), doc.get("host")):
            status, error = "failed", f"killed: its process {doc.get('pid')} on {doc.get('host')} is gone"
        try:
            record.metrics = _metrics_table(doc)
        except _Malformed as err:
            status, error = "failed", f"malformed {METRICS_FILE}: {err}"
        if status == "ok" and not record.metrics:
            status, error = "failed", f"status is 'ok' but {METRICS_FILE} has no metrics"
        record.status = status
        record.error = (_one_line(error) if error else "failed (no error message recorded)") if status == "failed" else None
        return record


def _one_line(text: Any) -> str:
    """Collapse a message to one line (footnotes and terminals need one)."""
    return " ".join(str(text).split())


def _read_json(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise _Malformed(f"{METRICS_FILE} is not UTF-8 text") from None
    except FileNotFoundError:
        raise _Malformed(f"no {METRICS_FILE}") from None
    except OSError as err:
        raise _Malformed(f"unreadable {METRICS_FILE}: {err.strerror or err}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise _Malformed(f"corrupt {METRICS_FILE}: {err.msg} (line {err.lineno}, column {err.colno})") from None
    if not isinstance(doc, dict):
        raise _Malformed(f"{METRICS_FILE} holds a JSON {type(doc).__name__}, not an object")
    return doc


def _opt_str(doc: dict[str, Any], key: str) -> str | None:
    value = doc.get(key)
    return None if value is None else str(value)


def _seed(value: Any) -> int | None:
    """The seed as an int; ``None`` when absent or not an integer."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return None


def _number_or_none(value: Any) -> float | None:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _metric_value(dataset: str, name: str, value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Malformed(f"metrics.{dataset}.{name} is {value!r}, not a number or null")
    return float(value)


def _metrics_table(doc: dict[str, Any]) -> dict[str, dict[str, float | None]]:
    """``doc["metrics"]`` validated: dataset -> metric -> float or None (unknown metric names are dropped)."""
    raw = doc.get("metrics")
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise _Malformed("'metrics' is not an object of dataset -> metrics")
    table: dict[str, dict[str, float | None]] = {}
    for dataset, values in raw.items():
        if not isinstance(values, dict):
            raise _Malformed(f"metrics.{dataset} is not an object of metric -> value")
        table[str(dataset)] = {m: _metric_value(dataset, m, values.get(m)) for m in METRICS}
    return table
