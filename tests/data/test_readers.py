"""Tests for trajpred.data.readers: tiny hand-built files per source, every
malformed case, and the real header samples in ../shared/data/formats."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trajpred.data.recording import AGENT_COLUMNS, TRACK_COLUMNS, Recording
from trajpred.data.readers import (
    SOURCES,
    list_recordings,
    read_recording,
    read_recording_meta,
    read_tracks_meta,
)
from trajpred.data.recording import PEDESTRIAN_LENGTH, PEDESTRIAN_WIDTH
from trajpred.data.levelx_schema import (
    DRONE_RECORDING_META,
    DRONE_TRACKS,
    DRONE_TRACKS_META,
    HIGHD_TRACKS,
    HIGHD_TRACKS_META,
)
from trajpred.errors import DataError

SHARED_FORMATS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "formats"


# ---------------------------------------------------------------- file builders


def write_csv(path: Path, header: list[str] | tuple[str, ...], rows: list[dict], *, crlf: bool = False,
              final_newline: bool = True) -> Path:
    """Write ``rows`` (dicts; missing keys -> 0) under ``header``."""
    eol = "\r\n" if crlf else "\n"
    lines = [",".join(header)] + [",".join(str(r.get(c, 0)) for c in header) for r in rows]
    path.write_bytes((eol.join(lines) + (eol if final_newline else "")).encode())
    return path


def highd_files(d: Path, *, tracks: list[dict] | None = None, meta: list[dict] | None = None,
                rec: dict | None = None) -> Path:
    """highD recording 01: vehicle 7 (dir 2, 3 frames, one standstill frame) and
    vehicle 3 (dir 1, 2 frames), listed 7 then 3 in tracksMeta."""
    if tracks is None:
        tracks = [
            # rows deliberately out of order: the reader sorts by track, frame
            dict(frame=2, id=3, x=50.0, y=10.0, width=4.0, height=2.0, xVelocity=-20.0, yVelocity=0.0, laneId=2),
            dict(frame=1, id=7, x=100.0, y=20.0, width=5.0, height=2.2, xVelocity=30.0, yVelocity=3.0,
                 xAcceleration=0.5, yAcceleration=-0.1, laneId=5),
            dict(frame=2, id=7, x=101.2, y=20.1, width=5.0, height=2.2, xVelocity=30.0, yVelocity=0.0, laneId=5),
            dict(frame=3, id=7, x=102.4, y=20.1, width=5.0, height=2.2, xVelocity=0.05, yVelocity=0.0, laneId=6),
            dict(frame=1, id=3, x=50.8, y=10.0, width=4.0, height=2.0, xVelocity=0.0, yVelocity=0.0, laneId=2),
        ]
    if meta is None:
        meta = [
            dict(id=7, width=5.0, height=2.2, initialFrame=1, finalFrame=3, numFrames=3, **{"class": "Car"},
                 drivingDirection=2, numLaneChanges=1),
            dict(id=3, width=4.0, height=2.0, initialFrame=1, finalFrame=2, numFrames=2, **{"class": "Truck"},
                 drivingDirection=1, numLaneChanges=0),
        ]
    rec = {"id": 1, "frameRate": 25, "locationId": 2, "duration": 0.12,
           "upperLaneMarkings": "16.43;8.51;12.59", "lowerLaneMarkings": "21.00;24.96", **(rec or {})}
    write_csv(d / "01_tracks.csv", HIGHD_TRACKS, tracks)
    write_csv(d / "01_tracksMeta.csv", HIGHD_TRACKS_META, meta)
    write_csv(d / "01_recordingMeta.csv", list(rec), [rec])
    return d


def round_files(d: Path, *, name: str = "09", crlf: bool = True, final_newline: bool = False,
                tracks: list[dict] | None = None, meta: list[dict] | None = None,
                rec: dict | None = None) -> Path:
    """rounD recording: a truck_bus (2 frames) and a pedestrian (1 frame)."""
    if tracks is None:
        tracks = [
            dict(trackId=0, frame=100, xCenter=80.0, yCenter=-40.0, heading=90.0, xVelocity=0.0, yVelocity=5.0,
                 xAcceleration=0.1, yAcceleration=0.2),
            dict(trackId=0, frame=101, xCenter=80.0, yCenter=-39.8, heading=270.0, xVelocity=0.0, yVelocity=5.0),
            dict(trackId=1, frame=101, xCenter=70.0, yCenter=-50.0, heading=45.0, xVelocity=1.0, yVelocity=1.0),
        ]
    if meta is None:
        meta = [
            dict(trackId=0, initialFrame=100, finalFrame=101, numFrames=2, width=2.5, length=12.0,
                 **{"class": "truck_bus"}),
            dict(trackId=1, initialFrame=101, finalFrame=101, numFrames=1, width=0.6, length=0.8,
                 **{"class": "Pedestrian"}),
        ]
    rec = {c: 1 for c in DRONE_RECORDING_META} | {"weekday": "tuesday", "frameRate": 25, "locationId": 0,
                                                          "duration": 0.04, **(rec or {})}
    kw = dict(crlf=crlf, final_newline=final_newline)
    write_csv(d / f"{name}_tracks.csv", DRONE_TRACKS, tracks, **kw)
    write_csv(d / f"{name}_tracksMeta.csv", DRONE_TRACKS_META, meta, **kw)
    write_csv(d / f"{name}_recordingMeta.csv", DRONE_RECORDING_META, [rec], **kw)
    return d


VEHICLE_HEADER = ["track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy", "psi_rad", "length",
                  "width"]
PEDESTRIAN_HEADER = VEHICLE_HEADER[:8]


def interaction_files(d: Path, *, vehicles: list[dict] | None = None, pedestrians: list[dict] | None = None,
                      stem: str = "000") -> Path:
    """Vehicle 2 (3 frames), vehicle 10 (1 frame) and pedestrian P4 (3 frames), 10 Hz."""
    d.mkdir(parents=True, exist_ok=True)
    if vehicles is None:
        vehicles = [
            dict(track_id=10, frame_id=2, timestamp_ms=200, agent_type="car", x=0, y=0, vx=1, vy=0, psi_rad=0.0,
                 length=4.5, width=1.9),
            dict(track_id=2, frame_id=1, timestamp_ms=100, agent_type="car", x=0.0, y=0, vx=1.0, vy=0.0, psi_rad=0.1,
                 length=4.0, width=1.8),
            dict(track_id=2, frame_id=2, timestamp_ms=200, agent_type="car", x=0.1, y=0, vx=2.0, vy=1.0, psi_rad=0.2,
                 length=4.0, width=1.8),
            dict(track_id=2, frame_id=3, timestamp_ms=300, agent_type="car", x=0.3, y=0, vx=4.0, vy=1.0, psi_rad=0.3,
                 length=4.0, width=1.8),
        ]
    if pedestrians is None:
        pedestrians = [
            dict(track_id="P4", frame_id=2, timestamp_ms=200, agent_type="pedestrian/bicycle", x=5, y=5, vx=0.0,
                 vy=0.0),
            dict(track_id="P4", frame_id=3, timestamp_ms=300, agent_type="pedestrian/bicycle", x=5, y=5.1, vx=0.0,
                 vy=1.0),
            dict(track_id="P4", frame_id=4, timestamp_ms=400, agent_type="pedestrian/bicycle", x=5, y=5.2, vx=0.0,
                 vy=0.05),
        ]
    write_csv(d / f"vehicle_tracks_{stem}.csv", VEHICLE_HEADER, vehicles)
    if pedestrians:
        write_csv(d / f"pedestrian_tracks_{stem}.csv", PEDESTRIAN_HEADER, pedestrians)
    return d


def assert_canonical(rec: Recording) -> None:
    """Columns, dtypes, sort order and agent indexing of the contract."""
    assert list(rec.tracks.columns) == list(TRACK_COLUMNS)
    assert {c: str(t) for c, t in rec.tracks.dtypes.items()} == TRACK_COLUMNS
    assert list(rec.agents.columns) == list(AGENT_COLUMNS)
    assert {c: str(t) for c, t in rec.agents.dtypes.items()} == AGENT_COLUMNS
    assert all(isinstance(v, str) for v in rec.agents["track_id"])
    assert isinstance(rec.tracks.index, pd.RangeIndex)
    keys = rec.tracks[["track", "frame"]].to_numpy()
    assert (np.lexsort((keys[:, 1], keys[:, 0])) == np.arange(len(keys))).all()
    assert set(rec.tracks["track"]) == set(range(rec.num_agents))


# ---------------------------------------------------------------- highD


def test_highd_centre_sizes_heading(tmp_path: Path) -> None:
    rec = read_recording("highd", highd_files(tmp_path), "01")
    assert_canonical(rec)
    assert (rec.source, rec.name, rec.frame_rate, rec.location) == ("highd", "01", 25.0, 2)
    assert rec.path.endswith("01_tracks.csv")
    # Dense index follows tracksMeta order: 7 first, then 3.
    assert rec.agents["track_id"].tolist() == ["7", "3"]
    assert rec.agents["cls"].tolist() == ["car", "truck"]
    # Swap: meta height -> width, meta width -> length.
    assert rec.agents["width"].tolist() == [2.2, 2.0]
    assert rec.agents["length"].tolist() == [5.0, 4.0]
    assert rec.agents["driving_direction"].tolist() == [2, 1]
    assert rec.agents["num_lane_changes"].tolist() == [1, 0]

    t = rec.tracks
    assert t["track"].tolist() == [0, 0, 0, 1, 1]
    assert t["frame"].tolist() == [1, 2, 3, 1, 2]
    # Upper-left corner + half extents.
    np.testing.assert_allclose(t["x"], [102.5, 103.7, 104.9, 52.8, 52.0])
    np.testing.assert_allclose(t["y"], [21.1, 21.2, 21.2, 11.0, 11.0])
    np.testing.assert_allclose(t["vx"], [30.0, 30.0, 0.05, 0.0, -20.0])
    np.testing.assert_allclose(t["ax"], [0.5, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(t["ay"], [-0.1, 0.0, 0.0, 0.0, 0.0])
    # atan2 when moving; standstill (< 0.1 m/s) -> direction 2: 0, direction 1: pi.
    np.testing.assert_allclose(t["heading"], [math.atan2(3.0, 30.0), 0.0, 0.0, math.pi, math.pi])
    assert t["lane"].tolist() == [5, 5, 6, 2, 2]
    # Markings parsed and sorted ascending.
    np.testing.assert_allclose(rec.upper_lane_markings, [8.51, 12.59, 16.43])
    np.testing.assert_allclose(rec.lower_lane_markings, [21.0, 24.96])


def test_highd_whitespace_header_and_trailing_blank_lines(tmp_path: Path) -> None:
    highd_files(tmp_path)
    path = tmp_path / "01_tracks.csv"
    text = path.read_text().splitlines()
    text[0] = ", ".join(f" {c}" for c in text[0].split(","))  # " frame, id, ..."
    path.write_text("\n".join(text) + "\n\n\n")
    rec = read_recording("highd", tmp_path, "01")
    assert len(rec.tracks) == 5


# ---------------------------------------------------------------- rounD / inD


@pytest.mark.parametrize("source", ["round", "ind"])
def test_drone_degrees_crlf_no_final_newline(tmp_path: Path, source: str) -> None:
    round_files(tmp_path)  # CRLF, no final newline
    assert (tmp_path / "09_tracks.csv").read_bytes().count(b"\r\n") == 3
    assert not (tmp_path / "09_tracks.csv").read_bytes().endswith(b"\n")
    rec = read_recording(source, tmp_path, "09")
    assert_canonical(rec)
    assert (rec.source, rec.frame_rate, rec.location) == (source, 25.0, 0)
    assert rec.upper_lane_markings is None and rec.lower_lane_markings is None
    t = rec.tracks
    # 90 deg, 270 deg (wrapped to -pi/2), 45 deg.
    np.testing.assert_allclose(t["heading"], [math.pi / 2, -math.pi / 2, math.pi / 4], atol=1e-12)
    np.testing.assert_allclose(t["x"], [80.0, 80.0, 70.0])
    np.testing.assert_allclose(t["y"], [-40.0, -39.8, -50.0])
    np.testing.assert_allclose(t["ax"], [0.1, 0.0, 0.0])
    np.testing.assert_allclose(t["ay"], [0.2, 0.0, 0.0])
    assert t["lane"].tolist() == [-1, -1, -1]
    assert rec.agents["cls"].tolist() == ["truck", "pedestrian"]
    assert rec.agents["width"].tolist() == [2.5, 0.6]
    assert rec.agents["length"].tolist() == [12.0, 0.8]
    assert rec.agents["driving_direction"].tolist() == [0, 0]
    assert rec.agents["num_lane_changes"].tolist() == [0, 0]


def test_crlf_error_line_numbers_are_file_lines(tmp_path: Path) -> None:
    tracks = [
        dict(trackId=0, frame=100, xCenter=1.0),
        dict(trackId=0, frame=101, xCenter="oops"),
    ]
    round_files(tmp_path, tracks=tracks)
    with pytest.raises(DataError, match=r"09_tracks\.csv: column 'xCenter', line 3: .*'oops'"):
        read_recording("round", tmp_path, "09")


# ---------------------------------------------------------------- INTERACTION


def test_interaction_merge_rate_and_finite_differences(tmp_path: Path) -> None:
    root = tmp_path / "raw"
    interaction_files(root / "DR_USA_Roundabout_FT")
    assert list_recordings("interaction", root) == ["DR_USA_Roundabout_FT/000"]
    rec = read_recording("interaction", root, "DR_USA_Roundabout_FT/000")
    assert_canonical(rec)
    assert (rec.source, rec.frame_rate, rec.location) == ("interaction", 10.0, 0)
    # Vehicles in natural id order (2 before 10), then pedestrians.
    assert rec.agents["track_id"].tolist() == ["2", "10", "P4"]
    assert rec.agents["cls"].tolist() == ["car", "car", "pedestrian"]
    assert rec.agents["width"].tolist() == [1.8, 1.9, PEDESTRIAN_WIDTH]
    assert rec.agents["length"].tolist() == [4.0, 4.5, PEDESTRIAN_LENGTH]
    t = rec.tracks
    assert t["track"].tolist() == [0, 0, 0, 1, 2, 2, 2]
    assert t["frame"].tolist() == [1, 2, 3, 2, 2, 3, 4]
    # dt = 0.1 s. Track 2: vx 1, 2, 4 -> (2-1)/.1, (4-1)/.2, (4-2)/.1; vy 0, 1, 1.
    np.testing.assert_allclose(t["ax"][:3], [10.0, 15.0, 20.0])
    np.testing.assert_allclose(t["ay"][:3], [10.0, 5.0, 0.0])
    # Single-frame track 10 -> 0; P4 vy 0, 1, 0.05 -> 10, 0.25, -9.5.
    assert t["ax"][3] == 0.0 and t["ay"][3] == 0.0
    np.testing.assert_allclose(t["ay"][4:], [10.0, 0.25, -9.5])
    np.testing.assert_allclose(t["ax"][4:], [0.0, 0.0, 0.0])
    # Vehicles psi_rad; P4: standstill at frame 2 takes the next moving heading
    # (pi/2), frame 4 (0.05 m/s) keeps the last one.
    np.testing.assert_allclose(t["heading"], [0.1, 0.2, 0.3, 0.0, math.pi / 2, math.pi / 2, math.pi / 2])
    assert t["lane"].tolist() == [-1] * 7


def test_interaction_without_pedestrian_file_and_flat_layout(tmp_path: Path) -> None:
    interaction_files(tmp_path, pedestrians=[], stem="007")
    assert list_recordings("interaction", tmp_path) == ["007"]
    rec = read_recording("interaction", tmp_path, "007")
    assert rec.agents["track_id"].tolist() == ["2", "10"]


def test_interaction_inconsistent_timestamps(tmp_path: Path) -> None:
    interaction_files(tmp_path)
    path = tmp_path / "pedestrian_tracks_000.csv"
    lines = path.read_text().splitlines()
    lines[2] = lines[2].replace(",300,", ",350,")  # P4 frame 3 (file line 3)
    path.write_text("\n".join(lines))
    with pytest.raises(DataError, match=r"pedestrian_tracks_000\.csv: column 'timestamp_ms', line 3: .*350"):
        read_recording("interaction", tmp_path, "000")


def test_interaction_shifted_track_time_base(tmp_path: Path) -> None:
    # Each track steps 100 ms, but track 10 is 50 ms off the common time base.
    interaction_files(tmp_path)
    path = tmp_path / "vehicle_tracks_000.csv"
    lines = path.read_text().splitlines()
    lines[1] = lines[1].replace(",200,", ",250,")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"vehicle_tracks_000\.csv: column 'timestamp_ms', line 2"):
        read_recording("interaction", tmp_path, "000")


def test_interaction_id_in_both_files(tmp_path: Path) -> None:
    interaction_files(tmp_path, pedestrians=[dict(track_id=2, frame_id=1, timestamp_ms=100,
                                                   agent_type="pedestrian/bicycle")])
    with pytest.raises(DataError, match=r"pedestrian_tracks_000\.csv: column 'track_id': id '2'"):
        read_recording("interaction", tmp_path, "000")


# ---------------------------------------------------------------- discovery


def test_list_recordings_levelx_and_ids(tmp_path: Path) -> None:
    for name in ("09", "10", "14"):
        round_files(tmp_path, name=name)
    assert list_recordings("round", tmp_path) == ["09", "10", "14"]
    assert list_recordings("round", tmp_path, ids=["14", "09"]) == ["09", "14"]
    assert list_recordings("rounD", tmp_path, ids=[9]) == ["09"]  # YAML may give ints
    assert list_recordings("round", tmp_path, ids="10") == ["10"]
    with pytest.raises(DataError, match=r"recording\(s\) 11, 23 not found in .*available: 09, 10, 14"):
        list_recordings("round", tmp_path, ids=["09", "11", "23"])


def test_list_recordings_interaction_folder_id(tmp_path: Path) -> None:
    interaction_files(tmp_path / "A")
    interaction_files(tmp_path / "A", stem="001")
    interaction_files(tmp_path / "B")
    assert list_recordings("interaction", tmp_path) == ["A/000", "A/001", "B/000"]
    assert list_recordings("interaction", tmp_path, ids=["A"]) == ["A/000", "A/001"]


def test_list_recordings_missing_dir_and_nothing_found(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"does not exist.*XX_tracks\.csv"):
        list_recordings("highd", tmp_path / "nope")
    (tmp_path / "01_tracksMeta.csv").write_text("id\n")
    with pytest.raises(DataError, match=rf"no highd recordings in {tmp_path}.*XX_tracks\.csv"):
        list_recordings("highd", tmp_path)
    with pytest.raises(DataError, match=r"vehicle_tracks_XXX\.csv"):
        list_recordings("interaction", tmp_path)


def test_unknown_source(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="valid sources: " + ", ".join(SOURCES)):
        read_recording("ngsim", tmp_path, "01")
    with pytest.raises(DataError, match="ngsim"):
        list_recordings("ngsim", tmp_path)


# ---------------------------------------------------------------- malformed files


def test_missing_file(tmp_path: Path) -> None:
    highd_files(tmp_path)
    (tmp_path / "01_tracksMeta.csv").unlink()
    with pytest.raises(DataError, match=rf"highd recording '01': missing file 01_tracksMeta\.csv in {tmp_path}"):
        read_recording("highd", tmp_path, "01")
    with pytest.raises(DataError, match=r"missing file vehicle_tracks_000\.csv"):
        read_recording("interaction", tmp_path, "000")


def test_missing_column(tmp_path: Path) -> None:
    highd_files(tmp_path)
    df = pd.read_csv(tmp_path / "01_tracks.csv").drop(columns=["yVelocity", "laneId"])
    df.to_csv(tmp_path / "01_tracks.csv", index=False)
    with pytest.raises(DataError) as err:
        read_recording("highd", tmp_path, "01")
    msg = str(err.value)
    assert "01_tracks.csv" in msg and "'laneId'" in msg and "'yVelocity'" in msg
    assert "expected header: " + ",".join(HIGHD_TRACKS) in msg
    assert "\n" not in msg


def _tracks_with(tmp_path: Path, row: int, column: str, value: str) -> None:
    """highD files whose tracks.csv data row ``row`` has ``column`` = ``value``."""
    highd_files(tmp_path)
    path = tmp_path / "01_tracks.csv"
    lines = path.read_text().splitlines()
    cells = lines[row + 1].split(",")
    cells[HIGHD_TRACKS.index(column)] = value
    lines[row + 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    ("column", "value", "expect"),
    [
        ("xVelocity", "fast", r"expected a finite number, got 'fast'"),
        ("x", "", r"expected a finite number, got an empty or NaN value"),
        ("y", "NaN", r"expected a finite number, got an empty or NaN value"),
        ("height", "inf", r"expected a finite number, got 'inf'"),
        ("frame", "2.5", r"expected a whole number, got '2.5'"),
        ("laneId", "x", r"expected a finite number, got 'x'"),
    ],
)
def test_bad_values(tmp_path: Path, column: str, value: str, expect: str) -> None:
    _tracks_with(tmp_path, 3, column, value)  # data row 3 = file line 5
    with pytest.raises(DataError, match=rf"01_tracks\.csv: column '{column}', line 5: {expect}"):
        read_recording("highd", tmp_path, "01")


def test_bad_class(tmp_path: Path) -> None:
    round_files(tmp_path, meta=[
        dict(trackId=0, initialFrame=100, finalFrame=101, numFrames=2, width=1.8, length=4.5, **{"class": "car"}),
        dict(trackId=1, initialFrame=101, finalFrame=101, numFrames=1, width=1.8, length=4.5,
             **{"class": "hovercraft"}),
    ])
    with pytest.raises(DataError, match=r"09_tracksMeta\.csv: column 'class', line 3: unknown class 'hovercraft'; "
                                        r"valid labels.*pedestrian/bicycle"):
        read_recording("round", tmp_path, "09")


def test_bad_agent_type(tmp_path: Path) -> None:
    interaction_files(tmp_path)
    path = tmp_path / "vehicle_tracks_000.csv"
    path.write_text(path.read_text().replace("car", "ufo", 1))
    with pytest.raises(DataError, match=r"vehicle_tracks_000\.csv: column 'agent_type', line 2: unknown class 'ufo'"):
        read_recording("interaction", tmp_path, "000")


def test_frame_gap(tmp_path: Path) -> None:
    tracks = [dict(trackId=0, frame=f) for f in (100, 101, 103)] + [dict(trackId=1, frame=101)]
    meta = [dict(trackId=0, initialFrame=100, finalFrame=103, numFrames=3, width=1.8, length=4.5, **{"class": "car"}),
            dict(trackId=1, initialFrame=101, finalFrame=101, numFrames=1, width=1.8, length=4.5, **{"class": "car"})]
    round_files(tmp_path, tracks=tracks, meta=meta, rec={"duration": 0.12})
    with pytest.raises(DataError, match=r"09_tracks\.csv: track id '0': frames jump from 101 to 103 \(lines 3 and 4\)"):
        read_recording("round", tmp_path, "09")


def test_interaction_frame_gap_and_duplicate(tmp_path: Path) -> None:
    interaction_files(tmp_path, pedestrians=[
        dict(track_id="P4", frame_id=1, timestamp_ms=100, agent_type="pedestrian/bicycle"),
        dict(track_id="P4", frame_id=3, timestamp_ms=300, agent_type="pedestrian/bicycle"),
    ])
    with pytest.raises(DataError, match=r"pedestrian_tracks_000\.csv: track id 'P4': frames jump from 1 to 3"):
        read_recording("interaction", tmp_path, "000")
    interaction_files(tmp_path, pedestrians=[
        dict(track_id="P4", frame_id=1, timestamp_ms=100, agent_type="pedestrian/bicycle"),
        dict(track_id="P4", frame_id=1, timestamp_ms=100, agent_type="pedestrian/bicycle"),
    ])
    with pytest.raises(DataError, match=r"track id 'P4': frame 1 appears twice \(lines 2 and 3\)"):
        read_recording("interaction", tmp_path, "000")


@pytest.mark.parametrize(
    ("column", "value", "found"),
    [
        ("numFrames", 4, r"01_tracks\.csv has 3 rows, frames 1\.\.3"),
        ("initialFrame", 0, r"01_tracks\.csv has 3 rows, frames 1\.\.3"),
        ("finalFrame", 9, r"01_tracks\.csv has 3 rows, frames 1\.\.3"),
    ],
)
def test_tracks_meta_disagrees(tmp_path: Path, column: str, value: int, found: str) -> None:
    highd_files(tmp_path)
    meta = pd.read_csv(tmp_path / "01_tracksMeta.csv")
    meta.loc[0, column] = value
    meta.to_csv(tmp_path / "01_tracksMeta.csv", index=False)
    with pytest.raises(DataError, match=rf"01_tracksMeta\.csv: column '{column}', line 2: track id '7' "
                                        rf"states {column}={value} but {found}"):
        read_recording("highd", tmp_path, "01")


def test_tracks_meta_track_without_rows_and_unknown_id(tmp_path: Path) -> None:
    highd_files(tmp_path)
    meta = pd.read_csv(tmp_path / "01_tracksMeta.csv")
    pd.concat([meta, meta.iloc[[0]].assign(id=99)]).to_csv(tmp_path / "01_tracksMeta.csv", index=False)
    with pytest.raises(DataError, match=r"column 'numFrames', line 4: track id '99' .*has no rows for it"):
        read_recording("highd", tmp_path, "01")
    meta.iloc[[0]].to_csv(tmp_path / "01_tracksMeta.csv", index=False)  # drop id 3
    with pytest.raises(DataError, match=r"01_tracks\.csv: column 'id', line 2: track id 3 is not listed in "
                                        r"01_tracksMeta\.csv"):
        read_recording("highd", tmp_path, "01")


@pytest.mark.parametrize(
    ("rec", "expect"),
    [
        ({"duration": 10.0}, r"columns 'frameRate'/'duration', line 2: frames 1\.\.3 at frameRate 25 span 0\.080 s "
                             r"but duration is 10 s"),
        ({"frameRate": 100}, r".*frameRate 100 span 0\.020 s but duration is 0\.12 s"),
        ({"frameRate": 0}, r"column 'frameRate', line 2: expected a frame rate > 0, got 0"),
        ({"upperLaneMarkings": "1.0;x"}, r"column 'upperLaneMarkings', line 2: expected ';'-separated numbers"),
    ],
)
def test_recording_meta_disagrees(tmp_path: Path, rec: dict, expect: str) -> None:
    highd_files(tmp_path, rec=rec)
    with pytest.raises(DataError, match=r"01_recordingMeta\.csv: " + expect):
        read_recording("highd", tmp_path, "01")


def test_empty_recording(tmp_path: Path) -> None:
    highd_files(tmp_path, tracks=[])
    with pytest.raises(DataError, match=r"01_tracks\.csv: no data rows \(empty recording\)"):
        read_recording("highd", tmp_path, "01")
    interaction_files(tmp_path, vehicles=[], pedestrians=[])
    with pytest.raises(DataError, match=r"vehicle_tracks_000\.csv: no data rows"):
        read_recording("interaction", tmp_path, "000")
    (tmp_path / "01_tracks.csv").write_text("")
    with pytest.raises(DataError, match=r"01_tracks\.csv: empty file, no header line"):
        read_recording("highd", tmp_path, "01")


# ---------------------------------------------------------------- real header samples


def _shared(sub: str) -> Path:
    path = SHARED_FORMATS / sub
    if not path.is_dir():
        pytest.skip(f"real format samples not found at {path}")
    return path


def test_real_levelx_meta_samples() -> None:
    highd = _shared("highD")
    meta = read_recording_meta(highd / "01_recordingMeta.csv", "highd")
    assert meta.loc[0, ["recording_id", "frame_rate", "location"]].tolist() == [1, 25.0, 2]
    assert meta.loc[0, "duration"] == pytest.approx(0.04)
    np.testing.assert_allclose(meta.loc[0, "upper_lane_markings"], [8.51, 12.59, 16.43])
    np.testing.assert_allclose(meta.loc[0, "lower_lane_markings"], [21.0, 24.96, 28.8])
    tm = read_tracks_meta(highd / "01_tracksMeta.csv", "highd")
    assert tm["track_id"].tolist() == ["1", "2"]
    assert tm["width"].tolist() == [2.12, 1.92] and tm["length"].tolist() == [4.85, 4.24]
    assert tm["driving_direction"].tolist() == [2, 1] and tm["num_frames"].tolist() == [33, 130]

    for sub, source, location, rate, duration, classes in (
        ("rounD", "round", 1, 25.0, 1028.64, ["pedestrian", "pedestrian", "pedestrian", "bicycle", "bicycle"]),
        ("inD", "ind", 4, 25.0, 961.08, ["car", "car", "car", "truck", "car"]),
    ):
        folder = _shared(sub)
        assert b"\r\n" in (folder / "00_recordingMeta.csv").read_bytes()  # the CRLF quirk is really there
        meta = read_recording_meta(folder / "00_recordingMeta.csv", source)
        assert meta.loc[0, ["recording_id", "location", "frame_rate"]].tolist() == [0, location, rate]
        assert meta.loc[0, "duration"] == pytest.approx(duration)
        tm = read_tracks_meta(folder / "00_tracksMeta.csv", source)
        assert tm["cls"].tolist() == classes
        assert tm["track_id"].tolist() == ["0", "1", "2", "3", "4"]


def test_real_highd_tracks_sample(tmp_path: Path) -> None:
    highd = _shared("highD")
    # The sample's tracksMeta describes the full tracks (33 / 130 frames) while
    # its tracks.csv keeps only frames 1..2: the reader must notice.
    with pytest.raises(DataError, match=r"01_tracksMeta\.csv: column 'numFrames', line 2: track id '1' "
                                        r"states numFrames=33 but 01_tracks\.csv has 2 rows"):
        read_recording("highd", highd, "01")
    # Same real rows with tracksMeta trimmed to what tracks.csv holds.
    for name in ("01_tracks.csv", "01_recordingMeta.csv"):
        shutil.copy(highd / name, tmp_path / name)
    meta = pd.read_csv(highd / "01_tracksMeta.csv")
    meta[["finalFrame", "numFrames"]] = 2
    meta.to_csv(tmp_path / "01_tracksMeta.csv", index=False)
    assert list_recordings("highd", tmp_path) == ["01"]
    rec = read_recording("highd", tmp_path, "01")
    assert_canonical(rec)
    t = rec.tracks
    assert t["frame"].tolist() == [1, 2, 1, 2]
    # 362.26 + 4.85 / 2, 21.68 + 2.12 / 2; 162.75 + 4.24 / 2, 9.39 + 1.92 / 2.
    np.testing.assert_allclose(t["x"], [364.685, 366.155, 164.87, 163.70])
    np.testing.assert_allclose(t["y"], [22.74, 22.74, 10.35, 10.35])
    np.testing.assert_allclose(t["heading"], [0.0, 0.0, math.pi, math.pi])
    assert t["lane"].tolist() == [5, 5, 2, 2]
    assert rec.agents["cls"].tolist() == ["car", "car"]


def test_real_interaction_vehicle_sample() -> None:
    folder = _shared("INTERACTION")
    assert list_recordings("interaction", folder) == ["000"]
    rec = read_recording("interaction", folder, "000")
    assert_canonical(rec)
    assert rec.frame_rate == 10.0
    assert rec.agents["track_id"].tolist() == ["1", "2"]
    assert rec.tracks.groupby("track")["frame"].agg(["min", "max", "count"]).to_numpy().tolist() == [
        [1, 100, 100], [31, 100, 70]]
    # Constant velocity -> zero finite-difference acceleration.
    assert np.abs(rec.tracks[["ax", "ay"]].to_numpy()).max() == 0.0


def test_malformed_csv_and_meta_rows(tmp_path: Path) -> None:
    highd_files(tmp_path)
    path = tmp_path / "01_tracks.csv"
    lines = path.read_text().splitlines()
    lines[3] = lines[3].replace(",", ',"', 1)  # an unterminated quote on file line 4
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"01_tracks\.csv: not a well-formed CSV file: .*EOF inside string"):
        read_recording("highd", tmp_path, "01")

    meta = pd.read_csv(tmp_path / "01_tracksMeta.csv")
    meta.loc[1, "drivingDirection"] = 3
    meta.to_csv(tmp_path / "01_tracksMeta.csv", index=False)
    with pytest.raises(DataError, match=r"01_tracksMeta\.csv: column 'drivingDirection', line 3: expected 1 or 2, got 3"):
        read_tracks_meta(tmp_path / "01_tracksMeta.csv", "highd")
    meta.loc[1, ["id", "drivingDirection"]] = [7, 1]
    meta.to_csv(tmp_path / "01_tracksMeta.csv", index=False)
    with pytest.raises(DataError, match=r"01_tracksMeta\.csv: column 'id', line 3: track id 7 appears twice"):
        read_tracks_meta(tmp_path / "01_tracksMeta.csv", "highd")


def test_text_columns_with_spaced_header_keep_string_ids(tmp_path: Path) -> None:
    interaction_files(tmp_path, pedestrians=[])
    path = tmp_path / "vehicle_tracks_000.csv"
    lines = path.read_text().splitlines()
    lines[0] = lines[0].replace("track_id", " track_id ")
    path.write_bytes("\r\n".join(lines).encode())
    rec = read_recording("interaction", tmp_path, "000")
    assert rec.agents["track_id"].tolist() == ["2", "10"]


def test_per_track_gradient_matches_np_gradient_per_block() -> None:
    from trajpred.data.readers.assemble import per_track_gradient

    rng = np.random.default_rng(0)
    lengths = [1, 2, 5, 1, 7]
    track = np.repeat(np.arange(len(lengths)), lengths)
    values = rng.normal(size=len(track))
    got = per_track_gradient(values, track, 0.2)
    blocks = np.split(values, np.cumsum(lengths)[:-1])
    want = np.concatenate([np.gradient(b, 0.2) if len(b) > 1 else np.zeros(1) for b in blocks])
    np.testing.assert_allclose(got, want)


def test_non_utf8_header_is_a_one_line_error(tmp_path: Path) -> None:
    from trajpred.data.readers.csvio import read_table

    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"frame,x\xff\n1,2\n")
    with pytest.raises(DataError, match=r"bad\.csv: not UTF-8 text"):
        read_table(bad, expected_header=("frame", "x"), integer=("frame",))
    late = tmp_path / "late.csv"
    late.write_bytes(b"frame,x\n" + b"1,2\n" * 5000 + b"1,\xff\n")
    with pytest.raises(DataError, match=r"late\.csv: not a well-formed CSV file"):
        read_table(late, expected_header=("frame", "x"), integer=("frame",), numeric=("x",))


def test_unreadable_file_is_a_one_line_error(tmp_path: Path, monkeypatch) -> None:
    import builtins

    from trajpred.data.readers.csvio import read_table

    locked = tmp_path / "locked.csv"
    locked.write_text("frame,x\n1,2\n")
    real_open = builtins.open

    def denying_open(file, *args, **kwargs):  # root reads any file: deny this one as a permission would
        if str(file) == str(locked):
            raise PermissionError(13, "Permission denied", str(file))
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", denying_open)
    with pytest.raises(DataError, match=r"locked\.csv: cannot read: Permission denied"):
        read_table(locked, expected_header=("frame", "x"), integer=("frame",))


@pytest.mark.parametrize(
    "where, column, value",
    [("tracks", "xCenter", "1e30"), ("tracks", "yCenter", "-2e5"), ("tracks", "xVelocity", "500"),
     ("tracks", "yAcceleration", "-80"), ("meta", "width", "0"), ("meta", "length", "-4.5"), ("meta", "width", "45")],
)
def test_physically_impossible_values_are_refused(tmp_path: Path, where: str, column: str, value: str) -> None:
    round_files(tmp_path)
    path = tmp_path / ("09_tracks.csv" if where == "tracks" else "09_tracksMeta.csv")
    lines = path.read_bytes().decode().split("\r\n")
    header = lines[0].split(",")
    fields = lines[2].split(",")
    fields[header.index(column)] = value
    lines[2] = ",".join(fields)
    path.write_bytes("\r\n".join(lines).encode())
    with pytest.raises(DataError, match=rf"{path.name}: column '{column}', line 3: value .* is outside the physical bounds"):
        read_recording("round", tmp_path, "09")


def test_scene_centre_fallback_ignores_a_stray_track() -> None:
    from trajpred.data.preprocess import scene_centre
    from trajpred.data.protocol import Protocol

    tracks = pd.DataFrame({"x": [1.0, 2.0, 3.0, 9e4], "y": [-1.0, 0.0, 1.0, 9e4]})
    rec = Recording(source="interaction", name="x", frame_rate=10.0, location=0, tracks=tracks,
                    agents=pd.DataFrame())
    np.testing.assert_allclose(scene_centre(rec, Protocol(source="interaction", obs_len=15)), [2.5, 0.5])
