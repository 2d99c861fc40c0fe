"""Write tables in the exact levelX (highD / rounD) CSV schemas.

The headers are :mod:`trajpred.data.levelx_schema`'s, the real datasets'
header rows (see ``shared/data/formats``), shared with the reader.

CSV text is formatted with one ``%``-template per row (about 3x faster than
``DataFrame.to_csv(float_format=...)``), with a fixed number of decimals per
column so that the same numbers always give the same bytes.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from trajpred.data.levelx_schema import DRONE_TRACKS, DRONE_TRACKS_META, HIGHD_TRACKS, HIGHD_TRACKS_META

#: Column -> printf format, highD files (2 decimals as in the real data).
HIGHD_FORMATS: dict[str, str] = {
    **{c: "%.2f" for c in HIGHD_TRACKS + HIGHD_TRACKS_META},
    **{c: "%d" for c in (
        "frame", "id", "initialFrame", "finalFrame", "numFrames", "drivingDirection",
        "numLaneChanges", "precedingId", "followingId", "leftPrecedingId",
        "leftAlongsideId", "leftFollowingId", "rightPrecedingId", "rightAlongsideId",
        "rightFollowingId", "laneId", "frameRate", "locationId", "numVehicles",
        "numCars", "numTrucks",
    )},  # fmt: skip
    **{c: "%.2f" for c in ("speedLimit", "duration", "totalDrivenDistance", "totalDrivenTime")},
    "class": "%s",
}
#: Column -> printf format, rounD files (4 decimals as in the real data).
ROUND_FORMATS: dict[str, str] = {
    **{c: "%.4f" for c in DRONE_TRACKS + DRONE_TRACKS_META},
    **{c: "%d" for c in (
        "recordingId", "trackId", "frame", "trackLifetime", "initialFrame",
        "finalFrame", "numFrames", "locationId", "frameRate", "numTracks",
        "numVehicles", "numVRUs",
    )},  # fmt: skip
    **{c: "%.4f" for c in ("speedLimit", "duration", "latLocation", "lonLocation", "xUtmOrigin", "yUtmOrigin")},
    "class": "%s",
}


def _decimals(fmt: str) -> int | None:
    """Number of decimals of a ``%.Nf`` format, else None."""
    if fmt.startswith("%.") and fmt.endswith("f"):
        return int(fmt[2:-1])
    return None


def write_table(
    path: Path,
    *,
    columns: Sequence[str],
    data: Mapping[str, np.ndarray | Sequence[object]],
    formats: Mapping[str, str],
) -> None:
    """Write ``data`` as CSV with exactly ``columns`` as header, in that order.

    Args:
        path: output file.
        columns: header row (a levelX constant from this module).
        data: column -> 1-D values, all of one length; every header column
            must be present.
        formats: column -> printf format (``%.2f``, ``%d``, ``%s``).
    """
    missing = [c for c in columns if c not in data]
    if missing:
        raise ValueError(f"{path.name}: no data for columns {missing}")
    lists = []
    for col in columns:
        fmt = formats.get(col, "%s")
        vals = data[col]
        dec = _decimals(fmt)
        if dec is not None:
            # Round first and add 0.0 so that tiny negatives print as 0.00,
            # not -0.00 (same value, different bytes across platforms' libm).
            arr = np.round(np.asarray(vals, dtype=np.float64), dec) + 0.0
            lists.append(arr.tolist())
        elif fmt == "%d":
            lists.append(np.asarray(vals, dtype=np.int64).tolist())
        else:
            lists.append([str(v) for v in vals])
    template = ",".join(formats.get(c, "%s") for c in columns)
    body = "\n".join(map(template.__mod__, zip(*lists)))
    text = ",".join(columns) + "\n" + (body + "\n" if body else "")
    path.write_text(text, encoding="ascii", newline="\n")


def write_recording(
    out_dir: Path,
    name: str,
    *,
    columns: tuple[Sequence[str], Sequence[str], Sequence[str]],
    tracks: Mapping[str, np.ndarray | Sequence[object]],
    meta: Mapping[str, np.ndarray | Sequence[object]],
    recording_meta: Mapping[str, np.ndarray | Sequence[object]],
    formats: Mapping[str, str],
) -> Path:
    """Write one levelX recording's three files; returns the ``XX_tracks.csv`` path.

    Args:
        columns: headers of tracks, tracksMeta and recordingMeta, in that order.
    """
    tracks_columns, meta_columns, recording_columns = columns
    out = out_dir / f"{name}_tracks.csv"
    write_table(out, columns=tracks_columns, data=tracks, formats=formats)
    write_table(out_dir / f"{name}_tracksMeta.csv", columns=meta_columns, data=meta, formats=formats)
    write_table(out_dir / f"{name}_recordingMeta.csv", columns=recording_columns, data=recording_meta,
                formats=formats)  # fmt: skip
    return out
