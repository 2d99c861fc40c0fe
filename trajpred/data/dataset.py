"""Map-style dataset over the shards of one split."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch
from torch.utils.data import Dataset
from torch_geometric.data import Data

from trajpred.data.sample import make_sample
from trajpred.data.shards import read_manifest
from trajpred.errors import DataError


def _load_shard(path: Path) -> dict:
    try:
        return torch.load(path, weights_only=True)
    except Exception as err:  # truncated or foreign files fail in many ways inside torch
        raise DataError(f"{path}: damaged preprocessed shard ({type(err).__name__}); "
                        "rerun to rebuild the dataset, or delete its folder") from None


class ShardDataset(Dataset):
    """Samples of one split, loaded from its shard files into memory.

    Args:
        root: dataset directory written by :func:`trajpred.data.shards.build_dataset`.
        split: ``"train"``, ``"val"`` or ``"test"``.
        transform: applied to every sample on access (PyG style), e.g.
            :class:`trajpred.data.augment.RandomRotation` for training.
    """

    def __init__(self, root: str | Path, split: str, transform: Callable[[Data], Data] | None = None) -> None:
        root = Path(root)
        manifest = read_manifest(root)
        if manifest is None:
            raise DataError(f"{root}: no preprocessed dataset here (manifest.json missing); run prepare_data first")
        if split not in manifest["shards"]:
            raise DataError(f"{root}/manifest.json: no split {split!r}; expected one of {sorted(manifest['shards'])}")
        self.root, self.split, self.manifest, self.transform = root, split, manifest, transform
        parts = [_load_shard(root / name) for name in manifest["shards"][split]]
        node_keys = ("x", "obs_mask", "y", "fut_mask", "static")
        graph_keys = ("origin", "flip", "meta")
        self._nodes = {k: torch.cat([p[k] for p in parts]) for k in node_keys}
        self._graphs = {k: torch.cat([p[k] for p in parts]) for k in graph_keys}
        offsets, ptrs = 0, [torch.zeros(1, dtype=torch.long)]
        for p in parts:
            ptrs.append(p["node_ptr"][1:] + offsets)
            offsets += int(p["node_ptr"][-1])
        self._ptr = torch.cat(ptrs)

    def __len__(self) -> int:
        return len(self._ptr) - 1

    def __getitem__(self, i: int) -> Data:
        lo, hi = int(self._ptr[i]), int(self._ptr[i + 1])
        nodes = {k: v[lo:hi] for k, v in self._nodes.items()}
        sample = make_sample(**nodes, **{k: v[i] for k, v in self._graphs.items()})
        return sample if self.transform is None else self.transform(sample)
