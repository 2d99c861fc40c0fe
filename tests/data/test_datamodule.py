"""Raw files -> shards -> batches: the sample contract, caching, atomicity."""
from __future__ import annotations

import functools
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from support.synthetic import write_round_recording
from trajpred.data.datamodule import TrajectoryDataModule
from trajpred.data.protocol import Protocol
from trajpred.data.readers import read_recording
from trajpred.data.shards import build_dataset
from trajpred.errors import DataError


def round_dm(raw: Path, cache: Path, **kw) -> TrajectoryDataModule:
    args = dict(name="round", source="round", raw_dir=str(raw), cache_dir=str(cache), obs_len=15, pred_len=25,
                radius=50.0, stride=25, batch_size=8, preprocess_workers=1)
    args.update(kw)
    return TrajectoryDataModule(**args)


@pytest.fixture(scope="module")
def raw(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("raw")
    write_round_recording(path, name="00", seed=0)
    write_round_recording(path, name="01", seed=1)
    return path


def test_batches_follow_the_sample_contract(raw, tmp_path):
    dm = round_dm(raw, tmp_path)
    manifest = dm.prepare_data()
    assert manifest["counts"]["train"] > 0 and manifest["counts"]["test"] > 0
    dm.setup()
    batch = next(iter(dm.train_dataloader()))
    n = batch.num_nodes
    assert batch.x.shape == (n, 15, 9) and batch.y.shape == (n, 25, 6)
    assert batch.obs_mask.shape == (n, 15) and batch.fut_mask.shape == (n, 25) and batch.static.shape == (n, 8)
    assert batch.origin.shape == (batch.num_graphs, 2) and batch.meta.shape == (batch.num_graphs, 3)
    # Node 0 of every sample is the target; targets have full windows.
    assert batch.target_mask[batch.ptr[:-1]].all() and batch.target_mask.sum() == batch.num_graphs
    assert batch.obs_mask[batch.target_mask].all() and batch.fut_mask[batch.target_mask].all()
    # Every node is present at the last observed step; absent steps are zeros.
    assert batch.obs_mask[:, -1].all()
    assert (batch.x[~batch.obs_mask] == 0).all()
    # Edges join agents of one sample, present at the edge's step; the feature is their distance.
    src, dst = batch.edge_index
    assert (batch.batch[src] == batch.batch[dst]).all() and (src != dst).all()
    t = batch.edge_time
    assert batch.obs_mask[src, t].all() and batch.obs_mask[dst, t].all()
    dist = (batch.x[src, t, :2] - batch.x[dst, t, :2]).norm(dim=-1)
    torch.testing.assert_close(batch.edge_attr[:, 0], dist)
    # Every ordered pair of present agents is an edge: count per step.
    per_step = sum(int(m.sum()) * (int(m.sum()) - 1) for g in range(batch.num_graphs)
                   for m in batch.obs_mask[batch.batch == g].T)
    assert per_step == batch.edge_index.shape[1]


def test_cache_is_reused_and_a_changed_setting_reprocesses(raw, tmp_path):
    dm = round_dm(raw, tmp_path)
    first = dm.prepare_data()
    shard = dm.processed_dir / first["shards"]["train"][0]
    mtime = shard.stat().st_mtime_ns
    again = round_dm(raw, tmp_path).prepare_data()
    assert again["hash"] == first["hash"] and shard.stat().st_mtime_ns == mtime
    changed = round_dm(raw, tmp_path, radius=20.0).prepare_data()
    assert changed["hash"] != first["hash"] and changed["protocol"]["radius"] == 20.0
    leftovers = [p for p in (tmp_path / "processed" / "round").glob(".*") if p.suffix != ".lock"]
    assert not leftovers  # no temporary or stale copies


def test_two_settings_under_one_name_keep_their_own_valid_copy(raw, tmp_path, capsys):
    coarse, fine = round_dm(raw, tmp_path, stride=25), round_dm(raw, tmp_path, stride=10)
    assert coarse.processed_dir != fine.processed_dir
    assert coarse.processed_dir.parent == fine.processed_dir.parent == tmp_path / "processed" / "round"
    a, b = coarse.prepare_data(), fine.prepare_data()
    assert b["counts"]["train"] > a["counts"]["train"]  # a finer stride gives more windows
    capsys.readouterr()
    assert round_dm(raw, tmp_path, stride=25).prepare_data()["hash"] == a["hash"]
    assert round_dm(raw, tmp_path, stride=10).prepare_data()["hash"] == b["hash"]
    out = capsys.readouterr().out
    assert out.count("up-to-date dataset") == 2 and "preprocessed" not in out  # neither evicted the other


def test_identical_inputs_give_identical_shards(raw, tmp_path):
    dm_a, dm_b = round_dm(raw, tmp_path / "a"), round_dm(raw, tmp_path / "b")
    a, b = dm_a.prepare_data(), dm_b.prepare_data()
    assert a["counts"] == b["counts"]
    for split, names in a["shards"].items():
        for name in names:
            ta = torch.load(dm_a.processed_dir / name, weights_only=True)
            tb = torch.load(dm_b.processed_dir / name, weights_only=True)
            for key in ta:
                assert torch.equal(ta[key], tb[key]), (split, key)


def _failing_read(source: str, raw: Path, name: str):
    if name == "01":
        raise DataError(f"{raw}/01_tracks.csv: simulated failure")
    return read_recording(source, raw, name)


def test_interrupted_build_leaves_nothing(raw, tmp_path):
    out = tmp_path / "processed" / "round"
    with pytest.raises(DataError, match="simulated failure"):
        build_dataset(read=functools.partial(_failing_read, "round", raw), recordings=["00", "01"], raw_dir=raw,
                      protocol=Protocol(source="round", obs_len=15, stride=25), out_dir=out)
    assert not out.exists()
    assert [p.name for p in out.parent.iterdir() if not p.name.endswith(".lock")] == []


def test_malformed_raw_file_gives_clear_error_and_no_output(raw, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(raw, bad)
    tracks = bad / "01_tracks.csv"
    lines = tracks.read_text().splitlines()
    fields = lines[5].split(",")
    fields[4] = "abc"  # xCenter
    lines[5] = ",".join(fields)
    tracks.write_text("\n".join(lines) + "\n")
    dm = round_dm(bad, tmp_path / "cache")
    with pytest.raises(DataError) as info:
        dm.prepare_data()
    message = str(info.value)
    assert "01_tracks.csv" in message and "xCenter" in message and "6" in message and "\n" not in message
    assert not dm.processed_dir.exists()


def test_missing_raw_dir_is_named(tmp_path):
    dm = round_dm(tmp_path / "nowhere", tmp_path)
    with pytest.raises(DataError, match="nowhere"):
        dm.prepare_data()


def test_simulated_highway_end_to_end(tmp_path):
    dm = TrajectoryDataModule(name="sim_highway", source="highd", cache_dir=str(tmp_path), batch_size=4,
                              simulation={"scene": "highway", "num_recordings": 1, "duration_s": 90.0, "seed": 3},
                              obs_len=10, pred_len=25, radius=300.0, same_direction=True,
                              target_classes=["car", "truck"], stride=12, keep_stride=50, split_blocks=3,
                              preprocess_workers=1)
    manifest = dm.prepare_data()
    assert sum(manifest["counts"].values()) > 0
    dm.setup()
    batch = next(iter(dm.train_dataloader()))
    # Frame normalisation: targets start at the origin and travel towards +x.
    target_x = batch.x[batch.target_mask]
    torch.testing.assert_close(target_x[:, 0, :2], torch.zeros_like(target_x[:, 0, :2]), atol=1e-4, rtol=0)
    assert (target_x[:, :, 2] > 0).all()
    # Lane context features are scaled to [-1, 1].
    assert batch.x[..., 7:9].abs().max() <= 1.0


def _recording_arrays(valid: list[list[bool]], first_id: float) -> dict:
    """Hand-made preprocess output: S samples x N slots, node features = a running node id."""
    valid_a = np.array(valid)
    s, n = valid_a.shape
    feat = np.zeros((s, n, 5, 9), np.float32)
    feat[..., 0] = (first_id + np.arange(s * n).reshape(s, n))[..., None]
    return {"feat": feat, "present": np.ones((s, n, 5), bool), "static": np.zeros((s, n, 8), np.float32),
            "node_valid": valid_a, "origin": np.zeros((s, 2), np.float32), "flip": np.ones((s, 2), np.float32),
            "meta": np.arange(3 * s).reshape(s, 3) + 100 * first_id}


def test_packed_recordings_concatenate_and_slice_into_shards() -> None:
    from trajpred.data.shards import concat_packed, pack, slice_packed

    # recording A: 2 samples in 3 slots (1 and 2 valid nodes); B: 1 sample in 2 slots (both valid)
    a = pack(_recording_arrays([[True, False, False], [True, True, False]], 0.0), obs_len=2)
    b = pack(_recording_arrays([[True, True]], 10.0), obs_len=2)
    both = concat_packed([a, b])
    assert both["node_ptr"].tolist() == [0, 1, 3, 5]
    assert both["x"][:, 0, 0].tolist() == [0.0, 3.0, 4.0, 10.0, 11.0]  # valid slots only, in order
    shard = slice_packed(both, 1, 3)
    assert shard["node_ptr"].tolist() == [0, 2, 4]
    assert shard["x"][:, 0, 0].tolist() == [3.0, 4.0, 10.0, 11.0]
    assert shard["meta"][:, 0].tolist() == [3, 1000]
    assert list(shard) == list(a)  # pack's key order: shard files are byte-identical to a whole-split pack
