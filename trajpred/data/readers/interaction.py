"""INTERACTION dataset reader (``vehicle_tracks_XXX.csv`` + optional pedestrians).

A recording is one ``XXX`` in one folder: ``vehicle_tracks_XXX.csv`` (required)
merged with ``pedestrian_tracks_XXX.csv`` (optional, same folder). Its name is
the folder relative to ``raw_dir`` plus ``XXX`` (``"DR_USA_Roundabout_FT/000"``,
or ``"000"`` for files directly in ``raw_dir``).

Conversions to the canonical :class:`Recording`:

- dense ``track``: vehicles first, then pedestrians, each in natural id order
  (``1, 2, 10``; ``P1, P2, P10``); ``agents.track_id`` keeps the id string.
- frame rate: inferred from ``timestamp_ms`` vs ``frame_id`` (one fixed step
  per frame across all rows of both files; INTERACTION is 10 Hz).
- ax, ay: finite differences of vx, vy within each track (central inside,
  one-sided at the ends, 0 for a one-row track).
- heading: vehicles ``psi_rad``; pedestrians atan2(vy, vx), and below
  0.1 m/s the last (else next) moving heading of the same track, 0 if the
  track never moves.
- pedestrians have no size columns: width = length = 0.5 m
  (:data:`PEDESTRIAN_WIDTH`, :data:`PEDESTRIAN_LENGTH`).
- lane = -1, driving_direction = 0, num_lane_changes = 0, location = 0.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.recording import PEDESTRIAN_LENGTH, PEDESTRIAN_WIDTH, Recording
from trajpred.errors import DataError

from .assemble import (
    agents_frame,
    canonical_classes,
    check_frame_rate,
    per_track_gradient,
    require_rows,
    sort_and_check_frames,
    track_spans,
    tracks_frame,
    velocity_heading,
)
from .bounds import bounds
from .csvio import FIRST_DATA_LINE, read_table

VEHICLE_FILE = "vehicle_tracks_{stem}.csv"
PEDESTRIAN_FILE = "pedestrian_tracks_{stem}.csv"
VEHICLE_HEADER: tuple[str, ...] = (
    "track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy", "psi_rad", "length", "width",
)  # fmt: skip
PEDESTRIAN_HEADER: tuple[str, ...] = (
    "track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy",
)  # fmt: skip


_VEHICLE_NAME = re.compile(r"^vehicle_tracks_(?P<stem>.+)\.csv$")


def discover(raw_dir: Path) -> list[str]:
    """Recording names of all ``vehicle_tracks_XXX.csv`` under ``raw_dir`` (recursive), sorted."""
    names = []
    for path in raw_dir.rglob("vehicle_tracks_*.csv"):
        match = _VEHICLE_NAME.match(path.name)
        if match and path.is_file():
            folder = path.parent.relative_to(raw_dir).as_posix()
            names.append(match["stem"] if folder == "." else f"{folder}/{match['stem']}")
    return sorted(names)


def _natural_key(track_id: str) -> tuple:
    """Sort key that orders ``P2`` before ``P10`` and ``2`` before ``10``."""
    parts = (p for p in re.split(r"(\d+)", track_id) if p)
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in parts)


def read_interaction_recording(raw_dir: str | Path, name: str) -> Recording:
    """Read INTERACTION recording ``name`` from ``raw_dir``.

    Args:
        raw_dir: root folder the name is relative to.
        name: ``"<folder>/<XXX>"`` or ``"<XXX>"`` (see :func:`discover`).

    Returns:
        The canonical :class:`Recording` (tracks sorted by track, frame).

    Raises:
        DataError: vehicle file missing, a file malformed, an id in both files,
            a gap in a track's frames, inconsistent timestamps, no rows.
    """
    raw_dir = Path(raw_dir)
    folder_name, _, stem = name.rpartition("/")
    folder = raw_dir / folder_name if folder_name else raw_dir
    vehicle_path = folder / VEHICLE_FILE.format(stem=stem)
    pedestrian_path = folder / PEDESTRIAN_FILE.format(stem=stem)
    if not vehicle_path.is_file():
        raise DataError(
            f"interaction recording {name!r}: missing file {vehicle_path.name} in {folder} "
            f"(expected vehicle_tracks_{stem}.csv, optionally with pedestrian_tracks_{stem}.csv)"
        )
    parts = [_read_vehicles(vehicle_path)]
    if pedestrian_path.is_file():
        parts.append(_read_pedestrians(pedestrian_path))
    paths = [vehicle_path, pedestrian_path]
    require_rows(sum(len(p) for p in parts), path=vehicle_path, what="empty recording")

    track_ids = _dense_ids(parts, paths)
    rows = pd.concat(parts, ignore_index=True)
    track = pd.Index(track_ids).get_indexer(rows["track_id"].to_numpy()).astype(np.int64)
    frame = rows["frame_id"].to_numpy()
    file_of_track = np.zeros(len(track_ids), dtype=np.int64)
    file_of_track[track] = rows["file"].to_numpy()
    order = sort_and_check_frames(
        track,
        frame,
        lines=rows["line"].to_numpy(),
        track_ids=track_ids,
        track_paths=[paths[i] for i in file_of_track],
    )
    rows = rows.iloc[order].reset_index(drop=True)
    track, frame = track[order], frame[order]
    step_ms = _infer_step_ms(rows, track, frame, paths)
    dt = step_ms / 1000.0

    vx, vy = rows["vx"].to_numpy(), rows["vy"].to_numpy()
    check_frame_rate(1000.0 / step_ms, rows["x"].to_numpy(), rows["y"].to_numpy(), vx, vy, track, frame,
                     path=vehicle_path, stated_by="column 'timestamp_ms' (per frame_id)")
    pedestrian = rows["file"].to_numpy() == 1
    heading = rows["psi_rad"].to_numpy().copy()
    if pedestrian.any():
        heading[pedestrian] = velocity_heading(vx[pedestrian], vy[pedestrian], track[pedestrian])

    count, _, _ = track_spans(track, frame, len(track_ids))
    first_row = np.cumsum(count) - count  # every dense track has >= 1 row
    return Recording(
        source="interaction",
        name=name,
        frame_rate=1000.0 / step_ms,
        location=0,
        tracks=tracks_frame(
            track=track,
            frame=frame,
            x=rows["x"].to_numpy(),
            y=rows["y"].to_numpy(),
            vx=vx,
            vy=vy,
            ax=per_track_gradient(vx, track, dt),
            ay=per_track_gradient(vy, track, dt),
            heading=heading,
            lane=np.full(len(rows), -1, dtype=np.int64),
        ),
        agents=agents_frame(
            track_id=np.asarray(track_ids, dtype=object),
            cls=rows["cls"].to_numpy()[first_row],
            width=rows["width"].to_numpy()[first_row],
            length=rows["length"].to_numpy()[first_row],
            driving_direction=np.zeros(len(track_ids), dtype=np.int64),
            num_lane_changes=np.zeros(len(track_ids), dtype=np.int64),
        ),
        path=str(vehicle_path),
    )


def _read_vehicles(path: Path) -> pd.DataFrame:
    """Validated vehicle rows with ``cls``, ``file`` (0) and ``line`` columns."""
    table = read_table(
        path,
        expected_header=VEHICLE_HEADER,
        integer=("frame_id",),
        numeric=("timestamp_ms", "x", "y", "vx", "vy", "psi_rad", "length", "width"),
        text=("track_id", "agent_type"),
        bounds=bounds(position=("x", "y"), speed=("vx", "vy"), size=("length", "width")),
    )
    return _with_provenance(table, path=path, file=0)


def _read_pedestrians(path: Path) -> pd.DataFrame:
    """Validated pedestrian rows, sized by the defaults, heading filled later."""
    table = read_table(
        path,
        expected_header=PEDESTRIAN_HEADER,
        integer=("frame_id",),
        numeric=("timestamp_ms", "x", "y", "vx", "vy"),
        text=("track_id", "agent_type"),
        bounds=bounds(position=("x", "y"), speed=("vx", "vy")),
    )
    table["psi_rad"] = np.nan
    table["length"] = PEDESTRIAN_LENGTH
    table["width"] = PEDESTRIAN_WIDTH
    return _with_provenance(table, path=path, file=1)


def _with_provenance(table: pd.DataFrame, *, path: Path, file: int) -> pd.DataFrame:
    """Add canonical class, source-file index and file line to each row."""
    classes = canonical_classes(table["agent_type"].to_numpy(), path=path, column="agent_type")
    table["cls"] = pd.Series(classes, dtype=object)
    table["file"] = np.int64(file)
    table["line"] = np.arange(len(table), dtype=np.int64) + FIRST_DATA_LINE
    return table


def _dense_ids(parts: list[pd.DataFrame], paths: list[Path]) -> list[str]:
    """Track ids in dense order: vehicles, then pedestrians, each natural-sorted."""
    per_file = [sorted(pd.unique(p["track_id"].to_numpy()), key=_natural_key) for p in parts]
    if len(per_file) == 2:
        both = set(per_file[0]) & set(per_file[1])
        if both:
            clash = min(both, key=_natural_key)
            raise DataError(
                f"{paths[1]}: column 'track_id': id {clash!r} also appears in {paths[0].name}; "
                "expected vehicle and pedestrian ids to be distinct"
            )
    return [str(i) for ids in per_file for i in ids]


def _infer_step_ms(rows: pd.DataFrame, track: np.ndarray, frame: np.ndarray, paths: list[Path]) -> float:
    """Milliseconds per frame, checked against every row.

    The step is total time over total frames across all tracks' spans (robust
    to ms rounding of non-integer steps); every row must then sit on
    ``offset + frame_id * step`` within max(1 ms, 2 % of a step).

    Raises:
        DataError: no track with two frames, a non-positive step, or a row off
            the common time base (file, column, line, value, expected value).
    """
    ts = rows["timestamp_ms"].to_numpy()
    count, first, last = track_spans(track, frame, int(track.max()) + 1)
    end = np.cumsum(count) - 1
    start = end - count + 1
    multi = count > 1
    frames_spanned = float((last - first)[multi].sum())
    if frames_spanned == 0:
        raise DataError(
            f"{paths[0]}: column 'timestamp_ms': cannot infer the frame rate, no track has two frames"
        )
    step = float((ts[end[multi]] - ts[start[multi]]).sum()) / frames_spanned
    if step <= 0:
        raise DataError(
            f"{paths[0]}: column 'timestamp_ms': timestamps do not increase with frame_id "
            f"({step:g} ms per frame); expected a positive step"
        )
    offset = float(np.median(ts - frame * step))
    expected = offset + frame * step
    tolerance = max(1.0, 0.02 * step)
    off = np.abs(ts - expected) > tolerance
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise DataError(
            f"{paths[int(rows['file'].iloc[i])]}: column 'timestamp_ms', line {int(rows['line'].iloc[i])}: "
            f"timestamp {ts[i]:g} ms at frame_id {int(frame[i])} is off the recording's time base of "
            f"{step:g} ms per frame (expected {expected[i]:g} ms); timestamps must advance by one "
            "fixed step per frame across all rows"
        )
    return step
