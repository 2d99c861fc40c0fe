"""``simulate_recordings``: the embedded default data, generated with SUMO.

Output is written atomically (a temporary sibling directory renamed into
place) and cached: ``simulation.json`` in the output directory records what
was simulated, and a later call with the same request returns the existing
files without running SUMO.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

import numpy as np

from trajpred.data.simulate import highway, roundabout
from trajpred.data.simulate.sumo_tools import sumo_version
from trajpred.errors import ConfigError, DataError

#: Bump when the generated data changes for the same parameters (cache key).
GENERATOR_VERSION = "1"
MANIFEST_NAME = "simulation.json"

Scene = Literal["highway", "roundabout"]


@dataclass(frozen=True)
class _SceneSpec:
    module: ModuleType
    config: Any
    defaults: dict[str, object]


_SCENES: dict[str, _SceneSpec] = {
    "highway": _SceneSpec(highway, highway.HighwayConfig(), highway.HIGHWAY_DEFAULTS),
    "roundabout": _SceneSpec(roundabout, roundabout.RoundaboutConfig(), roundabout.ROUNDABOUT_DEFAULTS),
}


def default_params(scene: Scene) -> dict[str, object]:
    """Default ``num_recordings``, ``duration_s`` and ``seed`` of a scene.

    ``simulate_recordings(scene, out, **default_params(scene))`` generates
    the embedded default dataset.
    """
    return dict(_spec(scene).defaults)


def _spec(scene: str) -> _SceneSpec:
    if scene not in _SCENES:
        raise ConfigError(f"unknown simulated scene {scene!r}; expected one of {sorted(_SCENES)}")
    return _SCENES[scene]


def _validate(num_recordings: int, duration_s: float, seed: int) -> None:
    if isinstance(num_recordings, bool) or not isinstance(num_recordings, int) or not 1 <= num_recordings <= 99:
        raise ConfigError(f"num_recordings must be an integer in 1..99 (two-digit file names), got {num_recordings!r}")
    if not isinstance(duration_s, (int, float)) or not math.isfinite(duration_s) or not 5.0 <= duration_s <= 86400.0:
        raise ConfigError(f"duration_s must be between 5 and 86400 seconds, got {duration_s!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")


def _manifest(scene: str, *, num_recordings: int, duration_s: float, seed: int) -> dict[str, object]:
    spec = _spec(scene)
    names = [f"{i:02d}" for i in range(1, num_recordings + 1)]
    manifest = {
        "scene": scene,
        "seed": seed,
        "num_recordings": num_recordings,
        "duration_s": float(duration_s),
        "sumo_version": sumo_version(),
        "generator_version": GENERATOR_VERSION,
        "config": spec.module.config_dict(spec.config),
        "files": [f"{n}_{kind}.csv" for n in names for kind in ("tracks", "tracksMeta", "recordingMeta")],
    }
    # Through JSON and back (tuples -> lists), so it compares equal to a read one.
    return json.loads(json.dumps(manifest))


def _read_manifest(out_dir: Path) -> dict[str, object] | None:
    try:
        return json.loads((out_dir / MANIFEST_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _cache_hit(out_dir: Path, manifest: dict[str, object]) -> bool:
    """True if ``out_dir`` holds a complete dataset of exactly this request."""
    found = _read_manifest(out_dir)
    return found == manifest and all((out_dir / f).is_file() for f in manifest["files"])  # type: ignore[union-attr]


def _tracks_paths(out_dir: Path, manifest: dict[str, object]) -> list[Path]:
    return [out_dir / f for f in manifest["files"] if str(f).endswith("_tracks.csv")]  # type: ignore[union-attr]


def simulate_recordings(
    scene: Scene,
    out_dir: str | Path,
    *,
    num_recordings: int,
    duration_s: float,
    seed: int,
) -> list[Path]:
    """Simulate ``num_recordings`` recordings of ``scene`` in levelX format.

    Writes ``XX_tracks.csv``, ``XX_tracksMeta.csv`` and ``XX_recordingMeta.csv``
    (``XX`` = 01, 02, ...) plus ``simulation.json`` into ``out_dir``: highD
    schema for ``"highway"``, rounD schema for ``"roundabout"``. The same
    arguments (and SUMO version) give byte-identical files.

    Args:
        scene: ``"highway"`` (highD-like) or ``"roundabout"`` (rounD-like).
        out_dir: output directory; created, or replaced if it holds an older
            simulation (never if it holds anything else).
        num_recordings: number of recordings (1..99).
        duration_s: recorded time per recording, seconds (after a warm-up).
        seed: base seed; recording ``i`` draws its SUMO seed and demand
            factor from ``SeedSequence(seed)``'s ``i``-th child.

    Returns:
        Paths of the ``XX_tracks.csv`` files, in recording order.

    Raises:
        ConfigError: invalid arguments (nothing is written).
        DataError: ``out_dir`` holds files that are not a simulation, or SUMO
            failed (:class:`~trajpred.data.simulate.sumo_tools.SimulationError`,
            with SUMO's stderr tail); nothing is left at ``out_dir``.
    """
    spec = _spec(scene)
    _validate(num_recordings, duration_s, seed)
    out_dir = Path(out_dir).absolute()
    manifest = _manifest(scene, num_recordings=num_recordings, duration_s=duration_s, seed=seed)
    if _cache_hit(out_dir, manifest):
        return _tracks_paths(out_dir, manifest)
    if out_dir.exists() and (not out_dir.is_dir() or (any(out_dir.iterdir()) and _read_manifest(out_dir) is None)):
        raise DataError(f"{out_dir} exists and is not a simulated dataset (no {MANIFEST_NAME}); refusing to replace it")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=out_dir.parent))
    try:
        _simulate_into(spec, tmp, num_recordings=num_recordings, duration_s=float(duration_s), seed=seed)
        (tmp / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8")
        _swap_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if _cache_hit(out_dir, manifest):  # another process finished the same request first
            return _tracks_paths(out_dir, manifest)
        raise
    return _tracks_paths(out_dir, manifest)


def _simulate_into(spec: _SceneSpec, target: Path, *, num_recordings: int, duration_s: float, seed: int) -> None:
    """Build the network once, then simulate the recordings two at a time."""
    children = np.random.SeedSequence(seed).spawn(num_recordings)
    # SUMO is single-threaded; the CSV conversion holds the GIL only part of
    # the time, so two workers keep two cores busy. Each recording has its
    # own scratch directory and random generator: the order of completion
    # cannot change any file.
    workers = max(1, min(2, os.cpu_count() or 1, num_recordings))
    with tempfile.TemporaryDirectory(prefix="trajpred-sumo-") as scratch_name:
        scratch = Path(scratch_name)
        (scratch / "net").mkdir()
        network = spec.module.build_network(scratch / "net", spec.config)

        def one(i: int) -> Path:
            workdir = scratch / f"rec{i:02d}"
            workdir.mkdir()
            try:
                return spec.module.simulate_recording(
                    workdir=workdir, network=network, cfg=spec.config, out_dir=target, recording=i,
                    duration_s=duration_s, rng=np.random.default_rng(children[i - 1]),
                )  # fmt: skip
            finally:
                shutil.rmtree(workdir, ignore_errors=True)  # FCD files are large

        with ThreadPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(one, i) for i in range(1, num_recordings + 1)]
            done, pending = wait(futures, return_when=FIRST_EXCEPTION)
            for fut in pending:
                fut.cancel()
            for fut in futures:
                if fut.done() and not fut.cancelled() and fut.exception() is not None:
                    raise fut.exception()  # type: ignore[misc]


def _swap_into_place(tmp: Path, out_dir: Path) -> None:
    """Rename ``tmp`` to ``out_dir``, replacing an older simulation there."""
    if out_dir.exists() and any(out_dir.iterdir()):
        old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.parent))
        os.replace(out_dir, old / "data")
        try:
            os.replace(tmp, out_dir)
        except BaseException:
            os.replace(old / "data", out_dir)  # put the old one back
            raise
        finally:
            shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out_dir)  # a missing or empty out_dir
