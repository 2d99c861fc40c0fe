"""A finished run is never overwritten: before its directory trains again, its files move aside.

A restartable sweep trains a finished run again when the settings it asks
for differ from the ones the run finished under (:func:`trajpred.run_settings.changed_settings`).
It trains in the same directory (the sweep's layout is ``<dataset>/<row>/seed<N>``),
so the earlier record, its config, logs and checkpoints would be overwritten.
:func:`set_aside` moves them into a sibling directory named
``seed<N>.superseded-<when it finished>``, which every reader of records
(:func:`trajpred.report.collect.find_metrics_files`) skips below its roots:
the earlier result stays on disk for whoever wants it, and no table counts it
beside, or instead of, the new one.
"""
from __future__ import annotations

import os
import time
from collections.abc import Iterable
from pathlib import Path

from trajpred.runs.record import METRICS_FILE

#: Between a run directory's name and the time its superseded record finished.
SUPERSEDED = ".superseded-"


def is_superseded(name: str) -> bool:
    """Whether a directory name is one :func:`set_aside` made."""
    return SUPERSEDED in name


def _free_name(run_dir: Path) -> Path:
    record = run_dir / METRICS_FILE
    finished = record.stat().st_mtime if record.exists() else time.time()
    stem = f"{run_dir.name}{SUPERSEDED}{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime(finished))}"
    aside, n = run_dir.parent / stem, 1
    while aside.exists():
        n += 1
        aside = run_dir.parent / f"{stem}-{n}"
    return aside


def set_aside(run_dir: Path, *, leave: Iterable[str] = ()) -> Path | None:
    """Move every entry of ``run_dir`` but ``leave`` into a fresh sibling ``<name>.superseded-<UTC time>``.

    The time is when the record (``metrics.json``) was last written, so the
    name says which result it holds. Each entry is renamed (same file system,
    nothing copied): an interruption leaves every file either here or there.

    Args:
        run_dir: the run directory whose record is superseded.
        leave: names that stay: files the new run already holds open (its lock,
            Hydra's ``.hydra`` and job log, written before the task starts).

    Returns:
        The directory the entries went to, or ``None`` when there was nothing to move.
    """
    run_dir = Path(run_dir)
    keep = set(leave)
    entries = sorted(p for p in run_dir.iterdir() if p.name not in keep) if run_dir.is_dir() else []
    if not entries:
        return None
    aside = _free_name(run_dir)
    aside.mkdir()
    for path in entries:
        os.rename(path, aside / path.name)
    return aside
