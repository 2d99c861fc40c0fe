"""A damaged or stale preprocessed cache is never trusted: it is rebuilt with a one-line notice."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from support.synthetic import write_round_recording
from trajpred.data.datamodule import TrajectoryDataModule
from trajpred.data.dataset import ShardDataset
from trajpred.errors import DataError


def round_dm(raw: Path, cache: Path, **kw) -> TrajectoryDataModule:
    args = dict(name="round", source="round", raw_dir=str(raw), cache_dir=str(cache), obs_len=15, pred_len=25,
                radius=50.0, stride=25, batch_size=8, preprocess_workers=1)
    return TrajectoryDataModule(**{**args, **kw})


@pytest.fixture
def raw(tmp_path: Path) -> Path:
    path = tmp_path / "raw"
    path.mkdir()
    write_round_recording(path, name="00", seed=0)
    return path


def _reference(manifest: dict, root: Path) -> dict:
    return {name: torch.load(root / name, weights_only=True) for names in manifest["shards"].values() for name in names}


def test_truncated_shard_is_rebuilt_with_a_notice(raw, tmp_path, capsys):
    first = round_dm(raw, tmp_path).prepare_data()
    root = round_dm(raw, tmp_path).processed_dir
    before = _reference(first, root)
    shard = root / first["shards"]["train"][0]
    shard.write_bytes(shard.read_bytes()[:100])
    with pytest.raises(DataError, match=str(shard)):  # a reader that skips prepare_data names the file
        ShardDataset(root, "train")
    capsys.readouterr()
    again = round_dm(raw, tmp_path).prepare_data()
    out = capsys.readouterr().out
    assert "does not match its checksum" in out and str(shard) in out
    for name, tensors in _reference(again, root).items():
        for key, value in tensors.items():
            assert torch.equal(value, before[name][key])


@pytest.mark.parametrize("content", ['{"counts": 3}', "[1, 2]", '{"hash": "x"}', "not json"])
def test_malformed_manifest_is_rebuilt(raw, tmp_path, capsys, content):
    first = round_dm(raw, tmp_path).prepare_data()
    (round_dm(raw, tmp_path).processed_dir / "manifest.json").write_text(content)
    capsys.readouterr()
    again = round_dm(raw, tmp_path).prepare_data()
    assert "malformed manifest; rebuilding" in capsys.readouterr().out
    assert again["counts"] == first["counts"] and again["hash"] == first["hash"]


def test_same_size_same_mtime_edit_reprocesses(raw, tmp_path):
    first = round_dm(raw, tmp_path).prepare_data()
    tracks = raw / "00_tracks.csv"
    st = tracks.stat()
    lines = tracks.read_text().split("\n")
    col = lines[0].split(",").index("xCenter")
    fields = lines[1].split(",")
    fields[col] = fields[col][:-1] + str((int(fields[col][-1]) + 1) % 10)  # last digit of one x position
    text, edited = "\n".join(lines), "\n".join([lines[0], ",".join(fields), *lines[2:]])
    assert len(edited) == len(text) and edited != text
    tracks.write_text(edited)
    os.utime(tracks, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert tracks.stat().st_size == st.st_size and tracks.stat().st_mtime_ns == st.st_mtime_ns
    again = round_dm(raw, tmp_path).prepare_data()
    assert again["hash"] != first["hash"]
