"""Shared steps that turn validated columns into a canonical :class:`Recording`.

Both readers (levelX, INTERACTION) use these: class-label mapping, the sort
and consecutive-frame check, per-track spans, per-track finite differences
and the final frames with exact :data:`TRACK_COLUMNS` / :data:`AGENT_COLUMNS`
dtypes. All work on whole arrays; rows are assumed grouped by dense track
index where a function says so.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.recording import AGENT_COLUMNS, CLASS_ALIASES, TRACK_COLUMNS
from trajpred.errors import DataError

from .csvio import file_line

#: Below this speed (m/s) a velocity direction is noise, not a heading.
MIN_HEADING_SPEED = 0.1


def canonical_classes(labels: np.ndarray, *, path: Path, column: str) -> np.ndarray:
    """Map a file's class labels through :data:`CLASS_ALIASES` (case-insensitive).

    Args:
        labels: [R] object array of stripped labels, row ``i`` = file line ``i + 2``.
        path: the file (for errors).
        column: the label column's name (for errors).

    Returns:
        [R] object array of canonical class names.

    Raises:
        DataError: at the first row whose label is not a known alias.
    """
    # Map the few distinct labels, not every row.
    unique, inverse = np.unique(labels.astype(str), return_inverse=True)
    mapped = np.array([CLASS_ALIASES.get(label.lower()) for label in unique], dtype=object)
    unknown = np.array([m is None for m in mapped], dtype=bool)
    if unknown.any():
        row = int(np.flatnonzero(unknown[inverse])[0])
        valid = ", ".join(sorted(CLASS_ALIASES))
        raise DataError(
            f"{path}: column {column!r}, line {file_line(row)}: unknown class {str(labels[row])!r}; "
            f"valid labels (case-insensitive): {valid}"
        )
    return mapped[inverse]


def sort_and_check_frames(
    track: np.ndarray,
    frame: np.ndarray,
    *,
    lines: np.ndarray,
    track_ids: Sequence[str],
    track_paths: Sequence[str | Path],
) -> np.ndarray:
    """Order rows by (track, frame) and require consecutive frames per track.

    Args:
        track: [R] int64 dense track index per row.
        frame: [R] int64 frame per row.
        lines: [R] file line of each row (for errors).
        track_ids: source id of each dense track (for errors).
        track_paths: file each dense track was read from (for errors).

    Returns:
        [R] permutation that sorts the rows by track, then frame.

    Raises:
        DataError: a track with a repeated frame or a gap between frames.
    """
    order = np.lexsort((frame, track))
    t, f = track[order], frame[order]
    same = t[1:] == t[:-1]
    step = f[1:] - f[:-1]
    bad = same & (step != 1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        k = int(t[i])
        a, b = int(lines[order[i]]), int(lines[order[i + 1]])
        what = (
            f"frame {int(f[i])} appears twice (lines {a} and {b})"
            if step[i] == 0
            else f"frames jump from {int(f[i])} to {int(f[i + 1])} (lines {a} and {b})"
        )
        raise DataError(
            f"{track_paths[k]}: track id {track_ids[k]!r}: {what}; "
            "expected consecutive frames from a track's first to its last frame"
        )
    return order


def track_spans(track: np.ndarray, frame: np.ndarray, n_tracks: int) -> tuple[np.ndarray, ...]:
    """Row count and first/last frame of each dense track.

    Args:
        track: [R] int64, sorted (rows grouped by track, frames ascending).
        frame: [R] int64 in the same order.
        n_tracks: number of dense tracks.

    Returns:
        ``(count, first, last)``, each [n_tracks] int64; first/last are -1 for
        a track without rows.
    """
    count = np.bincount(track, minlength=n_tracks).astype(np.int64)
    end = np.cumsum(count)
    start = end - count
    present = count > 0
    first = np.full(n_tracks, -1, dtype=np.int64)
    last = np.full(n_tracks, -1, dtype=np.int64)
    first[present] = frame[start[present]]
    last[present] = frame[end[present] - 1]
    return count, first, last


def per_track_gradient(values: np.ndarray, track: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative within each track, like ``np.gradient`` on each block.

    Central differences inside a track, one-sided at its first and last row,
    0 for a single-row track; never across two tracks.

    Args:
        values: [R] float64 signal, rows grouped by track with consecutive frames.
        track: [R] int64 dense track index (sorted).
        dt: seconds per frame.

    Returns:
        [R] float64 derivative (units of ``values`` per second).
    """
    n = len(values)
    if n == 0:
        return np.zeros(0, dtype=np.float64)
    first = np.ones(n, dtype=bool)
    first[1:] = track[1:] != track[:-1]
    last = np.ones(n, dtype=bool)
    last[:-1] = track[1:] != track[:-1]
    idx = np.arange(n)
    # Neighbour indices clamped to the track: at an end the row itself.
    nxt = np.where(last, idx, idx + 1)
    prv = np.where(first, idx, idx - 1)
    span = (nxt - prv).astype(np.float64)
    out = np.zeros(n, dtype=np.float64)
    moving = span > 0  # single-row tracks have span 0 -> derivative 0
    out[moving] = (values[nxt[moving]] - values[prv[moving]]) / (span[moving] * dt)
    return out


def per_track_backward_difference(values: np.ndarray, track: np.ndarray, dt: float, *, skip: int = 1) -> np.ndarray:
    """Causal time derivative within each track: ``(v[i] - v[i-1]) / dt``.

    Reads only the row itself and the one before it, never a later row, so a
    derived feature at step t depends on steps <= t only (central differences
    read t+1: Trajectron-plus-plus issue #40). The first ``skip`` rows of each
    track, where the difference would reach before the track's start (or, for
    a second derivative, through a first row that had none), are 0.

    Args:
        values: [R] float64 signal, rows grouped by track with consecutive frames.
        track: [R] int64 dense track index (sorted).
        dt: seconds per frame.
        skip: leading rows per track set to 0 (1 for a velocity, 2 for an
            acceleration from backward-differenced velocities).

    Returns:
        [R] float64 derivative (units of ``values`` per second).
    """
    n = len(values)
    out = np.zeros(n, dtype=np.float64)
    if n == 0:
        return out
    start = np.flatnonzero(np.r_[True, track[1:] != track[:-1]])
    rank = np.arange(n) - np.repeat(start, np.diff(np.r_[start, n]))  # row's position in its track
    ok = rank >= skip
    idx = np.flatnonzero(ok)
    out[idx] = (values[idx] - values[idx - 1]) / dt
    return out


def velocity_heading(vx: np.ndarray, vy: np.ndarray, track: np.ndarray, *, causal: bool = False) -> np.ndarray:
    """atan2(vy, vx); slow rows take the track's last moving heading, else 0.

    Args:
        vx, vy: [R] velocities, rows grouped by track with frames ascending.
        track: [R] dense track index.
        causal: if False, slow rows before a track's first moving row take that
            first moving heading (a later row); if True they are 0, so heading
            at a step reads no later step.
    """
    moving = np.hypot(vx, vy) >= MIN_HEADING_SPEED
    heading = pd.Series(np.where(moving, np.arctan2(vy, vx), np.nan))
    heading = heading.groupby(track).ffill()
    if not causal:
        heading = heading.groupby(track).bfill()
    return heading.fillna(0.0).to_numpy()


def tracks_frame(**columns: np.ndarray) -> pd.DataFrame:
    """Canonical ``Recording.tracks``: exactly :data:`TRACK_COLUMNS`, in order and dtype."""
    return pd.DataFrame(
        {name: np.asarray(columns[name]).astype(dtype) for name, dtype in TRACK_COLUMNS.items()}
    )


def agents_frame(**columns: np.ndarray) -> pd.DataFrame:
    """Canonical ``Recording.agents``: exactly :data:`AGENT_COLUMNS`, in order and dtype.

    ``object`` columns are built as numpy object arrays of ``str`` explicitly:
    pandas >= 3 would otherwise infer its own string dtype.
    """
    data = {}
    for name, dtype in AGENT_COLUMNS.items():
        values = np.asarray(columns[name])
        data[name] = (
            pd.Series(values.astype(str).astype(object), dtype=object)
            if dtype == "object"
            else values.astype(dtype)
        )
    return pd.DataFrame(data)


def require_rows(n_rows: int, *, path: Path, what: str) -> None:
    """Raise when a recording has no track rows."""
    if n_rows == 0:
        raise DataError(f"{path}: no data rows ({what}); expected at least one track row")


#: Row pairs slower than this (m/s) are left out of the rate check: there position noise dominates.
RATE_CHECK_MIN_SPEED = 1.0
#: Fewer usable row pairs than this and the rate check has too little motion to judge.
RATE_CHECK_MIN_PAIRS = 20
#: Stated and motion-implied frame rates may differ by this factor (either way) before a file is refused.
RATE_TOLERANCE = 1.5


def motion_frame_rate(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, track: np.ndarray,
                      frame: np.ndarray) -> float | None:
    """Frames per second at which the positions advance as the velocity columns say.

    For consecutive frames of one track, ``mean speed / step length`` is
    ``1 / dt``; the median over moving row pairs is robust to a few jumps.

    Args:
        x, y: [R] positions (m); vx, vy: [R] velocities (m/s).
        track, frame: [R] dense track index and frame number, rows grouped by
            track in frame order.

    Returns:
        The implied rate in Hz, or None where fewer than
        :data:`RATE_CHECK_MIN_PAIRS` row pairs move.
    """
    if len(x) < 2:
        return None
    pair = (track[1:] == track[:-1]) & (np.diff(frame) == 1)
    speed = np.hypot(vx, vy)
    mean_speed = 0.5 * (speed[1:] + speed[:-1])
    step = np.hypot(np.diff(x), np.diff(y))
    keep = pair & (mean_speed > RATE_CHECK_MIN_SPEED) & (step > 0)
    if keep.sum() < RATE_CHECK_MIN_PAIRS:
        return None
    return float(np.median(mean_speed[keep] / step[keep]))


def check_frame_rate(rate: float, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray,
                     track: np.ndarray, frame: np.ndarray, *, path: Path | str, stated_by: str) -> None:
    """Refuse a recording whose stated frame rate disagrees with its own motion.

    A wrong rate (a 25 Hz file labelled 50 Hz with its duration halved, or
    doubled timestamps) passes every per-column check, yet scales every
    velocity the model sees and every horizon it predicts.

    Raises:
        DataError: naming the file, the stated and the implied rate.
    """
    implied = motion_frame_rate(x, y, vx, vy, track, frame)
    if implied is None or 1 / RATE_TOLERANCE <= implied / rate <= RATE_TOLERANCE:
        return
    raise DataError(
        f"{path}: {stated_by} gives {rate:g} Hz, but the positions advance as the velocity columns say "
        f"at {implied:.3g} Hz; the frame rate, the frame numbers or the velocities are wrong"
    )
