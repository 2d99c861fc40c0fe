"""ETH/UCY ``data.val_location``: validation on a training location held out whole."""
from __future__ import annotations

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from trajpred.data.readers import list_recordings
from trajpred.data.readers.eth_ucy import (
    AUTO_VAL_LOCATION,
    SCENE_LOCATION,
    SCENES,
    location_of,
    resolve_val_location,
    splits_holding_out,
)
from trajpred.errors import ConfigError, DataError
from trajpred.run_settings import changed_settings

SHARED_ETH_UCY = Path(__file__).resolve().parents[3] / "shared" / "data" / "eth_ucy"

#: The ETH fold's files, as in Social GAN's copy.
ETH_FOLD = ["test/biwi_eth",
            "train/biwi_hotel_train", "train/crowds_zara01_train", "train/crowds_zara03_train",
            "train/students001_train", "train/uni_examples_train",
            "val/biwi_hotel_val", "val/crowds_zara01_val", "val/students001_val"]


def test_file_stems_map_to_their_recording_place() -> None:
    assert [location_of(s) for s in ("biwi_eth", "biwi_hotel_val", "students003", "uni_examples_train",
                                     "crowds_zara03_train", "my_plaza")] == ["eth", "hotel", "univ", "univ",
                                                                             "zara", None]


def test_holding_out_hotel_makes_all_its_files_validation_and_drops_the_other_val_files() -> None:
    assert splits_holding_out(ETH_FOLD, "hotel", folder=Path("eth")) == {
        "test/biwi_eth": "test",
        "train/biwi_hotel_train": "val",
        "val/biwi_hotel_val": "val",
        "train/crowds_zara01_train": "train",
        "train/crowds_zara03_train": "train",
        "train/students001_train": "train",
        "train/uni_examples_train": "train",
    }
    # ZARA is three files from one camera: all of them leave training
    zara = splits_holding_out(ETH_FOLD, "zara", folder=Path("eth"))
    assert sorted(n for n, s in zara.items() if s == "val") == [
        "train/crowds_zara01_train", "train/crowds_zara03_train", "val/crowds_zara01_val"]
    assert sorted(n for n, s in zara.items() if s == "train") == [
        "train/biwi_hotel_train", "train/students001_train", "train/uni_examples_train"]


def test_no_location_keeps_the_folder_splits() -> None:
    assert splits_holding_out(ETH_FOLD, None, folder=Path("eth")) == {n: n.split("/")[0] for n in ETH_FOLD}


def test_auto_is_a_fixed_table_and_never_the_test_place() -> None:
    assert [resolve_val_location(s, "auto") for s in SCENES] == ["hotel", "eth", "hotel", "hotel", "hotel"]
    assert resolve_val_location("zara1", " Univ ") == "univ"
    assert resolve_val_location("eth", None) is None
    for scene, location in AUTO_VAL_LOCATION.items():
        assert location != SCENE_LOCATION[scene]


@pytest.mark.parametrize("scene, value, expect", [
    ("zara1", "zara", r"data.val_location=zara: the test scene zara1 was recorded there"),
    ("eth", "eth", r"data.val_location=eth: the test scene eth"),
    ("eth", "zara2", r"data.val_location=zara2: unknown location; expected null, auto or one of eth, hotel"),
    ("plaza", "auto", r"data.val_location=auto: no fixed validation location for data.scene=plaza"),
])
def test_bad_locations_name_the_setting(scene: str, value: str, expect: str) -> None:
    with pytest.raises(ConfigError, match=expect):
        resolve_val_location(scene, value)


def test_a_location_without_files_is_a_data_error() -> None:
    with pytest.raises(DataError, match=r"data.val_location=eth: eth has no train/ or val/ file recorded there "
                                        r"\(file names starting biwi_eth\)"):
        splits_holding_out(ETH_FOLD, "eth", folder=Path("eth"))


def _write_walkers(path: Path, n_frames: int) -> None:
    """Two pedestrians present in all ``n_frames`` annotations: ``n_frames - 19`` 20-frame windows."""
    rows = [(10 * k, 1, 0.5 * k, 0.0) for k in range(n_frames)] + [(10 * k, 2, 3.0, 0.4 * k) for k in range(n_frames)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join("\t".join(str(v) for v in row) + "\n" for row in rows))


def _datamodule(tmp_path: Path, **kw):
    from trajpred.data.datamodule import TrajectoryDataModule

    return TrajectoryDataModule(name="eth_ucy_eth", source="eth_ucy", raw_dir=str(tmp_path / "raw"), scene="eth",
                                cache_dir=str(tmp_path / "cache"), preprocess_workers=1, obs_len=8, pred_len=12,
                                sample_rate=2.5, stride=1, windows="scene", min_agents=2,
                                target_classes=("pedestrian",), **kw)


def test_the_datamodule_trains_without_the_held_out_place_and_validates_on_it(tmp_path: Path) -> None:
    from trajpred.data.shards import settings_key

    fold = tmp_path / "raw" / "eth"
    # windows per file: 2, 1, 3, 4, 1
    for name, frames in (("train/biwi_hotel_train", 21), ("val/biwi_hotel_val", 20),
                         ("train/crowds_zara01_train", 22), ("val/crowds_zara01_val", 23), ("test/biwi_eth", 20)):
        _write_walkers(fold / f"{name}.txt", frames)
    plain, held = _datamodule(tmp_path), _datamodule(tmp_path, val_location="auto")
    assert held.val_location == "hotel" and plain.val_location is None
    assert plain.prepare_data()["counts"] == {"train": 2 + 3, "val": 1 + 4, "test": 1}
    assert held.prepare_data()["counts"] == {"train": 3, "val": 2 + 1, "test": 1}
    assert held.processed_dir != plain.processed_dir
    # the default's cache key is the one from before the option: no finished copy is rebuilt
    old = {"raw_dir": str((tmp_path / "raw").resolve()), "scene": "eth"}
    assert plain.processed_dir.name == settings_key(protocol=plain.protocol, recordings=None, source_of_data=old)
    assert sorted(list_recordings("eth_ucy", fold)) == sorted(
        ["train/biwi_hotel_train", "val/biwi_hotel_val", "train/crowds_zara01_train", "val/crowds_zara01_val",
         "test/biwi_eth"])  # nothing on disk moved


def test_val_location_is_refused_for_data_split_by_time(tmp_path: Path) -> None:
    from trajpred.data.datamodule import TrajectoryDataModule

    with pytest.raises(ConfigError, match=r"data.val_location=auto: only for data=eth_ucy \(source 'round'"):
        TrajectoryDataModule(name="round", source="round", raw_dir=str(tmp_path), obs_len=8, pred_len=12,
                             val_location="auto")


def test_finished_runs_are_standard_validation_runs(tmp_path: Path) -> None:
    OmegaConf.save(OmegaConf.create({"data": {"name": "eth_ucy_eth"}}), tmp_path / "config.yaml")
    standard = OmegaConf.create({"data": {"name": "eth_ucy_eth", "val_location": None}})
    assert changed_settings(standard, tmp_path) == []
    held = OmegaConf.create({"data": {"name": "eth_ucy_eth", "val_location": "auto"}})
    assert changed_settings(held, tmp_path) == ["data.val_location: None -> auto"]


@pytest.mark.skipif(not SHARED_ETH_UCY.is_dir(), reason="../shared/data/eth_ucy not present")
@pytest.mark.parametrize("scene", SCENES)
def test_auto_holds_out_files_of_every_shared_fold(scene: str) -> None:
    names = list_recordings("eth_ucy", SHARED_ETH_UCY / scene)
    splits = splits_holding_out(names, resolve_val_location(scene, "auto"), folder=SHARED_ETH_UCY / scene)
    held = sorted(n for n, s in splits.items() if s == "val")
    assert held == sorted(n for n in names if n.split("/")[0] != "test"
                          and location_of(n.split("/")[1]) == AUTO_VAL_LOCATION[scene])
    assert len(held) == 2  # BIWI scenes: one train/ and one val/ file each
    assert {s for n, s in splits.items() if n.startswith("test/")} == {"test"}
    assert sum(s == "train" for s in splits.values()) >= 5
