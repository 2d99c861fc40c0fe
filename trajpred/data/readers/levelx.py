"""levelXdata readers: highD, rounD, inD (``XX_tracks.csv`` + two meta files).

Conversions to the canonical :class:`Recording` (DESIGN §2):

- highD ``(x, y)`` is the upper-left corner of the bounding box in image
  coordinates (y down); ``width`` is the box's x-extent (vehicle length),
  ``height`` its y-extent (vehicle width). Canonical x, y = box centre.
  heading = atan2(vy, vx) in that frame; below 0.1 m/s the driving direction
  decides (1 -> pi, 2 -> 0). lane = ``laneId``.
- rounD / inD give the centre and the heading in degrees; heading is converted
  to radians and wrapped to (-pi, pi] so all sources share atan2's range.
  lane = -1.

Validated on top of :func:`~trajpred.data.readers.csvio.read_table`'s checks:
recordingMeta frameRate > 0 and the frame span / frameRate agrees with
``duration``; tracksMeta initialFrame / finalFrame / numFrames agree with the
rows of tracks.csv; every tracks.csv id is in tracksMeta; frames consecutive.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.recording import AGENT_COLUMNS, Recording
from trajpred.errors import DataError

from .assemble import (
    MIN_HEADING_SPEED,
    agents_frame,
    canonical_classes,
    check_frame_rate,
    require_rows,
    sort_and_check_frames,
    track_spans,
    tracks_frame,
)
from .bounds import bounds
from trajpred.data.levelx_schema import (DRONE_RECORDING_META, DRONE_TRACKS, DRONE_TRACKS_META, HIGHD_RECORDING_META_REQUIRED,
                                         HIGHD_TRACKS, HIGHD_TRACKS_META, RECORDING_META_FILE, TRACKS_FILE,
                                         TRACKS_META_FILE)

from .csvio import FIRST_DATA_LINE, file_line, read_table

LEVELX_SOURCES: tuple[str, ...] = ("highd", "round", "ind")


#: highD drivingDirection -> heading (rad) used when a vehicle stands still.
HIGHD_STANDSTILL_HEADING: dict[int, float] = {1: np.pi, 2: 0.0}


def _check_source(source: str) -> None:
    if source not in LEVELX_SOURCES:
        raise DataError(f"unknown levelX source {source!r}; valid: {', '.join(LEVELX_SOURCES)}")


def discover(raw_dir: Path) -> list[str]:
    """Recording names ``XX`` of all ``XX_tracks.csv`` directly in ``raw_dir``, sorted."""
    suffix = TRACKS_FILE.format(name="")
    files = (p for p in raw_dir.glob(f"*{suffix}") if p.is_file() and len(p.name) > len(suffix))
    return sorted(p.name[: -len(suffix)] for p in files)


def read_recording_meta(path: str | Path, source: str) -> pd.DataFrame:
    """Read and validate a levelX ``XX_recordingMeta.csv``.

    Args:
        path: the file.
        source: ``"highd"``, ``"round"`` or ``"ind"``.

    Returns:
        One-row DataFrame: ``recording_id`` int64, ``frame_rate`` float64 (> 0),
        ``location`` int64, ``duration`` float64 (s), ``upper_lane_markings`` /
        ``lower_lane_markings`` object cells holding ascending float64 arrays
        (highD) or ``None`` (rounD/inD).

    Raises:
        DataError: file/column missing, bad value, not exactly one data row,
            frameRate <= 0.
    """
    _check_source(source)
    path = Path(path)
    highd = source == "highd"
    id_col = "id" if highd else "recordingId"
    table = read_table(
        path,
        expected_header=HIGHD_RECORDING_META_REQUIRED if highd else DRONE_RECORDING_META,
        integer=(id_col, "locationId"),
        numeric=("frameRate", "duration"),
        text=("upperLaneMarkings", "lowerLaneMarkings") if highd else (),
    )
    if len(table) != 1:
        raise DataError(f"{path}: expected exactly one data row (line 2), found {len(table)}")
    rate = float(table["frameRate"].iloc[0])
    if rate <= 0:
        raise DataError(
            f"{path}: column 'frameRate', line {FIRST_DATA_LINE}: expected a frame rate > 0, got {rate:g}"
        )
    upper = _lane_markings(path, "upperLaneMarkings", table) if highd else None
    lower = _lane_markings(path, "lowerLaneMarkings", table) if highd else None
    return pd.DataFrame(
        {
            "recording_id": np.array([table[id_col].iloc[0]], dtype=np.int64),
            "frame_rate": np.array([rate], dtype=np.float64),
            "location": np.array([table["locationId"].iloc[0]], dtype=np.int64),
            "duration": np.array([table["duration"].iloc[0]], dtype=np.float64),
            "upper_lane_markings": pd.Series([upper], dtype=object),
            "lower_lane_markings": pd.Series([lower], dtype=object),
        }
    )


def _lane_markings(path: Path, column: str, table: pd.DataFrame) -> np.ndarray:
    """Parse a ``;``-separated list of marking y values, ascending."""
    raw = str(table[column].iloc[0])
    try:
        values = np.array([float(part) for part in raw.split(";")], dtype=np.float64)
    except ValueError:
        values = np.array([np.nan])
    if not np.isfinite(values).all():
        raise DataError(
            f"{path}: column {column!r}, line {FIRST_DATA_LINE}: expected ';'-separated numbers, got {raw!r}"
        )
    return np.sort(values)


def read_tracks_meta(path: str | Path, source: str) -> pd.DataFrame:
    """Read and validate a levelX ``XX_tracksMeta.csv``.

    Args:
        path: the file.
        source: ``"highd"``, ``"round"`` or ``"ind"``.

    Returns:
        One row per track in file order (row ``i`` = file line ``i + 2``):
        ``track_id`` object (source id as str), ``cls`` object (canonical
        class), ``width`` / ``length`` float64 (m; highD's ``height`` /
        ``width`` columns), ``initial_frame`` / ``final_frame`` /
        ``num_frames`` int64, ``driving_direction`` int64 (highD 1/2, else 0),
        ``num_lane_changes`` int64 (highD, else 0).

    Raises:
        DataError: file/column missing, bad value, unknown class, duplicate
            id, highD drivingDirection not 1 or 2.
    """
    _check_source(source)
    path = Path(path)
    highd = source == "highd"
    id_col = "id" if highd else "trackId"
    integer = [id_col, "initialFrame", "finalFrame", "numFrames"]
    if highd:
        integer += ["drivingDirection", "numLaneChanges"]
    table = read_table(
        path,
        expected_header=HIGHD_TRACKS_META if highd else DRONE_TRACKS_META,
        integer=integer,
        numeric=("width", "height") if highd else ("width", "length"),
        text=("class",),
        bounds=bounds(size=("width", "height") if highd else ("width", "length")),
    )
    ids = table[id_col].to_numpy()
    dup = pd.Index(ids).duplicated()
    if dup.any():
        row = int(np.flatnonzero(dup)[0])
        raise DataError(
            f"{path}: column {id_col!r}, line {file_line(row)}: track id {int(ids[row])} appears "
            "twice; expected one row per track"
        )
    classes = canonical_classes(table["class"].to_numpy(), path=path, column="class")
    zeros = np.zeros(len(table), dtype=np.int64)
    if highd:
        direction = table["drivingDirection"].to_numpy()
        wrong = ~np.isin(direction, list(HIGHD_STANDSTILL_HEADING))
        if wrong.any():
            row = int(np.flatnonzero(wrong)[0])
            raise DataError(
                f"{path}: column 'drivingDirection', line {file_line(row)}: expected 1 or 2, "
                f"got {int(direction[row])}"
            )
    return pd.DataFrame(
        {
            "track_id": pd.Series(ids.astype(str).astype(object), dtype=object),
            "cls": pd.Series(classes, dtype=object),
            # highD: the box's y-extent is the vehicle width, its x-extent the length.
            "width": table["height" if highd else "width"].to_numpy(),
            "length": table["width" if highd else "length"].to_numpy(),
            "initial_frame": table["initialFrame"].to_numpy(),
            "final_frame": table["finalFrame"].to_numpy(),
            "num_frames": table["numFrames"].to_numpy(),
            "driving_direction": direction if highd else zeros,
            "num_lane_changes": table["numLaneChanges"].to_numpy() if highd else zeros,
        }
    )


def read_levelx_recording(source: str, raw_dir: str | Path, name: str) -> Recording:
    """Read one levelX recording ``name`` (``"01"``) from ``raw_dir``.

    Args:
        source: ``"highd"``, ``"round"`` or ``"ind"``.
        raw_dir: folder holding ``{name}_tracks.csv``, ``{name}_tracksMeta.csv``
            and ``{name}_recordingMeta.csv``.
        name: recording name as in the file names.

    Returns:
        The canonical :class:`Recording` (tracks sorted by track, frame; track
        ``i`` = row ``i`` of tracksMeta).

    Raises:
        DataError: any file missing or malformed, or the files disagree.
    """
    _check_source(source)
    raw_dir = Path(raw_dir)
    paths = {
        key: raw_dir / pattern.format(name=name)
        for key, pattern in (
            ("tracks", TRACKS_FILE),
            ("tracks_meta", TRACKS_META_FILE),
            ("recording_meta", RECORDING_META_FILE),
        )
    }
    for path in paths.values():
        if not path.is_file():
            raise DataError(
                f"{source} recording {name!r}: missing file {path.name} in {raw_dir} "
                f"(a levelX recording needs {', '.join(p.name for p in paths.values())})"
            )
    meta = read_recording_meta(paths["recording_meta"], source)
    tracks_meta = read_tracks_meta(paths["tracks_meta"], source)
    rows = _read_tracks(paths["tracks"], source)

    # Dense track index = position in tracksMeta.
    track_path = paths["tracks"]
    id_col = "id" if source == "highd" else "trackId"
    meta_ids = tracks_meta["track_id"].to_numpy().astype(np.int64)
    track = pd.Index(meta_ids).get_indexer(rows[id_col].to_numpy())
    unknown = track < 0
    if unknown.any():
        row = int(np.flatnonzero(unknown)[0])
        raise DataError(
            f"{track_path}: column {id_col!r}, line {file_line(row)}: track id "
            f"{int(rows[id_col].iloc[row])} is not listed in {paths['tracks_meta'].name}"
        )
    track = track.astype(np.int64)
    frame = rows["frame"].to_numpy()
    n_tracks = len(tracks_meta)
    order = sort_and_check_frames(
        track,
        frame,
        lines=np.arange(len(rows)) + FIRST_DATA_LINE,
        track_ids=tracks_meta["track_id"].tolist(),
        track_paths=[track_path] * n_tracks,
    )
    rows = rows.iloc[order].reset_index(drop=True)
    track, frame = track[order], frame[order]
    _check_tracks_meta(paths["tracks_meta"], tracks_meta, track_spans(track, frame, n_tracks), track_path)
    rate = float(meta["frame_rate"].iloc[0])
    _check_duration(paths["recording_meta"], rate, float(meta["duration"].iloc[0]), frame)
    px, py = ("x", "y") if source == "highd" else ("xCenter", "yCenter")
    check_frame_rate(rate, *(rows[c].to_numpy() for c in (px, py, "xVelocity", "yVelocity")), track, frame,
                     path=paths["recording_meta"], stated_by="column 'frameRate'")

    if source == "highd":
        columns = _highd_columns(rows, tracks_meta["driving_direction"].to_numpy()[track])
    else:
        columns = _drone_columns(rows)
    return Recording(
        source=source,
        name=name,
        frame_rate=rate,
        location=int(meta["location"].iloc[0]),
        tracks=tracks_frame(track=track, frame=frame, **columns),
        agents=agents_frame(**{c: tracks_meta[c].to_numpy() for c in AGENT_COLUMNS}),
        upper_lane_markings=meta["upper_lane_markings"].iloc[0],
        lower_lane_markings=meta["lower_lane_markings"].iloc[0],
        path=str(track_path),
    )



def _read_tracks(path: Path, source: str) -> pd.DataFrame:
    """Validated tracks.csv columns the canonical form needs (file order)."""
    if source == "highd":
        table = read_table(
            path,
            expected_header=HIGHD_TRACKS,
            integer=("frame", "id", "laneId"),
            numeric=("x", "y", "width", "height", "xVelocity", "yVelocity", "xAcceleration", "yAcceleration"),
            bounds=bounds(position=("x", "y"), size=("width", "height"), speed=("xVelocity", "yVelocity"),
                          acceleration=("xAcceleration", "yAcceleration")),
        )
    else:
        table = read_table(
            path,
            expected_header=DRONE_TRACKS,
            integer=("trackId", "frame"),
            numeric=(
                "xCenter", "yCenter", "heading", "xVelocity", "yVelocity", "xAcceleration", "yAcceleration",
            ),  # fmt: skip
            bounds=bounds(position=("xCenter", "yCenter"), speed=("xVelocity", "yVelocity"),
                          acceleration=("xAcceleration", "yAcceleration")),
        )
    require_rows(len(table), path=path, what="empty recording")
    return table


def _highd_columns(rows: pd.DataFrame, direction: np.ndarray) -> dict[str, np.ndarray]:
    """Canonical per-row columns from highD rows; ``direction`` per row."""
    vx = rows["xVelocity"].to_numpy()
    vy = rows["yVelocity"].to_numpy()
    standstill = np.where(direction == 1, HIGHD_STANDSTILL_HEADING[1], HIGHD_STANDSTILL_HEADING[2])
    moving = np.hypot(vx, vy) >= MIN_HEADING_SPEED
    return {
        # Upper-left corner + half the box extents = centre.
        "x": rows["x"].to_numpy() + 0.5 * rows["width"].to_numpy(),
        "y": rows["y"].to_numpy() + 0.5 * rows["height"].to_numpy(),
        "vx": vx,
        "vy": vy,
        "ax": rows["xAcceleration"].to_numpy(),
        "ay": rows["yAcceleration"].to_numpy(),
        "heading": np.where(moving, np.arctan2(vy, vx), standstill),
        "lane": rows["laneId"].to_numpy(),
    }


def _drone_columns(rows: pd.DataFrame) -> dict[str, np.ndarray]:
    """Canonical per-row columns from rounD / inD rows."""
    heading = np.deg2rad(rows["heading"].to_numpy())
    return {
        "x": rows["xCenter"].to_numpy(),
        "y": rows["yCenter"].to_numpy(),
        "vx": rows["xVelocity"].to_numpy(),
        "vy": rows["yVelocity"].to_numpy(),
        "ax": rows["xAcceleration"].to_numpy(),
        "ay": rows["yAcceleration"].to_numpy(),
        # Wrap [0, 360) degrees to (-pi, pi], the range atan2 gives elsewhere.
        "heading": np.arctan2(np.sin(heading), np.cos(heading)),
        "lane": np.full(len(rows), -1, dtype=np.int64),
    }


def _check_tracks_meta(
    meta_path: Path,
    tracks_meta: pd.DataFrame,
    spans: tuple[np.ndarray, np.ndarray, np.ndarray],
    tracks_path: Path,
) -> None:
    """tracksMeta numFrames / initialFrame / finalFrame must match tracks.csv."""
    count, first, last = spans
    for column, key, actual in (
        ("numFrames", "num_frames", count),
        ("initialFrame", "initial_frame", first),
        ("finalFrame", "final_frame", last),
    ):
        stated = tracks_meta[key].to_numpy()
        wrong = stated != actual
        if wrong.any():
            k = int(np.flatnonzero(wrong)[0])
            found = (
                f"{tracks_path.name} has no rows for it"
                if count[k] == 0
                else f"{tracks_path.name} has {int(count[k])} rows, frames {int(first[k])}..{int(last[k])}"
            )
            raise DataError(
                f"{meta_path}: column {column!r}, line {file_line(k)}: track id "
                f"{tracks_meta['track_id'].iloc[k]!r} states {column}={int(stated[k])} but {found}"
            )


def _check_duration(meta_path: Path, rate: float, duration: float, frame: np.ndarray) -> None:
    """Frame span / frameRate must agree with recordingMeta ``duration``.

    Tolerance: 2 frames plus 1 % of the duration. Real files state duration as
    frame count / rate, one frame more than the span; the slack also absorbs
    a few empty frames at either end.
    """
    span = float(frame.max() - frame.min()) / rate
    tolerance = 2.0 / rate + 0.01 * abs(duration)
    if abs(span - duration) > tolerance:
        raise DataError(
            f"{meta_path}: columns 'frameRate'/'duration', line {FIRST_DATA_LINE}: frames "
            f"{int(frame.min())}..{int(frame.max())} at frameRate {rate:g} span {span:.3f} s but "
            f"duration is {duration:g} s (expected agreement within {tolerance:.3f} s)"
        )
