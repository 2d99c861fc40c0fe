"""LightningDataModule: raw recordings (real or simulated) -> batched graph samples."""
from __future__ import annotations

import dataclasses
import functools
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import lightning as L
import torch
from torch.utils.data import DistributedSampler
from torch_geometric.loader import DataLoader

from trajpred.data.augment import RandomRotation
from trajpred.data.dataset import ShardDataset
from trajpred.data.protocol import Protocol
from trajpred.data.shards import build_dataset, settings_key
from trajpred.errors import ConfigError, DataError
from trajpred.models.arguments import require_int_in, require_positive_int


def _read_in_split(source: str, raw: Path, splits: Mapping[str, str], name: str):
    """A recording as the reader gives it, with the split ``splits`` assigns (picklable via partial)."""
    from trajpred.data.readers import read_recording

    return dataclasses.replace(read_recording(source, raw, name), split=splits[name])


class EvalShardSampler(DistributedSampler):
    """Every ``world_size``-th sample from ``rank``, without padding: each sample is scored once.

    A ``DistributedSampler`` subclass, so Lightning keeps it instead of
    injecting its own (which repeats samples to even out the ranks).
    """

    def __init__(self, num_samples: int, *, rank: int, world_size: int) -> None:
        self.indices = list(range(rank, num_samples, world_size))
        self.rank, self.num_replicas, self.epoch = rank, world_size, 0
        self.num_samples = len(self.indices)

    def __iter__(self):
        return iter(self.indices)

    def __len__(self) -> int:
        return self.num_samples


class TrajectoryDataModule(L.LightningDataModule):
    """Preprocessed graph sequences of one dataset, by the MTP-GO protocol.

    ``prepare_data`` simulates the embedded default recordings when
    ``simulation`` is set (and ``raw_dir`` is not), then preprocesses the raw
    recordings into ``cache_dir/processed/<name>/<settings key>`` unless an
    up-to-date copy is there; the key hashes the protocol, the recordings and
    the raw folder, so runs with other settings never evict each other's copy.
    Loaders yield ``torch_geometric.data.Batch`` objects of the sample
    contract (:mod:`trajpred.data.sample`).

    Args:
        name: dataset name used in tables and cache paths (``sim_highway``, ``highd`` ...).
        source: raw format: ``highd``, ``round``, ``ind`` or ``interaction``.
        raw_dir: directory of the real recordings; None for simulated data.
        scene: a sub-folder of ``raw_dir`` to read (ETH/UCY: the held-out
            scene, whose ``train/``, ``val/``, ``test/`` give the splits).
        simulation: ``{scene, num_recordings, duration_s, seed}`` for the
            SUMO-generated default; None for real data.
        recordings: recording names to use (e.g. rounD ``["09", ..., "23"]``);
            None uses every recording found.
        batch_size: samples per batch.
        num_workers: DataLoader worker processes.
        preprocess_workers: recordings preprocessed in parallel.
        cache_dir: where simulated and preprocessed data live.
        augment_rotation: rotate every training sample about its frame origin
            by a random angle (:class:`~trajpred.data.augment.RandomRotation`);
            validation and test samples are never changed. Only for sources
            without lanes (ETH/UCY's default).
        rotation_angle_input: with ``augment_rotation``, a training sample's
            rotation angle is also an input (``ctx1``; 0 in validation and
            test), for sources without context (ETH/UCY); see
            :class:`~trajpred.data.augment.RandomRotation`.
        val_location: ETH/UCY only: validate on one training location held
            out whole (``eth``, ``hotel``, ``univ``, ``zara``; ``auto`` a fixed
            one per scene) instead of the ``val/`` folders, so that the best
            checkpoint is the one that transfers to a place never trained on;
            see :func:`~trajpred.data.readers.eth_ucy.splits_holding_out`.
        **protocol: fields of :class:`trajpred.data.protocol.Protocol`
            (``obs_len``, ``pred_len``, ``radius`` ...).
    """

    def __init__(
        self,
        *,
        name: str,
        source: str,
        raw_dir: str | None = None,
        scene: str | None = None,
        simulation: Mapping | None = None,
        recordings: Sequence[str] | None = None,
        batch_size: int = 128,
        num_workers: int = 0,
        preprocess_workers: int = 2,
        cache_dir: str = "data_cache",
        augment_rotation: bool = False,
        rotation_angle_input: bool = False,
        val_location: str | None = None,
        **protocol,
    ) -> None:
        super().__init__()
        require_positive_int(group="data", batch_size=batch_size)
        require_int_in(0, 1024, group="data", num_workers=num_workers, preprocess_workers=preprocess_workers)
        for key in ("target_classes", "split_fractions", "scene_centre"):
            if protocol.get(key) is not None:
                protocol[key] = tuple(protocol[key])
        self.protocol = Protocol(source=source, **protocol)
        if raw_dir is not None and not str(raw_dir).strip():
            raw_dir = None  # an empty $..._DIR means unset
        if raw_dir is None and simulation is None:
            raise ConfigError(f"data={name}: set data.raw_dir=/path/to/{source} recordings (or ${name.upper()}_DIR)")
        self.name = name
        self.raw_dir = None if raw_dir is None else Path(os.path.expanduser(str(raw_dir)))
        self.scene = None if scene is None else str(scene)
        if val_location is not None and self.protocol.source != "eth_ucy":
            raise ConfigError(f"data.val_location={val_location}: only for data=eth_ucy (source {source!r} "
                              "splits each recording by time)")
        from trajpred.data.readers.eth_ucy import resolve_val_location

        self.val_location = resolve_val_location(self.scene, val_location)
        self.simulation = None if simulation is None else dict(simulation)
        self.recordings = None if recordings is None else [str(r) for r in recordings]
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.preprocess_workers = preprocess_workers
        self.cache_dir = Path(cache_dir)
        self.datasets: dict[str, ShardDataset] = {}
        # Built here so that a wrong source is refused before any preprocessing.
        self.train_transform = (RandomRotation(source=source, angle_input=rotation_angle_input)
                                if augment_rotation else None)

    @property
    def processed_dir(self) -> Path:
        data = {"raw_dir": str(self.raw_dir.resolve()), "scene": self.scene} if self.raw_dir is not None \
            else {"simulation": self.simulation}
        if self.val_location is not None:  # absent otherwise, so the copies made before the option keep their key
            data["val_location"] = self.val_location
        key = settings_key(protocol=self.protocol, recordings=self.recordings, source_of_data=data)
        return self.cache_dir / "processed" / self.name / key

    @property
    def obs_len(self) -> int:
        return self.protocol.obs_len

    @property
    def pred_len(self) -> int:
        return self.protocol.pred_len

    def _raw_dir(self) -> Path:
        if self.raw_dir is not None:
            if not self.raw_dir.is_dir():
                raise DataError(f"data.raw_dir={self.raw_dir}: no such directory (expected the {self.protocol.source} recordings)")
            if self.scene is None:
                return self.raw_dir
            scene_dir = self.raw_dir / self.scene
            if not scene_dir.is_dir():
                found = ", ".join(sorted(p.name for p in self.raw_dir.iterdir() if p.is_dir())) or "none"
                raise DataError(f"data.scene={self.scene}: no folder {scene_dir}; scene folders there: {found}")
            return scene_dir
        from trajpred.data.simulate import simulate_recordings

        sim = dict(self.simulation)
        scene = sim.pop("scene")
        out = self.cache_dir / "sim" / f"{scene}-seed{sim.get('seed', 0)}"
        start = time.perf_counter()
        paths = simulate_recordings(scene, out, **sim)
        print(f"{scene}: {len(paths)} simulated recordings in {out} ({time.perf_counter() - start:.1f} s)", flush=True)
        return out

    def prepare_data(self) -> dict:
        from trajpred.data.readers import list_recordings, read_recording

        raw = self._raw_dir()
        names = list_recordings(self.protocol.source, raw, self.recordings)
        read = functools.partial(read_recording, self.protocol.source, raw)
        if self.val_location is not None:
            from trajpred.data.readers.eth_ucy import splits_holding_out

            splits = splits_holding_out(names, self.val_location, folder=raw)
            names = [n for n in names if n in splits]
            read = functools.partial(_read_in_split, self.protocol.source, raw, splits)
            print(f"validation on {self.val_location}, held out of training: "
                  + ", ".join(n for n in names if splits[n] == "val"), flush=True)
        return build_dataset(read=read, recordings=names, raw_dir=raw, protocol=self.protocol,
                             out_dir=self.processed_dir, workers=self.preprocess_workers)

    def setup(self, stage: str | None = None) -> None:
        for split in ("train", "val", "test"):
            if split not in self.datasets:
                self.datasets[split] = ShardDataset(
                    self.processed_dir, split, transform=self.train_transform if split == "train" else None
                )
        for split, ds in self.datasets.items():
            if len(ds) == 0:
                raise DataError(f"{self.processed_dir}: the {split} split is empty; "
                                "use more or longer recordings, or a smaller data.stride")

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        sampler = None
        if not shuffle and torch.distributed.is_available() and torch.distributed.is_initialized():
            # Lightning's DistributedSampler pads evaluation splits with repeated samples; scoring
            # each sample exactly once keeps multi-process metrics equal to one process's.
            sampler = EvalShardSampler(len(self.datasets[split]), rank=torch.distributed.get_rank(),
                                       world_size=torch.distributed.get_world_size())
        return DataLoader(self.datasets[split], batch_size=self.batch_size, shuffle=shuffle, sampler=sampler,
                          num_workers=self.num_workers, persistent_workers=self.num_workers > 0)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", False)
