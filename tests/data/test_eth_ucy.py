"""ETH/UCY: reader, Social-GAN windows, causal features and the CV protocol check."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from trajpred.data.preprocess import preprocess_recording
from trajpred.data.protocol import Protocol
from trajpred.data.readers import list_recordings, read_recording
from trajpred.data.readers.eth_ucy import SCENES
from trajpred.errors import DataError

REPO = Path(__file__).resolve().parents[2]
SHARED_ETH_UCY = REPO.parent / "shared" / "data" / "eth_ucy"
DT = 0.4


def protocol(**kw) -> Protocol:
    args = dict(source="eth_ucy", obs_len=8, pred_len=12, sample_rate=2.5, stride=1, windows="scene",
                min_agents=2, target_classes=("pedestrian",))
    return Protocol(**{**args, **kw})


def write_txt(path: Path, rows: list[tuple]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join("\t".join(f"{v}" for v in row) + "\n" for row in rows))
    return path


def walker(ped: int, frames: range, *, x0: float, vx: float, y0: float = 0.0, vy: float = 0.0,
           step: int = 10) -> list[tuple]:
    """Rows of a pedestrian walking at constant velocity (per 0.4 s annotation)."""
    return [(f * step, float(ped), x0 + vx * DT * k, y0 + vy * DT * k) for k, f in enumerate(frames)]


# ---------------------------------------------------------------- reader


def test_reader_frames_backward_differences_and_folder_split(tmp_path: Path) -> None:
    rows = [(100, 1.0, 0.0, 0.0), (110, 1.0, 1.0, 0.0), (120, 1.0, 3.0, 1.0), (130, 1.0, 6.0, 1.0),
            (110, 2.0, 5.0, 5.0)]
    write_txt(tmp_path / "val" / "a.txt", rows[::-1])  # out of order on purpose
    assert list_recordings("eth_ucy", tmp_path) == ["val/a"]
    rec = read_recording("eth_ucy", tmp_path, "val/a")
    assert rec.split == "val" and rec.frame_rate == 2.5 and rec.source == "eth_ucy"
    t = rec.tracks
    p1 = t[t["track"] == 0]
    assert p1["frame"].tolist() == [0, 1, 2, 3]
    # Backward differences: (p_t - p_{t-1}) / 0.4, 0 at the first row.
    np.testing.assert_allclose(p1["vx"], [0.0, 2.5, 5.0, 7.5])
    np.testing.assert_allclose(p1["vy"], [0.0, 0.0, 2.5, 0.0])
    # Accelerations: backward differences of those, 0 at the first two rows.
    np.testing.assert_allclose(p1["ax"], [0.0, 0.0, 6.25, 6.25])
    np.testing.assert_allclose(p1["ay"], [0.0, 0.0, 6.25, -6.25])
    np.testing.assert_allclose(p1["heading"], [0.0, 0.0, np.arctan2(2.5, 5.0), 0.0])
    p2 = t[t["track"] == 1]
    assert p2["frame"].tolist() == [1] and p2["vx"].tolist() == [0.0]
    assert rec.agents["cls"].tolist() == ["pedestrian", "pedestrian"]
    assert rec.agents["track_id"].tolist() == ["1", "2"]


def test_reader_splits_a_pedestrian_at_a_gap(tmp_path: Path) -> None:
    rows = walker(4, range(0, 3), x0=0.0, vx=1.0) + walker(4, range(5, 7), x0=9.0, vx=1.0)
    write_txt(tmp_path / "train" / "g.txt", rows + [(30, 1.0, 0.0, 0.0), (40, 1.0, 0.0, 0.0)])
    rec = read_recording("eth_ucy", tmp_path, "train/g")
    assert rec.agents["track_id"].tolist() == ["1", "4#0", "4#1"]
    second = rec.tracks[rec.tracks["track"] == 2]
    assert second["frame"].tolist() == [5, 6]
    assert second["vx"].tolist() == [0.0, pytest.approx(1.0)]  # no difference across the gap


@pytest.mark.parametrize(
    "rows, expect",
    [
        ([(0, 1, 0.0, 0.0), (10, 1, 1.0)], "line 2: expected 4 tab-separated fields"),
        ([(0, 1, 0.0, 0.0), (10, 1, 1.0, 0.0, 7)], "line 2: expected 4 tab-separated fields"),
        ([(0, 1, 0.0, 0.0), (10, 1, "abc", 0.0)], "column 'x', line 2: expected a finite number, got 'abc'"),
        ([(0, 1, 0.0, "nan"), (10, 1, 1.0, 0.0)], "column 'y', line 1: expected a finite number"),
        ([(0, 1.5, 0.0, 0.0)], "column 'ped', line 1: expected a whole number"),
        ([(0, 1, 0.0, 0.0), (10, 1, 1.0, 0.0), (0, 1, 0.5, 0.0)],
         "pedestrian 1 appears twice in frame 0 (lines 1 and 3)"),
        ([(0, 1, 0.0, 0.0), (10, 1, 1.0, 0.0), (20, 1, 2.0, 0.0), (25, 2, 0.0, 0.0), (30, 1, 3.0, 0.0)],
         "line 4: uneven frame steps: frame 25 is not on the file's grid of one annotation every 10 frames"),
    ],
)
def test_malformed_files_name_file_and_line(tmp_path: Path, rows, expect: str) -> None:
    path = write_txt(tmp_path / "test" / "bad.txt", rows)
    with pytest.raises(DataError) as err:
        read_recording("eth_ucy", tmp_path, "test/bad")
    assert str(path) in str(err.value) and expect in str(err.value)
    assert "\n" not in str(err.value)


def test_non_utf8_and_empty_files(tmp_path: Path) -> None:
    (tmp_path / "test").mkdir()
    (tmp_path / "test" / "bin.txt").write_bytes(b"0\t1\t0.0\t\xff\n")
    with pytest.raises(DataError, match=r"bin\.txt: not UTF-8 text"):
        read_recording("eth_ucy", tmp_path, "test/bin")
    (tmp_path / "test" / "empty.txt").write_text("\n\n")
    with pytest.raises(DataError, match=r"empty\.txt: no data rows"):
        read_recording("eth_ucy", tmp_path, "test/empty")


def test_bad_file_through_the_cli_is_one_line_with_exit_2(tmp_path: Path) -> None:
    scene = tmp_path / "raw" / "toy"
    for split in ("train", "val", "test"):
        write_txt(scene / split / f"{split}.txt", walker(1, range(20), x0=0, vx=1) + walker(2, range(20), x0=5, vx=1))
    write_txt(scene / "test" / "broken.txt", [(0, 1, 0.0, 0.0), (10, 1, "oops", 0.0)])
    cmd = [sys.executable, str(REPO / "run.py"), "data=eth_ucy", f"data.raw_dir={tmp_path / 'raw'}",
           "data.scene=toy", "model=cv", "preset=tiny", f"cache_dir={tmp_path / 'cache'}",
           f"hydra.run.dir={tmp_path / 'run'}"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert "broken.txt: column 'x', line 2: expected a finite number, got 'oops'" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not list((tmp_path / "cache").rglob("manifest.json"))
    missing = subprocess.run([*cmd[:4], "data.scene=nope", *cmd[5:]], cwd=REPO, capture_output=True,
                             text=True, timeout=300)
    assert missing.returncode == 2 and "data.scene=nope: no folder" in missing.stderr and "toy" in missing.stderr


# ---------------------------------------------------------------- windows


def test_scene_windows_keep_agents_present_in_all_20_frames(tmp_path: Path) -> None:
    rows = (walker(1, range(0, 22), x0=0.0, vx=1.0)  # frames 0..21: in windows starting 0, 1, 2
            + walker(2, range(1, 21), x0=0.0, vx=-1.0, y0=2.0)  # 1..20: only window 1
            + walker(3, range(0, 19), x0=5.0, vx=0.5))  # 19 frames: never
    write_txt(tmp_path / "test" / "w.txt", rows)
    rec = read_recording("eth_ucy", tmp_path, "test/w")
    arrays = preprocess_recording(rec, protocol())
    # min_agents=2: only the window starting at frame 1 has two full agents.
    assert arrays["meta"][:, 1].tolist() == [1]
    assert arrays["node_valid"].tolist() == [[True, True]]
    assert arrays["split"].tolist() == [2]
    assert arrays["present"].all()
    feat = arrays["feat"][0]  # [N, 20, 9]
    # Origin: the agents' mean position at the last observed step (window step 7 = frame 8).
    p1, p2 = np.array([8 * DT, 0.0]), np.array([-7 * DT, 2.0])
    np.testing.assert_allclose(arrays["origin"][0], (p1 + p2) / 2, atol=1e-6)
    np.testing.assert_allclose(feat[0, 7, :2], p1 - (p1 + p2) / 2, atol=1e-5)
    np.testing.assert_allclose(feat[:, :, 7:], 0.0)  # no map context
    np.testing.assert_allclose(feat[0, 3:, 2:4], [[1.0, 0.0]] * 17, atol=1e-5)
    assert arrays["static"][0, :, 5].tolist() == [1.0, 1.0]  # pedestrian one-hot
    one = preprocess_recording(rec, protocol(min_agents=1))
    assert one["meta"][:, 1].tolist() == [0, 1, 2]
    assert one["node_valid"].sum(axis=1).tolist() == [1, 2, 1]


def test_derived_features_never_read_the_future(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    rows = []
    for ped in range(4):
        frames = range(ped, ped + 30)
        xy = np.cumsum(rng.normal(size=(30, 2)) * 0.5, axis=0)
        rows += [(f * 10, float(ped), round(x, 3), round(y, 3)) for f, (x, y) in zip(frames, xy)]
    write_txt(tmp_path / "train" / "c.txt", rows)
    base = preprocess_recording(read_recording("eth_ucy", tmp_path, "train/c"), protocol())
    for sample in range(len(base["meta"])):
        f0 = int(base["meta"][sample, 1])
        last_obs = f0 + 7
        # Move every position after the last observed frame of this window.
        changed = [(f, p, x + (37.0 if f // 10 > last_obs else 0.0), y - (11.0 if f // 10 > last_obs else 0.0))
                   for f, p, x, y in rows]
        write_txt(tmp_path / "train" / "c.txt", changed)
        moved = preprocess_recording(read_recording("eth_ucy", tmp_path, "train/c"), protocol())
        assert moved["meta"].tolist() == base["meta"].tolist()
        valid = base["node_valid"][sample]
        np.testing.assert_array_equal(moved["feat"][sample][valid, :8], base["feat"][sample][valid, :8])
        np.testing.assert_array_equal(moved["origin"][sample], base["origin"][sample])
        assert not np.allclose(moved["feat"][sample][valid, 8:, :2], base["feat"][sample][valid, 8:, :2])
    write_txt(tmp_path / "train" / "c.txt", rows)


# ---------------------------------------------------------------- real data


#: Constant velocity (last position + last displacement per step) on the test
#: files, computed independently of this project (the ETH/UCY issue).
REFERENCE_CV = {"eth": (0.995, 2.234), "hotel": (0.323, 0.617), "univ": (0.524, 1.165),
                "zara1": (0.431, 0.960), "zara2": (0.326, 0.728)}


@pytest.mark.skipif(not SHARED_ETH_UCY.is_dir(), reason="../shared/data/eth_ucy not present")
@pytest.mark.parametrize("scene", ["eth", "zara1"])
def test_constant_velocity_reproduces_the_reference_on_real_scenes(scene: str, tmp_path: Path) -> None:
    from trajpred.data.datamodule import TrajectoryDataModule
    from trajpred.metrics.functional import ade, fde
    from trajpred.models.baselines.kinematic import ConstantVelocity

    dm = TrajectoryDataModule(name=f"eth_ucy_{scene}", source="eth_ucy", raw_dir=str(SHARED_ETH_UCY), scene=scene,
                              cache_dir=str(tmp_path), batch_size=4096, preprocess_workers=1,
                              **{k: v for k, v in protocol().to_dict().items() if k != "source"})
    dm.prepare_data()
    dm.setup()
    batch = next(iter(dm.test_dataloader()))
    pred = ConstantVelocity(pred_len=12, dt=DT)(batch)
    mask = batch.fut_mask
    assert bool(mask.all())  # every agent of a window has its whole future
    got = (float(ade(pred.mean, batch.y[..., :2], mask)), float(fde(pred.mean, batch.y[..., :2], mask)))
    assert got == pytest.approx(REFERENCE_CV[scene], abs=0.02)
    assert len(dm.datasets["test"]) == {"eth": 70, "zara1": 602}[scene]


@pytest.mark.skipif(not SHARED_ETH_UCY.is_dir(), reason="../shared/data/eth_ucy not present")
def test_every_shared_scene_lists_all_three_splits() -> None:
    for scene in SCENES:
        names = list_recordings("eth_ucy", SHARED_ETH_UCY / scene)
        assert {n.split("/")[0] for n in names} == {"train", "val", "test"}
