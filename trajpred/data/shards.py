"""Preprocessed datasets on disk: a few shard files per split plus a manifest.

Layout of a dataset directory (``<cache>/processed/<name>/<settings key>``)::

    manifest.json        protocol, inputs hash, sample counts, shard list
    train_000.pt ...     packed tensors (see :func:`pack`)
    val_000.pt, test_000.pt

The directory is built under a temporary name and renamed into place, so an
interrupted run never leaves a dataset that a later run would trust; a
manifest whose hash differs from the current inputs and settings is rebuilt.
"""
from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch
import xxhash

from trajpred.data.preprocess import SPLITS, preprocess_recording
from trajpred.data.protocol import Protocol
from trajpred.errors import DataError
from trajpred.ownership import dead_owners_debris, exit_with_parent, owned_name, owner_of

#: Bump when preprocessing output changes meaning, so old caches rebuild.
PREPROCESS_VERSION = 2
MANIFEST = "manifest.json"
#: Raw files whose change rebuilds a dataset: levelX / INTERACTION CSVs, ETH/UCY text files.
RAW_SUFFIXES = (".csv", ".txt")


def file_digest(path: Path) -> str:
    """xxh3-64 of a file's content (GB/s: cheap beside reading the data at all)."""
    h = xxhash.xxh3_64()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def settings_key(*, protocol: Protocol, recordings: Sequence[str] | None, source_of_data: object) -> str:
    """Short hash of what a dataset is built from, apart from the raw files' content.

    It names the cache folder, so runs with other settings (a different
    ``data.stride``, other recordings, another raw folder) keep their own valid
    copy instead of evicting each other; a content edit still rebuilds in place.
    """
    spec = {"v": PREPROCESS_VERSION, "protocol": protocol.to_dict(),
            "recordings": None if recordings is None else list(recordings), "data": source_of_data}
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:12]


def inputs_hash(raw_dir: Path, recordings: Sequence[str], protocol: Protocol) -> str:
    """Hash of the settings and of every raw data file's name and content.

    Content, not size and mtime: an edit that keeps both must still rebuild.
    """
    h = hashlib.sha256()
    h.update(json.dumps({"v": PREPROCESS_VERSION, "protocol": protocol.to_dict(), "recordings": list(recordings)},
                        sort_keys=True).encode())
    for path in sorted(p for p in raw_dir.rglob("*") if p.suffix in RAW_SUFFIXES):
        try:
            digest = file_digest(path)
        except OSError as err:
            raise DataError(f"{path}: cannot read: {err.strerror}") from None
        h.update(f"{path.relative_to(raw_dir)}:{digest}\n".encode())
    return h.hexdigest()


def pack(arrays: dict[str, np.ndarray], obs_len: int, samples: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Drop empty node slots and flatten nodes; ``node_ptr`` delimits samples.

    ``samples`` [S] bool keeps only those samples (one split of a recording),
    in order; None keeps all. Each output is one gather from the recording's
    arrays (no intermediate copy of ``feat`` per split).

    Returns arrays (saved as tensors): ``x`` [sum N, T_obs, 9], ``obs_mask``
    [sum N, T_obs], ``y`` [sum N, T_pred, 6], ``fut_mask`` [sum N, T_pred],
    ``static`` [sum N, 8], ``node_ptr`` [S + 1], ``origin``/``flip`` [S, 2],
    ``meta`` [S, 3].
    """
    keep = np.ones(len(arrays["node_valid"]), dtype=bool) if samples is None else samples
    valid = arrays["node_valid"] & keep[:, None]
    feat, present = arrays["feat"], arrays["present"]
    ptr = np.concatenate([[0], np.cumsum(valid[keep].sum(axis=1))])
    return {
        "x": np.ascontiguousarray(feat[:, :, :obs_len][valid]),
        "obs_mask": np.ascontiguousarray(present[:, :, :obs_len][valid]),
        "y": np.ascontiguousarray(feat[:, :, obs_len:, :6][valid]),
        "fut_mask": np.ascontiguousarray(present[:, :, obs_len:][valid]),
        "static": arrays["static"][valid],
        "node_ptr": ptr.astype(np.int64),
        "origin": arrays["origin"][keep],
        "flip": arrays["flip"][keep],
        "meta": arrays["meta"][keep],
    }


#: Packed arrays with one row per node (the rest have one row per sample, besides ``node_ptr``).
PACKED_NODE_ARRAYS = ("x", "obs_mask", "y", "fut_mask", "static")


def concat_packed(parts: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Packed arrays of several recordings as one, samples in order (``node_ptr`` shifted)."""
    starts = np.cumsum([0] + [int(p["node_ptr"][-1]) for p in parts[:-1]])
    ptr = np.concatenate([[0]] + [p["node_ptr"][1:] + s for p, s in zip(parts, starts)]).astype(np.int64)
    return {k: ptr if k == "node_ptr" else np.concatenate([p[k] for p in parts]) for k in parts[0]}


def slice_packed(packed: dict[str, np.ndarray], lo: int, hi: int) -> dict[str, torch.Tensor]:
    """Samples ``lo:hi`` of packed arrays, as the tensors of one shard file."""
    ptr = packed["node_ptr"]
    n_lo, n_hi = int(ptr[lo]), int(ptr[hi])
    out = {k: ptr[lo : hi + 1] - n_lo if k == "node_ptr" else v[n_lo:n_hi] if k in PACKED_NODE_ARRAYS else v[lo:hi]
           for k, v in packed.items()}  # pack's key order: the shard files stay byte-identical
    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in out.items()}


def _process_one(args: tuple[Callable, str, int, Protocol]) -> dict[str, dict[str, np.ndarray]]:
    # Packing here, in the worker, keeps the serial part of a build to concatenation and saving.
    read, name, index, protocol = args
    arrays = preprocess_recording(read(name), protocol, index=index)
    return {split: pack(arrays, protocol.obs_len, samples=arrays["split"] == code) for code, split in enumerate(SPLITS)}


def read_manifest(out_dir: Path) -> dict | None:
    """The dataset's manifest, or None where it is missing, unreadable or not a manifest's shape."""
    try:
        manifest = json.loads((out_dir / MANIFEST).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    shape_ok = (isinstance(manifest, dict) and isinstance(manifest.get("counts"), dict)
                and isinstance(manifest.get("shards"), dict)
                and all(isinstance(v, list) for v in manifest["shards"].values())
                and isinstance(manifest.get("checksums"), dict))
    return manifest if shape_ok else None


def damaged_shard(out_dir: Path, manifest: dict) -> str | None:
    """The first shard whose content does not match its recorded checksum (or is missing), else None."""
    for names in manifest["shards"].values():
        for name in names:
            path = out_dir / name
            try:
                if file_digest(path) != manifest["checksums"].get(name):
                    return name
            except OSError:
                return name
    return None


def build_dataset(
    *,
    read: Callable[[str], object],
    recordings: Sequence[str],
    raw_dir: Path,
    protocol: Protocol,
    out_dir: Path,
    workers: int = 1,
    shard_size: int = 20000,
    log: Callable[[str], None] = print,
) -> dict:
    """Preprocess ``recordings`` into ``out_dir`` unless an up-to-date copy exists.

    Args:
        read: picklable ``name -> Recording`` (a reader bound to its source).
        recordings: names passed to ``read``; their order fixes ``meta[:, 0]``.
        raw_dir: directory whose CSVs are hashed into the manifest.
        protocol: sample protocol.
        out_dir: dataset directory (created atomically).
        workers: recordings processed in parallel.
        shard_size: samples per shard file.

    Returns:
        The manifest (``counts`` per split, ``shards``, ``hash``, ...).
    """
    if not recordings:
        raise DataError(f"{raw_dir}: no recordings to preprocess")
    digest = inputs_hash(raw_dir, recordings, protocol)
    manifest = read_manifest(out_dir)
    if manifest is None and (out_dir / MANIFEST).exists():
        log(f"{out_dir / MANIFEST}: unreadable or malformed manifest; rebuilding the dataset")
    if manifest is not None and manifest.get("hash") == digest:
        damaged = damaged_shard(out_dir, manifest)
        if damaged is None:
            log(f"up-to-date dataset {out_dir}: " + ", ".join(f"{s} {manifest['counts'][s]}" for s in SPLITS) + " samples")
            return manifest
        log(f"{out_dir / damaged}: shard does not match its checksum in the manifest; rebuilding the dataset")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    # Parallel sweep jobs may prepare the same dataset: one builds, the others wait and reuse.
    with open(out_dir.parent / f".{out_dir.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        manifest = read_manifest(out_dir)
        if manifest is not None and manifest.get("hash") == digest and damaged_shard(out_dir, manifest) is None:
            return manifest
        _remove_dead_builds(out_dir, log)
        return _build(read=read, recordings=recordings, raw_dir=raw_dir, protocol=protocol, out_dir=out_dir,
                      digest=digest, workers=workers, shard_size=shard_size, log=log)


def _temporary_stems(out_dir: Path) -> tuple[str, str]:
    """Name stems of a build's temporary folder and of the stale copy it replaces."""
    return f".{out_dir.name}.tmp", f".{out_dir.name}.stale"


def _remove_dead_builds(out_dir: Path, log) -> None:
    """Delete the temporary folders of builds whose process was killed (nothing else cleans them)."""
    for stem in _temporary_stems(out_dir):
        for path in dead_owners_debris(out_dir.parent, stem):
            shutil.rmtree(path, ignore_errors=True)
            log(f"{path}: removed the temporary folder of a killed build (process {owner_of(path.name, stem)[0]})")


def _build(*, read, recordings, raw_dir: Path, protocol: Protocol, out_dir: Path, digest: str, workers: int,
           shard_size: int, log) -> dict:

    start = time.perf_counter()
    jobs = [(read, name, i, protocol) for i, name in enumerate(recordings)]
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), initializer=exit_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            parts = list(pool.map(_process_one, jobs))
    else:
        parts = [_process_one(job) for job in jobs]
    packed = {split: concat_packed([p[split] for p in parts]) for split in SPLITS}
    tmp_stem, stale_stem = _temporary_stems(out_dir)
    # Named after this process, so a later build can tell a killed build's debris from one in progress.
    tmp = out_dir.parent / owned_name(tmp_stem)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        shards: dict[str, list[str]] = {}
        checksums: dict[str, str] = {}
        counts: dict[str, int] = {}
        for split in SPLITS:
            n = len(packed[split]["node_ptr"]) - 1
            counts[split] = n
            shards[split] = []
            for k, lo in enumerate(range(0, max(n, 1), shard_size)):
                name = f"{split}_{k:03d}.pt"
                torch.save(slice_packed(packed[split], lo, min(lo + shard_size, n)), tmp / name)
                shards[split].append(name)
                checksums[name] = file_digest(tmp / name)
        manifest = {
            "version": PREPROCESS_VERSION,
            "hash": digest,
            "protocol": protocol.to_dict(),
            "recordings": list(recordings),
            "raw_dir": str(raw_dir),
            "counts": counts,
            "shards": shards,
            "checksums": checksums,
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2))
        if out_dir.exists():
            # Move the stale copy aside first so the rename below is atomic.
            stale = out_dir.with_name(owned_name(stale_stem))
            os.replace(out_dir, stale)
            shutil.rmtree(stale, ignore_errors=True)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log(f"preprocessed {len(recordings)} recordings in {time.perf_counter() - start:.1f} s -> {out_dir}: "
        + ", ".join(f"{s} {counts[s]}" for s in SPLITS) + " samples")
    return manifest
