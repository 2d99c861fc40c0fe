"""Tests of the SUMO-simulated default data (trajpred.data.simulate).

Short simulations (30 s recorded after the warm-up) keep the module fast; the
full default dataset is generated only by the ``slow`` test.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from trajpred.data.simulate import (
    MANIFEST_NAME,
    SCENE_CENTRE,
    SimulationError,
    default_params,
    simulate_recordings,
    sumo_tools,
)
from trajpred.data.simulate.fcd import gradient, keep_longest_run, rolling_mean
from trajpred.data.simulate.highd_columns import lane_ids
from trajpred.data.levelx_schema import (
    DRONE_RECORDING_META,
    DRONE_TRACKS,
    DRONE_TRACKS_META,
    HIGHD_RECORDING_META,
    HIGHD_TRACKS,
    HIGHD_TRACKS_META,
)
from trajpred.errors import ConfigError, DataError

REPO = Path(__file__).resolve().parents[2]
SHORT = {"num_recordings": 1, "duration_s": 30.0}


def _formats_dir() -> Path | None:
    """``shared/data/formats`` next to or inside the checkout, if there is one."""
    for cand in (REPO / "shared" / "data" / "formats", REPO.parent / "shared" / "data" / "formats"):
        if cand.is_dir():
            return cand
    return None


def _header(path: Path) -> list[str]:
    with path.open(encoding="utf-8") as fh:
        return fh.readline().strip().split(",")


@pytest.fixture(scope="module")
def highway_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "highway"
    simulate_recordings("highway", out, seed=7, **SHORT)
    return out


@pytest.fixture(scope="module")
def roundabout_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "roundabout"
    simulate_recordings("roundabout", out, seed=7, **SHORT)
    return out


# --------------------------------------------------------------------------- schema


@pytest.mark.parametrize(
    ("scene", "dataset", "columns"),
    [
        ("highway", "highD", {"tracks": HIGHD_TRACKS, "tracksMeta": HIGHD_TRACKS_META,
                              "recordingMeta": HIGHD_RECORDING_META}),
        ("roundabout", "rounD", {"tracks": DRONE_TRACKS, "tracksMeta": DRONE_TRACKS_META,
                                 "recordingMeta": DRONE_RECORDING_META}),
    ],
)  # fmt: skip
def test_headers_are_the_real_ones(
    scene: str, dataset: str, columns: dict[str, tuple[str, ...]], request: pytest.FixtureRequest
) -> None:
    out: Path = request.getfixturevalue(f"{scene}_dir")
    formats = _formats_dir()
    for kind, expected in columns.items():
        written = _header(out / f"01_{kind}.csv")
        assert written == list(expected), kind
        samples = sorted((formats / dataset).glob(f"*_{kind}.csv")) if formats else []
        for sample in samples:
            real = _header(sample)
            if len(real) == len(written):
                assert written == real, f"{kind} header differs from {sample}"
            else:  # a trimmed sample: its columns must appear in the same order
                it = iter(written)
                assert all(c in it for c in real), f"{kind}: {sample} columns not a subsequence"


# --------------------------------------------------------------------------- highway


def _load_highd(out: Path) -> tuple[pd.DataFrame, pd.DataFrame, pd.Series]:
    tracks = pd.read_csv(out / "01_tracks.csv")
    meta = pd.read_csv(out / "01_tracksMeta.csv")
    rec = pd.read_csv(out / "01_recordingMeta.csv").iloc[0]
    return tracks, meta, rec


def test_highway_directions_lanes_and_boxes(highway_dir: Path) -> None:
    tracks, meta, rec = _load_highd(highway_dir)
    upper = np.array([float(v) for v in rec["upperLaneMarkings"].split(";")])
    lower = np.array([float(v) for v in rec["lowerLaneMarkings"].split(";")])
    assert len(upper) == len(lower) == 4 and upper.max() < lower.min()
    assert rec["frameRate"] == 25
    df = tracks.merge(meta[["id", "drivingDirection", "class"]], on="id")
    cx = df["x"] + df["width"] / 2
    cy = df["y"] + df["height"] / 2
    d1 = df["drivingDirection"] == 1
    assert d1.any() and (~d1).any()
    # Direction 1: upper carriageway, towards -x; direction 2: lower, towards +x.
    assert (df.loc[d1, "xVelocity"] < 0).all() and (df.loc[~d1, "xVelocity"] > 0).all()
    assert (cy[d1] > upper.min()).all() and (cy[d1] < upper.max()).all()
    assert (cy[~d1] > lower.min()).all() and (cy[~d1] < lower.max()).all()
    # laneId = 1 + number of markings above the centre.
    markings = np.concatenate([upper, lower])
    expected = 1 + (cy.to_numpy()[:, None] > markings[None, :]).sum(axis=1)
    assert (df["laneId"].to_numpy() == expected).all()
    # Whole boxes inside the ~420 m section; trucks wider and longer than cars.
    assert (df["x"] >= 0).all() and (df["x"] + df["width"] <= 420.0 + 1e-6).all()
    assert set(meta["class"]) <= {"Car", "Truck"}
    assert (df["width"] > df["height"]).all()
    assert rec["numVehicles"] == len(meta) == rec["numCars"] + rec["numTrucks"]


def test_highway_tracks_contiguous_and_consistent(highway_dir: Path) -> None:
    tracks, meta, rec = _load_highd(highway_dir)
    assert tracks["frame"].min() == 1
    g = tracks.groupby("id")["frame"]
    assert (g.diff().dropna() == 1).all(), "each track's frames are consecutive"
    m = meta.set_index("id")
    assert (g.min() == m["initialFrame"]).all() and (g.max() == m["finalFrame"]).all()
    assert (g.size() == m["numFrames"]).all() and (m["numFrames"] >= 25).all()
    changes = tracks.groupby("id")["laneId"].apply(lambda s: int((s.diff().fillna(0) != 0).sum()))
    assert (changes == m["numLaneChanges"]).all()
    # Velocities agree with the motion of the box (central differences).
    t = tracks.sort_values(["id", "frame"])
    same = t["id"].shift(-1) == t["id"]
    vx_fd = (t["x"].shift(-1) - t["x"]) / 0.04
    err = (vx_fd - (t["xVelocity"] + t["xVelocity"].shift(-1)) / 2)[same].abs()
    assert err.median() < 0.1 and err.quantile(0.99) < 1.0
    assert rec["duration"] == pytest.approx((tracks["frame"].max() - tracks["frame"].min()) / 25)


def test_lane_ids_follow_highd_example() -> None:
    # Real recording 01 (2 lanes per direction).
    markings = np.array([8.51, 12.59, 16.43, 21.00, 24.96, 28.80])
    assert lane_ids(np.array([9.39, 21.68, 14.0, 27.0]), markings).tolist() == [2, 5, 3, 6]


# --------------------------------------------------------------------------- roundabout


def test_roundabout_scene_and_kinematics(roundabout_dir: Path) -> None:
    tracks = pd.read_csv(roundabout_dir / "01_tracks.csv")
    meta = pd.read_csv(roundabout_dir / "01_tracksMeta.csv")
    rec = pd.read_csv(roundabout_dir / "01_recordingMeta.csv").iloc[0]
    assert rec["locationId"] == 0 and rec["frameRate"] == 25
    assert set(meta["class"]) <= {"car", "truck", "van", "bicycle", "pedestrian"}
    assert rec["numTracks"] == len(meta) == rec["numVehicles"] + rec["numVRUs"]
    r = np.hypot(tracks["xCenter"] - SCENE_CENTRE[0], tracks["yCenter"] - SCENE_CENTRE[1])
    assert r.max() < 100.0
    assert tracks["frame"].min() == 0
    m = meta.set_index("trackId")
    g = tracks.groupby("trackId")["frame"]
    assert (g.diff().dropna() == 1).all()
    assert (g.min() == m["initialFrame"]).all() and (g.size() == m["numFrames"]).all()
    assert (tracks["trackLifetime"] == tracks["frame"] - tracks["trackId"].map(m["initialFrame"])).all()
    # Heading (degrees, CCW from +x) points along the velocity of moving agents ...
    speed = np.hypot(tracks["xVelocity"], tracks["yVelocity"])
    moving = speed > 0.5
    vel_dir = np.degrees(np.arctan2(tracks["yVelocity"], tracks["xVelocity"]))
    off = (vel_dir - tracks["heading"] + 180.0) % 360.0 - 180.0
    assert off[moving].abs().max() < 1.0
    assert ((tracks["heading"] >= 0) & (tracks["heading"] < 360)).all()
    # ... and along the actual displacement (cars, vans, bicycles above 2 m/s).
    df = tracks.merge(meta[["trackId", "class"]], on="trackId").sort_values(["trackId", "frame"])
    nxt = df.groupby("trackId")[["xCenter", "yCenter"]].shift(-3)
    prv = df.groupby("trackId")[["xCenter", "yCenter"]].shift(3)
    disp = np.degrees(np.arctan2(nxt["yCenter"] - prv["yCenter"], nxt["xCenter"] - prv["xCenter"]))
    sel = nxt["xCenter"].notna() & prv["xCenter"].notna() & (np.hypot(df["xVelocity"], df["yVelocity"]) > 2.0)
    sel &= df["class"].isin(["car", "van", "bicycle"])
    off = ((disp - df["heading"] + 180.0) % 360.0 - 180.0)[sel].abs()
    assert len(off) > 0 and off.quantile(0.99) < 10.0
    # Longitudinal velocity is the speed for forward-moving vehicles.
    assert np.allclose(tracks["lonVelocity"], speed, atol=2e-3)


# --------------------------------------------------------------------------- determinism & cache


def test_same_seed_same_bytes_other_seed_differs(roundabout_dir: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    other = tmp_path / "other"
    simulate_recordings("roundabout", again, seed=7, **SHORT)
    simulate_recordings("roundabout", other, seed=8, **SHORT)
    for kind in ("tracks", "tracksMeta", "recordingMeta"):
        name = f"01_{kind}.csv"
        assert (again / name).read_bytes() == (roundabout_dir / name).read_bytes(), name
    assert (other / "01_tracks.csv").read_bytes() != (roundabout_dir / "01_tracks.csv").read_bytes()


@pytest.mark.parametrize("scene", ["highway", "roundabout"])
def test_cache_hit_does_not_rerun(scene: str, request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    out: Path = request.getfixturevalue(f"{scene}_dir")
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}

    def no_sumo(*args: object, **kwargs: object) -> None:
        raise AssertionError("SUMO must not run on a cache hit")

    monkeypatch.setattr(sumo_tools, "run_tool", no_sumo)
    t0 = time.perf_counter()
    paths = simulate_recordings(scene, out, seed=7, **SHORT)  # type: ignore[arg-type]
    assert time.perf_counter() - t0 < 2.0
    assert paths == [out / "01_tracks.csv"]
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    assert (out / MANIFEST_NAME).is_file()


def test_other_request_replaces_older_simulation(tmp_path: Path) -> None:
    out = tmp_path / "rb"
    simulate_recordings("roundabout", out, seed=3, num_recordings=2, duration_s=10.0)
    assert (out / "02_tracks.csv").is_file()
    paths = simulate_recordings("roundabout", out, seed=3, num_recordings=1, duration_s=10.0)
    assert paths == [out / "01_tracks.csv"]
    assert not (out / "02_tracks.csv").exists()
    assert _leftovers(tmp_path, "rb") == []


def _leftovers(parent: Path, name: str) -> list[str]:
    return [p.name for p in parent.iterdir() if p.name.startswith(f".{name}.")]


def test_invalid_parameters_write_nothing(tmp_path: Path) -> None:
    out = tmp_path / "bad"
    for kwargs in (
        {"num_recordings": 0, "duration_s": 30.0, "seed": 1},
        {"num_recordings": 1, "duration_s": -1.0, "seed": 1},
        {"num_recordings": 1, "duration_s": 30.0, "seed": -3},
    ):
        with pytest.raises(ConfigError):
            simulate_recordings("highway", out, **kwargs)  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        simulate_recordings("motorway", out, **SHORT, seed=1)  # type: ignore[arg-type]
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_failed_sumo_run_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "bin" / "fake_sumo"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho 'Error: simulated failure' >&2\nexit 3\n")
    fake.chmod(0o755)
    sumo_tools.sumo_version()  # cache the real version before the binary is faked
    real = sumo_tools.find_binary
    monkeypatch.setattr(sumo_tools, "find_binary", lambda name: fake if name == "sumo" else real(name))
    out = tmp_path / "data" / "roundabout"
    with pytest.raises(SimulationError, match="simulated failure"):
        simulate_recordings("roundabout", out, seed=1, **SHORT)
    assert not out.exists()
    assert _leftovers(out.parent, out.name) == []


def test_refuses_to_replace_foreign_directory(tmp_path: Path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(DataError, match="not a simulated dataset"):
        simulate_recordings("highway", out, seed=1, **SHORT)
    assert (out / "notes.txt").read_text() == "keep me"


def test_missing_binary_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sumo_tools, "sumo_home", lambda: None)
    monkeypatch.setattr(sumo_tools.shutil, "which", lambda name: None)
    with pytest.raises(SimulationError, match="eclipse-sumo"):
        sumo_tools.find_binary("netconvert")


# --------------------------------------------------------------------------- helpers


def test_keep_longest_run_and_per_track_smoothing() -> None:
    df = pd.DataFrame({"track": [0] * 8 + [1] * 3, "step": [0, 1, 2, 3, 4, 5, 6, 7, 3, 4, 5]})
    visible = np.array([1, 1, 0, 1, 1, 1, 0, 1, 1, 1, 1], dtype=bool)
    kept = keep_longest_run(df, visible, min_steps=3)
    assert kept["track"].tolist() == [0, 0, 0, 1, 1, 1]
    assert kept["step"].tolist() == [3, 4, 5, 3, 4, 5]
    track = np.array([0, 0, 0, 0, 1, 1])
    vals = np.array([0.0, 1.0, 2.0, 3.0, 10.0, 20.0])
    # Centred, shrinking at the ends, never mixing tracks.
    assert rolling_mean(vals, track, half_width=1).tolist() == [0.0, 1.0, 2.0, 3.0, 10.0, 20.0]
    assert gradient(vals, track, dt=0.5).tolist() == [2.0, 2.0, 2.0, 2.0, 20.0, 20.0]


def test_default_params() -> None:
    for scene in ("highway", "roundabout"):
        params = default_params(scene)  # type: ignore[arg-type]
        assert set(params) == {"num_recordings", "duration_s", "seed"}
    with pytest.raises(ConfigError):
        default_params("city")  # type: ignore[arg-type]


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["highway", "roundabout"])
def test_default_dataset_size_and_budget(scene: str, tmp_path: Path) -> None:
    """The default dataset: enough agents, generated well within the budget."""
    t0 = time.perf_counter()
    paths = simulate_recordings(scene, tmp_path / scene, **default_params(scene))  # type: ignore[arg-type]
    elapsed = time.perf_counter() - t0
    meta = pd.concat(pd.read_csv(str(p).replace("_tracks.csv", "_tracksMeta.csv")) for p in paths)
    if scene == "highway":
        assert len(meta) >= 1000 and (meta["numFrames"] >= 15 * 25).sum() >= 300
        assert meta["numLaneChanges"].sum() >= 150
    else:
        assert meta["class"].isin(["car", "truck", "van"]).sum() >= 400
        assert (meta["class"] == "pedestrian").sum() >= 20 and (meta["class"] == "bicycle").sum() >= 5
    # Generous for a loaded 2-core machine; the target is about 1 min per scene.
    assert elapsed < 240.0
