"""ETH/UCY pedestrian reader (the Social-GAN / Social-STGCNN text files).

Layout of ``raw_dir`` (one held-out scene, leave one scene out)::

    train/*.txt   val/*.txt   test/*.txt

Each file has one row per (frame, pedestrian): ``frame ped x y``, separated by
tabs (any whitespace is accepted), positions in metres, no header. Frames are
numbered in video frames, one annotation every ``step`` of them (10 in the
shared copy), i.e. :data:`FRAME_RATE` = 2.5 Hz; frame numbers where nobody is
annotated are simply absent. A recording is one file, named
``"<split>/<file stem>"``, and its split is its folder's.

Conversions to the canonical :class:`Recording`:

- frame: ``(frame - first frame) / step``, ``step`` the file's most common
  frame increment; a frame off that grid is an error ("uneven frame steps").
- a pedestrian missing from some annotated frames becomes one track per
  unbroken run of frames (``agents.track_id`` ``"<ped>"``, or
  ``"<ped>#<k>"`` for the k-th run), so a window never spans a gap.
- vx, vy, ax, ay, heading: backward differences (causal: a step's features
  read no later step); 0 where the track has no earlier row; heading is
  atan2(vy, vx), below 0.1 m/s the track's last moving heading, else 0.
- class ``pedestrian``, width = length = 0.5 m, lane = -1.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.recording import PEDESTRIAN_LENGTH, PEDESTRIAN_WIDTH, Recording
from trajpred.errors import ConfigError, DataError

from .bounds import POSITION_M
from .csvio import check_range
from .assemble import (
    agents_frame,
    per_track_backward_difference,
    require_rows,
    tracks_frame,
    velocity_heading,
)

#: Leave-one-scene-out folders of the standard benchmark, in the usual order.
SCENES: tuple[str, ...] = ("eth", "hotel", "univ", "zara1", "zara2")
SPLIT_FOLDERS: tuple[str, ...] = ("train", "val", "test")
COLUMNS: tuple[str, ...] = ("frame", "ped", "x", "y")
#: Annotation rate of every ETH/UCY file (one annotation every 0.4 s).
FRAME_RATE = 2.5
#: Where each file was recorded, by file-stem prefix: the five test scenes come from four places
#: (ZARA1 and ZARA2 from one camera, as is the training-only ZARA3).
LOCATIONS: dict[str, tuple[str, ...]] = {
    "eth": ("biwi_eth",),
    "hotel": ("biwi_hotel",),
    "univ": ("students001", "students003", "uni_examples"),
    "zara": ("crowds_zara01", "crowds_zara02", "crowds_zara03"),
}
SCENE_LOCATION: dict[str, str] = {"eth": "eth", "hotel": "hotel", "univ": "univ", "zara1": "zara", "zara2": "zara"}
#: ``val_location="auto"``: fixed before any run, not chosen on results. The two BIWI scenes hold each
#: other out (same campus camera, smallest training share); the UCY folds hold out HOTEL, the smallest
#: location that is not their own, so the training set loses the least.
AUTO_VAL_LOCATION: dict[str, str] = {"eth": "hotel", "hotel": "eth", "univ": "hotel", "zara1": "hotel", "zara2": "hotel"}


def discover(raw_dir: Path) -> list[str]:
    """``"<split>/<stem>"`` of every ``*.txt`` in ``raw_dir``'s split folders, sorted."""
    return sorted(f"{split}/{path.stem}" for split in SPLIT_FOLDERS
                  for path in (raw_dir / split).glob("*.txt") if path.is_file())


def location_of(stem: str) -> str | None:
    """The :data:`LOCATIONS` key a file stem was recorded at, None for an unknown file."""
    return next((loc for loc, prefixes in LOCATIONS.items() if stem.startswith(prefixes)), None)


def resolve_val_location(scene: str | None, val_location: str | None) -> str | None:
    """The training location ``data.val_location`` holds out for validation (None: the ``val/`` folders).

    Raises:
        ConfigError: an unknown location; ``auto`` for a scene the benchmark does not
            have; the test scene's own location (validation would sit beside the test).
    """
    if val_location is None:
        return None
    value = str(val_location).strip().lower()
    if value == "auto":
        if scene not in AUTO_VAL_LOCATION:
            raise ConfigError(f"data.val_location=auto: no fixed validation location for data.scene={scene}; "
                              f"expected one of {', '.join(AUTO_VAL_LOCATION)} or a location: {', '.join(LOCATIONS)}")
        return AUTO_VAL_LOCATION[scene]
    if value not in LOCATIONS:
        raise ConfigError(f"data.val_location={val_location}: unknown location; expected null, auto or one of "
                          f"{', '.join(LOCATIONS)}")
    if SCENE_LOCATION.get(str(scene)) == value:
        raise ConfigError(f"data.val_location={value}: the test scene {scene} was recorded there; "
                          "expected another training location, so validation measures transfer to a new place")
    return value


def splits_holding_out(names: list[str], location: str | None, *, folder: Path) -> dict[str, str]:
    """Split of every recording used when validation is one training ``location``, held out whole.

    ``location`` None keeps each file's folder split. Otherwise the files of
    ``location`` (its ``train/`` and ``val/`` ones) are the validation split,
    the other ``train/`` files train, ``test/`` stays the test, and the other
    ``val/`` files are not used: they are the training locations' own later
    minutes, which validation on a new place replaces.

    Args:
        names: ``"<split>/<stem>"`` as :func:`discover` returns them.
        location: a :data:`LOCATIONS` key (see :func:`resolve_val_location`).
        folder: the scene folder (for the message when ``location`` has no files).

    Raises:
        DataError: no ``train/`` or ``val/`` file of ``location`` in ``folder``.
    """
    folder_split = {name: name.partition("/")[0] for name in names}
    if location is None:
        return folder_split
    held = {name for name, split in folder_split.items()
            if split in ("train", "val") and location_of(name.partition("/")[2]) == location}
    if not held:
        raise DataError(f"data.val_location={location}: {folder} has no train/ or val/ file recorded there "
                        f"(file names starting {', '.join(LOCATIONS[location])})")
    out = {}
    for name, split in folder_split.items():
        if name in held:
            out[name] = "val"
        elif split != "val":
            out[name] = split
    return out


def read_eth_ucy_recording(raw_dir: str | Path, name: str) -> Recording:
    """Read ``raw_dir/<split>/<stem>.txt`` into canonical form (see module docstring).

    Raises:
        DataError: the file missing or unreadable; a row without exactly 4
            fields; a value that is not a finite number (frame and ped: whole
            numbers); a (frame, ped) pair twice; a frame off the file's step.
    """
    split, _, stem = str(name).partition("/")
    path = Path(raw_dir) / split / f"{stem}.txt"
    if split not in SPLIT_FOLDERS or not stem:
        raise DataError(f"ETH/UCY recording name {name!r}: expected '<train|val|test>/<file stem>'")
    frame_id, ped, xy, lines = _read_rows(path)
    require_rows(len(frame_id), path=path, what="no 'frame ped x y' rows")

    frame = _frame_index(path, frame_id, lines)
    order = np.lexsort((frame, ped))
    frame, ped, xy, lines = frame[order], ped[order], xy[order], lines[order]
    same = ped[1:] == ped[:-1]
    twice = same & (frame[1:] == frame[:-1])
    if twice.any():
        i = int(np.flatnonzero(twice)[0])
        a, b = sorted((int(lines[i]), int(lines[i + 1])))
        raise DataError(f"{path}: pedestrian {ped[i]:g} appears twice in frame {frame_id[order][i]:g} "
                        f"(lines {a} and {b}); expected one row per (frame, ped)")
    # A new track wherever the pedestrian changes or skips an annotated frame.
    new = np.r_[True, ~same | (frame[1:] - frame[:-1] != 1)]
    track = np.cumsum(new) - 1
    track_ids = _track_ids(ped[new])

    dt = 1.0 / FRAME_RATE
    x, y = xy[:, 0], xy[:, 1]
    vx = per_track_backward_difference(x, track, dt)
    vy = per_track_backward_difference(y, track, dt)
    tracks = tracks_frame(
        track=track, frame=frame, x=x, y=y, vx=vx, vy=vy,
        ax=per_track_backward_difference(vx, track, dt, skip=2),
        ay=per_track_backward_difference(vy, track, dt, skip=2),
        heading=velocity_heading(vx, vy, track, causal=True),
        lane=np.full(len(track), -1),
    )
    n = len(track_ids)
    agents = agents_frame(
        track_id=np.asarray(track_ids, dtype=object),
        cls=np.full(n, "pedestrian", dtype=object),
        width=np.full(n, PEDESTRIAN_WIDTH),
        length=np.full(n, PEDESTRIAN_LENGTH),
        driving_direction=np.zeros(n, dtype=np.int64),
        num_lane_changes=np.zeros(n, dtype=np.int64),
    )
    return Recording(source="eth_ucy", name=f"{split}/{stem}", frame_rate=FRAME_RATE, location=0,
                     tracks=tracks, agents=agents, path=str(path), split=split)


def _read_rows(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """frame [R], ped [R] float64, xy [R, 2], 1-based file line [R]; blank lines skipped."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{path}: file not found (expected an ETH/UCY 'frame ped x y' text file)") from None
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not UTF-8 text (byte {err.start}); expected 'frame ped x y' rows") from None
    except OSError as err:
        raise DataError(f"{path}: cannot read: {err.strerror}") from None
    fields, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != len(COLUMNS):
            raise DataError(f"{path}: line {number}: expected {len(COLUMNS)} tab-separated fields "
                            f"({' '.join(COLUMNS)}), got {len(parts)}")
        fields.append(parts)
        lines.append(number)
    raw = np.asarray(fields, dtype=object).reshape(-1, len(COLUMNS))
    values = pd.to_numeric(pd.Series(raw.ravel()), errors="coerce").to_numpy(np.float64).reshape(raw.shape)
    lines = np.asarray(lines, dtype=np.int64)
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise DataError(f"{path}: column {COLUMNS[col]!r}, line {lines[row]}: expected a finite number, "
                        f"got {raw[row, col]!r}")
    for col in (0, 1):
        fractional = values[:, col] != np.round(values[:, col])
        if fractional.any():
            row = int(np.flatnonzero(fractional)[0])
            raise DataError(f"{path}: column {COLUMNS[col]!r}, line {lines[row]}: expected a whole number, "
                            f"got {raw[row, col]!r}")
    for col in (2, 3):
        check_range(values[:, col], path=path, column=COLUMNS[col], low=POSITION_M[0], high=POSITION_M[1], lines=lines)
    return values[:, 0], values[:, 1], values[:, 2:4], lines


def _frame_index(path: Path, frame_id: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """Annotation index of every row; raise at a frame off the file's step grid."""
    unique = np.unique(frame_id)
    if len(unique) < 2:
        return np.zeros(len(frame_id), dtype=np.int64)
    diffs = np.diff(unique).astype(np.int64)
    values, counts = np.unique(diffs, return_counts=True)
    # The most common increment (ties: the larger, since a stray frame splits one step in two).
    step = int(values[np.flatnonzero(counts == counts.max())[-1]])
    off = (frame_id - unique[0]) % step != 0
    if off.any():
        row = int(np.flatnonzero(off)[0])
        raise DataError(f"{path}: line {lines[row]}: uneven frame steps: frame {frame_id[row]:g} is not on the "
                        f"file's grid of one annotation every {step} frames from frame {unique[0]:g}")
    return ((frame_id - unique[0]) // step).astype(np.int64)


def _track_ids(track_ped: np.ndarray) -> list[str]:
    """``"<ped>"`` for a pedestrian with one run of frames, ``"<ped>#<k>"`` for its k-th of several."""
    peds = pd.Series(track_ped)
    runs = peds.groupby(track_ped).cumcount().to_numpy()
    several = peds.map(peds.value_counts()).to_numpy() > 1
    return [f"{p:g}#{k}" if s else f"{p:g}" for p, k, s in zip(track_ped, runs, several)]
