"""Read run outputs (``metrics.json`` files) into a pandas DataFrame.

A run is any directory below the given roots that holds a ``metrics.json``
(written by the training code; see the run-output contract in the report
package docstring). Rows are keyed by the ``table`` and ``row`` fields of the
JSON, never by directory names, so runs may be laid out however Hydra likes.

A file that cannot be read or does not follow the contract becomes a
``failed`` run with a one-line reason: a report must never crash on one bad
run, and must never silently drop it either.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Optional, Sequence

import pandas as pd

from trajpred.ownership import owner_is_gone
from trajpred.metric_names import METRICS

METRICS_FILE = "metrics.json"
STATUSES = ("ok", "failed", "running")
SWITCH_FIELDS = ("encoder", "decoder", "dynamics")

#: Columns of :func:`collect_runs`, in order.
COLUMNS: tuple[str, ...] = (
    "run_dir", "status", "error", "table", "row", "label", "model", "seed",
    "scored", "dataset", *SWITCH_FIELDS, "git_commit", "mtime", *METRICS,
)

# When one (table, row, dataset, seed) has several runs, the sweep must treat it
# as done if any of them finished; a later failure must not undo a success.
_STATUS_RANK = {"failed": 0, "running": 1, "ok": 2}


class _Malformed(ValueError):
    """The metrics.json breaks the contract; the message says how."""


def find_metrics_files(roots: Sequence[Path | str]) -> list[Path]:
    """All ``metrics.json`` files below ``roots`` (recursively), sorted, deduplicated.

    A root may also be a ``metrics.json`` file itself. Overlapping roots are
    fine: files are deduplicated by resolved path. Symlinked directories are not
    followed, so a link loop cannot hang the report.
    """
    seen: set[Path] = set()
    found: list[Path] = []
    for root in map(Path, roots):
        if root.is_file():
            candidates = [root] if root.name == METRICS_FILE else []
        else:
            candidates = [
                Path(dirpath) / METRICS_FILE
                for dirpath, _dirs, files in os.walk(root)
                if METRICS_FILE in files
            ]
        for path in candidates:
            resolved = path.resolve()
            if resolved not in seen:
                seen.add(resolved)
                found.append(path)
    return sorted(found)


def _one_line(text: Any) -> str:
    """Collapse a message to one line (footnotes and terminals need one)."""
    return " ".join(str(text).split())


def _read_json(path: Path) -> dict[str, Any]:
    """Parse ``path`` as a JSON object, or raise :class:`_Malformed`."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise _Malformed("metrics.json is not UTF-8 text") from None
    except OSError as err:
        raise _Malformed(f"unreadable metrics.json: {err.strerror or err}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise _Malformed(
            f"corrupt metrics.json: {err.msg} (line {err.lineno}, column {err.colno})"
        ) from None
    if not isinstance(doc, dict):
        raise _Malformed(f"metrics.json holds a JSON {type(doc).__name__}, not an object")
    return doc


def _opt_str(doc: dict[str, Any], key: str) -> Optional[str]:
    """``doc[key]`` as a string, ``None`` when missing or null."""
    value = doc.get(key)
    return None if value is None else str(value)


def _seed(value: Any) -> Optional[int]:
    """The seed as an int; ``None`` when absent or not an integer."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return None


def _metric_value(dataset: str, name: str, value: Any) -> float:
    """One metric as a float (NaN when null), or raise :class:`_Malformed`."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Malformed(f"metrics.{dataset}.{name} is {value!r}, not a number or null")
    return float(value)


def _metrics_table(doc: dict[str, Any]) -> dict[str, dict[str, float]]:
    """``doc["metrics"]`` validated: dataset -> metric -> float (NaN = missing)."""
    raw = doc.get("metrics")
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise _Malformed("'metrics' is not an object of dataset -> metrics")
    table: dict[str, dict[str, float]] = {}
    for dataset, values in raw.items():
        if not isinstance(values, dict):
            raise _Malformed(f"metrics.{dataset} is not an object of metric -> value")
        # Unknown metric names are ignored: the trainer may log extras.
        table[str(dataset)] = {m: _metric_value(dataset, m, values.get(m)) for m in METRICS}
    return table


def parse_run(path: Path) -> list[dict[str, Any]]:
    """Records (one per dataset) for the run whose ``metrics.json`` is ``path``.

    Never raises for a bad file: it yields one ``failed`` record carrying the
    reason and whatever identifying fields could be read.
    """
    base: dict[str, Any] = {col: None for col in COLUMNS}
    base["run_dir"] = str(path.parent)
    try:
        base["mtime"] = path.stat().st_mtime
    except OSError:
        pass
    base.update({m: math.nan for m in METRICS})
    try:
        doc = _read_json(path)
    except _Malformed as err:
        return [{**base, "status": "failed", "error": _one_line(err)}]

    choices = doc.get("choices") if isinstance(doc.get("choices"), dict) else {}
    base.update(
        table=_opt_str(doc, "table"),
        row=_opt_str(doc, "row"),
        label=_opt_str(doc, "label"),
        model=_opt_str(doc, "model") or _opt_str(choices, "model"),
        seed=_seed(doc.get("seed")),
        scored=_opt_str(doc, "scored"),
        git_commit=_opt_str(doc, "git_commit"),
        **{field: _opt_str(choices, field) for field in SWITCH_FIELDS},
    )
    status = doc.get("status")
    error = doc.get("error")
    if status not in STATUSES:
        status, error = "failed", f"unknown status {status!r} in metrics.json"
    elif status == "running" and owner_is_gone(doc.get("pid"), doc.get("host")):
        status, error = "failed", f"killed: its process {doc.get('pid')} on {doc.get('host')} is gone"
    try:
        metrics = _metrics_table(doc)
    except _Malformed as err:
        status, error, metrics = "failed", f"malformed metrics.json: {err}", {}
    if status == "ok" and not metrics:
        status, error = "failed", "status is 'ok' but metrics.json has no metrics"
    if status == "failed":
        error = _one_line(error) if error else "failed (no error message recorded)"
    else:
        error = None
    base.update(status=status, error=error)

    if not metrics:
        # No per-dataset numbers (failed or still running): fall back on the
        # configured data set so the run still lands in the right block.
        return [{**base, "dataset": _opt_str(choices, "data")}]
    return [{**base, "dataset": ds, **values} for ds, values in metrics.items()]


def collect_runs(roots: Sequence[Path | str]) -> pd.DataFrame:
    """One row per (run, dataset) for every ``metrics.json`` below ``roots``.

    Columns: :data:`COLUMNS` — ``run_dir, status, error, table, row, label,
    model, seed, scored, dataset, encoder, decoder, dynamics, git_commit,
    mtime`` and the six metrics (float, NaN = not available). ``seed`` is a
    nullable integer. A run without metrics (failed / running) gives one row
    whose ``dataset`` is its configured ``choices.data`` (or missing).
    """
    records = [rec for path in find_metrics_files(roots) for rec in parse_run(path)]
    frame = pd.DataFrame.from_records(records, columns=list(COLUMNS))
    frame["seed"] = frame["seed"].astype("Int64")
    frame["mtime"] = frame["mtime"].astype("float64")
    for metric in METRICS:
        frame[metric] = frame[metric].astype("float64")
    return frame


RunKey = tuple[str, str, Optional[str], Optional[int]]


def _na_to_none(value: Any) -> Any:
    """pandas missing markers (NaN, NA) -> ``None``, for plain-Python keys."""
    return None if value is None or pd.isna(value) else value


def status_of_runs(roots: Sequence[Path | str]) -> dict[RunKey, str]:
    """``(table, row, dataset, seed) -> status`` for the runs below ``roots``.

    Meant for the sweep to skip finished work on restart. Where one key has
    several runs the best status wins (ok > running > failed). Runs that name
    no table or row (including unreadable files) cannot be keyed and are left
    out, so the sweep will simply run them again. Note that a run killed
    without a chance to write a final status stays ``running``.
    """
    frame = collect_runs(roots)
    result: dict[RunKey, str] = {}
    for rec in frame.itertuples(index=False):
        table, row = _na_to_none(rec.table), _na_to_none(rec.row)
        if table is None or row is None:
            continue
        seed = _na_to_none(rec.seed)
        key: RunKey = (table, row, _na_to_none(rec.dataset), None if seed is None else int(seed))
        old = result.get(key)
        if old is None or _STATUS_RANK[rec.status] > _STATUS_RANK[old]:
            result[key] = rec.status
    return result
