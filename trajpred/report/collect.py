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

import math
import os
from pathlib import Path
from typing import Any, Optional, Sequence

import pandas as pd

from trajpred.metric_names import METRICS
from trajpred.registry import PART_GROUPS as SWITCH_FIELDS
from trajpred.runs.record import CONFIG_FILE, METRICS_FILE, RunRecord
from trajpred.runs.supersede import is_superseded
from trajpred.run_settings import protocol_of

#: Columns of :func:`collect_runs`, in order.
COLUMNS: tuple[str, ...] = (
    "run_dir", "status", "error", "table", "row", "label", "model", "seed",
    "scored", "protocol", "dataset", *SWITCH_FIELDS, "git_commit", "mtime", *METRICS,
)

# When one (table, row, dataset, seed) has several runs, the sweep must treat it
# as done if any of them finished; a later failure must not undo a success.
_STATUS_RANK = {"failed": 0, "running": 1, "ok": 2}


def find_metrics_files(roots: Sequence[Path | str]) -> list[Path]:
    """All ``metrics.json`` files below ``roots`` (recursively), sorted, deduplicated.

    A root may also be a ``metrics.json`` file itself. Overlapping roots are
    fine: files are deduplicated by resolved path. Symlinked directories are not
    followed, so a link loop cannot hang the report. Records a later run of the
    same directory superseded (:mod:`trajpred.runs.supersede`) are skipped
    below a root; a root that is one is read.
    """
    seen: set[Path] = set()
    found: list[Path] = []
    for root in map(Path, roots):
        if root.is_file():
            candidates = [root] if root.name == METRICS_FILE else []
        else:
            candidates = []
            for dirpath, dirs, files in os.walk(root):
                dirs[:] = [d for d in dirs if not is_superseded(d)]
                if METRICS_FILE in files:
                    candidates.append(Path(dirpath) / METRICS_FILE)
        for path in candidates:
            resolved = path.resolve()
            if resolved not in seen:
                seen.add(resolved)
                found.append(path)
    return sorted(found)


def parse_run(path: Path, *, protocol: bool = True) -> list[dict[str, Any]]:
    """Records (one per dataset) for the run whose ``metrics.json`` is ``path``.

    Never raises for a bad file (see :meth:`~trajpred.runs.record.RunRecord.read`):
    it yields one ``failed`` record carrying the reason and whatever
    identifying fields could be read.
    """
    base: dict[str, Any] = {col: None for col in COLUMNS}
    base["run_dir"] = str(path.parent)
    try:
        base["mtime"] = path.stat().st_mtime
    except OSError:
        pass
    record = RunRecord.read(path)
    base["protocol"] = protocol_of(path.parent / CONFIG_FILE) if protocol else ""
    base.update(
        status=record.status, error=record.error, table=record.table, row=record.row, label=record.label,
        model=record.model, seed=record.seed, scored=record.scored, git_commit=record.git_commit,
        **{f: record.choices.get(f) for f in SWITCH_FIELDS},
    )
    if not record.metrics:
        # No per-dataset numbers (failed or still running): fall back on the
        # configured data set so the run still lands in the right block.
        return [{**base, "dataset": record.choices.get("data"), **{m: math.nan for m in METRICS}}]
    return [{**base, "dataset": ds, **{m: math.nan if v is None else v for m, v in values.items()}}
            for ds, values in record.metrics.items()]


def collect_runs(roots: Sequence[Path | str], *, protocols: bool = True) -> pd.DataFrame:
    """One row per (run, dataset) for every ``metrics.json`` below ``roots``.

    Columns: :data:`COLUMNS` — ``run_dir, status, error, table, row, label,
    model, seed, scored, protocol, dataset, encoder, decoder, dynamics,
    git_commit, mtime`` and the six metrics (float, NaN = not available).
    ``seed`` is a nullable integer. ``protocol`` is
    :func:`~trajpred.run_settings.protocol_of` of the run's ``config.yaml``
    (``""``: the defaults, and always with ``protocols=False``, which reads no
    config). A run without metrics (failed / running) gives one row whose
    ``dataset`` is its configured ``choices.data`` (or missing).
    """
    records = [rec for path in find_metrics_files(roots) for rec in parse_run(path, protocol=protocols)]
    frame = pd.DataFrame.from_records(records, columns=list(COLUMNS))
    frame["seed"] = frame["seed"].astype("Int64")
    frame["mtime"] = frame["mtime"].astype("float64")
    for metric in METRICS:
        frame[metric] = frame[metric].astype("float64")
    return frame


#: How a row's line names the runs of the default protocol when its runs span several.
DEFAULT_PROTOCOL = "the defaults"


def split_by_protocol(runs: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """One row's runs, one part per protocol (:func:`~trajpred.run_settings.protocol_of`).

    ``[("", runs)]`` when they share one; else ``(name, part)`` per protocol,
    sorted, the defaults named :data:`DEFAULT_PROTOCOL`. A report shows each
    part as its own line, since one mean over runs trained or validated under
    different rules (say, raw weights and their average) is no one's number,
    and a newest-run-per-seed rule would silently show only one rule's runs.
    """
    protocols = runs["protocol"].fillna("")
    found = sorted(set(protocols))
    if len(found) <= 1:
        return [("", runs)]
    return [(p or DEFAULT_PROTOCOL, runs[protocols == p]) for p in found]


def protocol_label(label: str, protocol: str) -> str:
    """A report line's label for one part of :func:`split_by_protocol`: ``label [protocol]``, or ``label`` unsplit."""
    return f"{label} [{protocol}]" if protocol else label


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
    frame = collect_runs(roots, protocols=False)  # the keys and statuses only: no run's config.yaml is read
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
