"""Preprocessing throughput on the simulated default recordings.

``python -m trajpred.bench.data [--quick] [--cache-dir data_cache] [--reps 3] [--out results.json]``

For the SUMO highway (highD schema) and roundabout (rounD schema) defaults of
``conf/data/sim_highway.yaml`` / ``sim_round.yaml`` (simulated on first use
into ``<cache-dir>/sim/<scene>-seed<seed>``, the directory the data module
uses, and reused afterwards), with the real readers and the dataset's own
protocol:

- read (``read_recording``) and preprocess (``preprocess_recording``) are
  timed separately, per recording, ``--reps`` times; the table shows the
  median of the per-repetition totals;
- ``build_dataset`` end to end (read + preprocess + pack + ``torch.save``
  of the shards) with 1 and 2 worker processes, into a scratch directory;
- the wall time of a highD-sized input extrapolated from the highway
  recordings preprocessed with ``conf/data/highd.yaml``'s protocol;
- a reference: a straightforward per-sample Python loop over the pandas
  tracks (MTP-GO's row-wise approach: boolean-mask the frame, ``apply`` a
  distance per row, sort, then mask each neighbour's rows) for the neighbour
  search + gather, run on an evenly spaced subset of the first recording's
  samples; its arrays are asserted identical to ours, and the per-sample rate
  ratio ours / reference is printed.

``--quick`` (smoke test) simulates one short recording per scene into
``<cache-dir>/sim/<scene>-seed<seed>-quick`` and uses one repetition.
"""
from __future__ import annotations

import argparse
import bisect
import dataclasses
import functools
import math
import os
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from trajpred.atomic import write_json_atomic
from trajpred.bench import CONF, machine_info, machine_line
from trajpred.text_table import Column, render
from trajpred.data.preprocess import downsample_factor, preprocess_recording, scene_centre
from trajpred.data.protocol import Protocol
from trajpred.data.recording import AGENT_CLASSES, Recording
from trajpred.data.shards import build_dataset

#: Dataset configs benchmarked, with the scene each simulates.
DATASETS: tuple[str, ...] = ("sim_highway", "sim_round")
#: Protocol used for the highD-sized extrapolation.
HIGHD_CONFIG = "highd"
#: ``--quick``: one short recording per scene.
QUICK_SIMULATION = {"num_recordings": 1, "duration_s": 60.0}

# highD size (Krajewski et al., ITSC 2018; dataset site): 60 recordings, 16.5 h
# at 25 Hz, ~110,500 vehicles, each visible for a median 13.6 s on the ~420 m
# section. Rows of tracks.csv = vehicle-frames.
HIGHD_RECORDINGS = 60
HIGHD_VEHICLES = 110_500
HIGHD_MEDIAN_VISIBLE_S = 13.6
HIGHD_FRAME_RATE = 25.0
#: Row counts per recording the extrapolation is given for: the published
#: figures with the median visible time as the mean (a lower bound: the mean
#: exceeds the median, as slow and congested traffic stays longer), and the
#: ~1.05 M rows per recording the project plans with (a 22.8 s mean).
HIGHD_ROWS_PER_RECORDING = {
    "published, mean visible = median 13.6 s": HIGHD_VEHICLES * HIGHD_MEDIAN_VISIBLE_S * HIGHD_FRAME_RATE / HIGHD_RECORDINGS,
    "planning figure 1.05 M rows/recording": 1.05e6,
}

#: Sample arrays whose reference and vectorised versions must be identical.
COMPARED_KEYS = ("feat", "present", "static", "node_valid", "origin", "flip")


# --------------------------------------------------------------------------- configuration


def data_config(name: str) -> dict:
    """The composed ``data=<name>`` config as a plain dict (a file may inherit another; interpolations unresolved)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return OmegaConf.to_container(compose("train", overrides=[f"data={name}"]).data, resolve=False)


def protocol_of(cfg: dict) -> Protocol:
    """The :class:`Protocol` a data config describes (as the data module builds it)."""
    kw = {}
    for f in dataclasses.fields(Protocol):
        if f.name != "source" and f.name in cfg and cfg[f.name] is not None:
            value = cfg[f.name]
            kw[f.name] = tuple(value) if isinstance(value, list) else value
    return Protocol(source=cfg["source"], **kw)


def simulated_dir(cache_dir: Path, simulation: dict, *, quick: bool = False) -> Path:
    """Simulate (or reuse) a config's recordings; returns their directory.

    The full-size path is the data module's (``sim/<scene>-seed<seed>``), so
    ``make run`` and this benchmark share one cache; ``--quick`` writes beside
    it so the small request never replaces the default recordings.
    """
    from trajpred.data.simulate import simulate_recordings

    sim = dict(simulation)
    scene = sim.pop("scene")
    if quick:
        sim.update(QUICK_SIMULATION)
    out = cache_dir / "sim" / (f"{scene}-seed{sim.get('seed', 0)}" + ("-quick" if quick else ""))
    simulate_recordings(scene, out, **sim)
    return out


@dataclass(frozen=True)
class DataSpec:
    """One benchmarked input: recordings on disk, the protocol to apply, and
    optionally a second protocol whose preprocessing time feeds the highD
    extrapolation."""

    label: str
    raw_dir: Path
    protocol: Protocol
    extrapolate_protocol: Protocol | None = None


def default_specs(cache_dir: Path, *, quick: bool = False, log=print) -> list[DataSpec]:
    specs = []
    highd = protocol_of(data_config(HIGHD_CONFIG))
    for name in DATASETS:
        cfg = data_config(name)
        t0 = time.perf_counter()
        raw = simulated_dir(cache_dir, cfg["simulation"], quick=quick)
        log(f"  {name}: recordings in {raw} ({time.perf_counter() - t0:.1f} s to simulate or find)")
        protocol = protocol_of(cfg)
        specs.append(DataSpec(name, raw, protocol, highd if protocol.source == "highd" else None))
    return specs


# --------------------------------------------------------------------------- reference


def _lane_context_scalar(y: float, markings: list[float]) -> tuple[float, float]:
    lane = min(max(bisect.bisect_right(markings, y) - 1, 0), len(markings) - 2)
    lo, hi = markings[lane], markings[lane + 1]
    in_lane = 2.0 * (y - lo) / (hi - lo) - 1.0
    across = 2.0 * (y - markings[0]) / (markings[-1] - markings[0]) - 1.0
    return min(max(in_lane, -1.0), 1.0), min(max(across, -1.0), 1.0)


def reference_samples(rec: Recording, protocol: Protocol, targets, first_frames) -> dict[str, np.ndarray]:
    """Neighbour search + gather, one sample at a time, over the pandas tracks.

    The straightforward approach (as in MTP-GO's ``*_preprocess.py``): for each
    sample, mask the tracks to the last observed frame, ``apply`` a Euclidean
    distance to every row, keep those within the radius (same direction on
    highD), sort by (distance, track) and keep the nearest; then mask the
    tracks once per node to its rows in the window, and normalise. The window
    list (target, first frame) is an input: window enumeration is not part of
    what is compared.

    Returns the :func:`~trajpred.data.preprocess.preprocess_recording` arrays
    listed in :data:`COMPARED_KEYS` for exactly these windows.
    """
    factor = downsample_factor(rec.frame_rate, protocol.sample_rate, path=rec.path)
    agents = rec.agents
    direction = agents["driving_direction"].to_numpy()
    length_m = agents["length"].to_numpy(np.float64)
    highd = rec.source == "highd"
    df = rec.tracks.copy()
    ahead = np.where(direction[df["track"].to_numpy()] == 1, -1.0, 1.0) if highd else 0.0
    df["px"] = df["x"].to_numpy() + ahead * 0.5 * length_m[df["track"].to_numpy()] if highd else df["x"]
    df["py"] = df["y"]
    if not highd:
        centre = tuple(scene_centre(rec, protocol))
    markings = {1: sorted(map(float, rec.upper_lane_markings)) if highd else None,
                2: sorted(map(float, rec.lower_lane_markings)) if highd else None}
    cls_index = {c: i for i, c in enumerate(AGENT_CLASSES)}

    n, n_slots, steps = len(targets), 1 + protocol.max_neighbours, protocol.window_len
    feat = np.zeros((n, n_slots, steps, 9))
    present = np.zeros((n, n_slots, steps), bool)
    static = np.zeros((n, n_slots, len(AGENT_CLASSES) + 2), np.float32)
    node_valid = np.zeros((n, n_slots), bool)
    origin = np.zeros((n, 2))
    flip = np.ones((n, 2))
    for s, (tid, f0) in enumerate(zip(targets, first_frames)):
        tid, f0 = int(tid), int(f0)
        fo = f0 + factor * (protocol.obs_len - 1)
        me = df[(df.track == tid) & (df.frame == fo)].iloc[0]
        others = df[(df.frame == fo) & (df.track != tid)]
        if protocol.same_direction:
            others = others[direction[others.track.to_numpy()] == direction[tid]]
        if others.empty:
            dists = []
        else:
            dists = list(others.apply(lambda r: (math.sqrt((r.px - me.px) * (r.px - me.px) + (r.py - me.py) * (r.py - me.py)),
                                                 int(r.track)), axis=1))
        near = sorted(d for d in dists if d[0] <= protocol.radius)[: protocol.max_neighbours]
        nodes = [tid] + [t for _, t in near]

        if highd:
            start = df[(df.track == tid) & (df.frame == f0)].iloc[0]
            origin[s] = (start.px, start.py)
            flip[s] = (-1.0, 1.0) if direction[tid] == 1 else (1.0, -1.0)
        else:
            origin[s] = centre
        fx, fy = flip[s]
        last = f0 + factor * (steps - 1)
        for j, nid in enumerate(nodes):
            rows = df[(df.track == nid) & (df.frame >= f0) & (df.frame <= last)]
            rows = rows[(rows.frame - f0) % factor == 0]
            k = ((rows.frame - f0) // factor).to_numpy()
            node_valid[s, j] = True
            present[s, j, k] = True
            px, py = rows.px.to_numpy(), rows.py.to_numpy()
            h = rows.heading.to_numpy()
            if highd:
                ctx = np.array([_lane_context_scalar(y, markings[int(direction[nid])]) for y in rows.y.to_numpy()])
                ctx0, ctx1 = ctx[:, 0] * fy, ctx[:, 1] * fy
            else:
                rx, ry = px - centre[0], py - centre[1]
                ctx0, ctx1 = np.sqrt(rx * rx + ry * ry), np.arctan2(ry, rx)
            feat[s, j, k] = np.stack([
                (px - origin[s, 0]) * fx, (py - origin[s, 1]) * fy,
                rows.vx.to_numpy() * fx, rows.vy.to_numpy() * fy, rows.ax.to_numpy() * fx, rows.ay.to_numpy() * fy,
                np.arctan2(np.sin(h) * fy, np.cos(h) * fx), ctx0, ctx1,
            ], axis=1)  # fmt: skip
            a = agents.iloc[nid]
            static[s, j, cls_index[a["cls"]]] = 1.0
            static[s, j, -2:] = (a["width"], a["length"])
    return {"feat": feat.astype(np.float32), "present": present, "static": static, "node_valid": node_valid,
            "origin": origin.astype(np.float32), "flip": flip.astype(np.float32)}


def compare_reference(rec: Recording, protocol: Protocol, ours: dict[str, np.ndarray], *, n: int) -> dict:
    """Run the reference on ``n`` evenly spaced samples of ``ours``; assert identical arrays."""
    total = len(ours["split"])
    idx = np.unique(np.linspace(0, total - 1, min(n, total)).round().astype(int))
    t0 = time.perf_counter()
    ref = reference_samples(rec, protocol, ours["meta"][idx, 2], ours["meta"][idx, 1])
    elapsed = time.perf_counter() - t0
    for key in COMPARED_KEYS:
        if not np.array_equal(ours[key][idx], ref[key]):
            bad = np.argwhere(ours[key][idx] != ref[key])[:3].tolist()
            raise AssertionError(f"{rec.path}: reference and vectorised preprocessing differ in {key!r} at {bad}")
    return {"ref_samples": int(len(idx)), "ref_s": elapsed, "ref_samples_per_s": len(idx) / elapsed,
            "identical": True}


# --------------------------------------------------------------------------- measurements


def _median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def bench_spec(spec: DataSpec, *, reps: int, build_reps: int, ref_samples: int, scratch: Path,
               scale_recordings: int = 16, log=print) -> dict:
    """All measurements of one input."""
    from trajpred.data.readers import list_recordings, read_recording

    source = spec.protocol.source
    names = list_recordings(source, spec.raw_dir)
    read = functools.partial(read_recording, source, spec.raw_dir)
    read_t = [[0.0] * len(names) for _ in range(reps)]
    prep_t = [[0.0] * len(names) for _ in range(reps)]
    for r in range(reps):
        recs, parts = [], []
        for i, name in enumerate(names):
            t0 = time.perf_counter()
            rec = read(name)
            t1 = time.perf_counter()
            arrays = preprocess_recording(rec, spec.protocol, index=i)
            t2 = time.perf_counter()
            read_t[r][i], prep_t[r][i] = t1 - t0, t2 - t1
            recs.append(rec)
            parts.append(arrays)
    rows = sum(len(rec.tracks) for rec in recs)
    samples = sum(len(a["split"]) for a in parts)
    read_s, prep_s = _median([sum(t) for t in read_t]), _median([sum(t) for t in prep_t])
    bytes_per_sample = sum(v.nbytes for a in parts for v in a.values()) / max(samples, 1)
    row: dict[str, object] = {
        "source": spec.label, "format": source, "raw_dir": str(spec.raw_dir), "recordings": len(names),
        "input_rows": rows, "samples": samples, "read_s": read_s, "preprocess_s": prep_s,
        "input_rows_per_s": rows / (read_s + prep_s), "samples_per_s": samples / (read_s + prep_s),
        "preprocess_samples_per_s": samples / prep_s, "bytes_per_sample": bytes_per_sample,
        "read_times_s": read_t, "preprocess_times_s": prep_t, "protocol": spec.protocol.to_dict(),
    }
    log(f"  {spec.label}: {rows:,} rows -> {samples:,} samples; read {read_s:.2f} s, preprocess {prep_s:.2f} s")

    for workers in (1, 2):
        times = []
        for r in range(build_reps):
            out = scratch / f"{spec.label}-w{workers}-{r}"
            t0 = time.perf_counter()
            build_dataset(read=read, recordings=names, raw_dir=spec.raw_dir, protocol=spec.protocol, out_dir=out,
                          workers=workers, log=lambda _msg: None)
            times.append(time.perf_counter() - t0)
            shutil.rmtree(out, ignore_errors=True)
        row[f"build_w{workers}_s"] = _median(times)
    log(f"  {spec.label}: build_dataset {row['build_w1_s']:.2f} s (1 worker), {row['build_w2_s']:.2f} s (2 workers)")

    if spec.extrapolate_protocol is not None:
        times, n_samples = [], 0
        for _ in range(reps):
            t0 = time.perf_counter()
            n_samples = sum(len(preprocess_recording(rec, spec.extrapolate_protocol, index=i)["split"])
                            for i, rec in enumerate(recs))
            times.append(time.perf_counter() - t0)
        row["extrapolate_protocol"] = spec.extrapolate_protocol.to_dict()
        row["extrapolate_preprocess_s"] = _median(times)
        row["extrapolate_samples"] = n_samples
        # Worker scaling on a longer list (each recording several times), so the
        # pool's fixed start-up cost weighs as little as it would on 60 recordings.
        copies = max(1, -(-scale_recordings // len(names)))
        scaled = {"copies": copies, "recordings": copies * len(names), "rows": copies * rows,
                  "samples": copies * n_samples}
        for workers in (1, 2):
            times = []
            for r in range(build_reps):
                out = scratch / f"{spec.label}-scaled-w{workers}-{r}"
                t0 = time.perf_counter()
                build_dataset(read=read, recordings=list(names) * copies, raw_dir=spec.raw_dir,
                              protocol=spec.extrapolate_protocol, out_dir=out, workers=workers, log=lambda _msg: None)
                times.append(time.perf_counter() - t0)
                shutil.rmtree(out, ignore_errors=True)
            scaled[f"build_w{workers}_s"] = _median(times)
        row["scaled_build"] = scaled
        log(f"  {spec.label}: highD protocol, {scaled['recordings']} recordings ({scaled['rows']:,} rows): "
            f"build_dataset {scaled['build_w1_s']:.2f} s (1 worker), {scaled['build_w2_s']:.2f} s (2 workers)")

    ours0 = parts[0]
    if ref_samples > 0 and len(ours0["split"]):
        cmp = compare_reference(recs[0], spec.protocol, ours0, n=ref_samples)
        ours_rate = len(ours0["split"]) / _median([t[0] for t in prep_t])
        cmp.update(ours_samples_per_s=ours_rate, speed_ratio=ours_rate / cmp["ref_samples_per_s"],
                   reference_recording=names[0], reference_recording_rows=len(recs[0].tracks))
        row["reference"] = cmp
        log(f"  {spec.label}: reference {cmp['ref_samples']} samples in {cmp['ref_s']:.1f} s, identical; "
            f"ours/reference {cmp['speed_ratio']:,.0f}x")
    return row


def extrapolate_highd(row: dict) -> list[dict]:
    """highD-sized ``build_dataset`` wall time from the highway measurements.

    ``build_dataset`` end to end (hash, read, preprocess, results to the
    parent, concat, pack, ``torch.save``) with the highD protocol, on the
    simulated highway recordings repeated to a longer list, per input row,
    times highD's rows; once per worker count. Linear in rows: fixed costs
    (pool start-up) are small on the longer list, and the simulated highway has
    fewer vehicles per frame than highD (the neighbour search grows with them).
    """
    scaled = row["scaled_build"]
    out = []
    for assumption, per_rec in HIGHD_ROWS_PER_RECORDING.items():
        total_rows = per_rec * HIGHD_RECORDINGS
        samples = total_rows * scaled["samples"] / scaled["rows"]
        out.append({
            "assumption": assumption, "recordings": HIGHD_RECORDINGS, "rows_per_recording": per_rec,
            "total_rows": total_rows, "est_samples": samples,
            "est_memory_gib": samples * row["bytes_per_sample"] / 2**30,
            "est_w1_s": total_rows * scaled["build_w1_s"] / scaled["rows"],
            "est_w2_s": total_rows * scaled["build_w2_s"] / scaled["rows"],
            "us_per_row_w1": 1e6 * scaled["build_w1_s"] / scaled["rows"],
            "us_per_row_w2": 1e6 * scaled["build_w2_s"] / scaled["rows"],
            "speedup_2_workers": scaled["build_w1_s"] / scaled["build_w2_s"],
            "scaled_recordings": scaled["recordings"], "scaled_rows": scaled["rows"],
        })  # fmt: skip
    return out


def run(*, cache_dir: str | Path = "data_cache", quick: bool = False, reps: int | None = None,
        ref_samples: int | None = None, specs: list[DataSpec] | None = None, log=print) -> dict:
    """Run the data benchmark; returns ``{"machine", "sources", "highd_extrapolation", ...}``."""
    reps = reps if reps is not None else (1 if quick else 3)
    build_reps = 1 if quick else 2
    scale_recordings = 2 if quick else 16
    ref_samples = ref_samples if ref_samples is not None else (10 if quick else 150)
    info = machine_info()
    log(machine_line(info))
    t0 = time.perf_counter()
    specs = specs if specs is not None else default_specs(Path(cache_dir), quick=quick, log=log)
    scratch = Path(tempfile.mkdtemp(prefix="trajpred-bench-data-"))
    try:
        rows = [bench_spec(s, reps=reps, build_reps=build_reps, ref_samples=ref_samples, scratch=scratch,
                           scale_recordings=scale_recordings, log=log) for s in specs]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    highway = next((r for r in rows if "extrapolate_samples" in r), None)
    return {
        "machine": info, "reps": reps, "build_reps": build_reps, "sources": rows,
        "highd_extrapolation": extrapolate_highd(highway) if highway is not None else [],
        "wall_s": time.perf_counter() - t0,
    }


def _minutes(s: float) -> str:
    return f"{s:,.0f} s ({s / 60:.1f} min)"


SOURCE_COLUMNS = (
    Column("source", "source"),
    Column("recordings", "recordings", "d"),
    Column("input_rows", "input rows", ",d"),
    Column("samples", "samples", ",d"),
    Column("read_s", "read s", ".2f"),
    Column("preprocess_s", "preprocess s", ".2f"),
    Column("input_rows_per_s", "input rows/s", ",.0f"),
    Column("samples_per_s", "samples/s", ",.0f"),
    Column("build_w1_s", "build 1w s", ".2f"),
    Column("build_w2_s", "build 2w s", ".2f"),
)
REFERENCE_COLUMNS = (
    Column("source", "source"),
    Column("ref_samples", "subset", "d"),
    Column("ours_samples_per_s", "ours samples/s", ",.0f"),
    Column("ref_samples_per_s", "reference samples/s", ",.1f"),
    Column("speed_ratio", "ours/reference", lambda v: f"{v:,.0f}x"),
    Column("identical", "identical", lambda v: "yes" if v else "NO"),
)
EXTRAPOLATION_COLUMNS = (
    Column("assumption", "highD rows assumption"),
    Column("rows_per_recording", "rows/recording", lambda v: f"{v / 1e6:.2f} M"),
    Column("total_rows", "total rows", lambda v: f"{v / 1e6:.1f} M"),
    Column("est_samples", "est. samples", ",.0f"),
    Column("est_w1_s", "1 worker", _minutes),
    Column("est_w2_s", "2 workers", _minutes),
    Column("est_memory_gib", "sample arrays GiB", ".1f"),
)


def report(result: dict) -> str:
    parts = [render(
        result["sources"], SOURCE_COLUMNS,
        title=f"Preprocessing throughput (median of {result['reps']} repetitions; build: median of "
              f"{result['build_reps']})",
        notes=("rows/s and samples/s: per second of read + preprocess; build = build_dataset end to end "
               "(read + preprocess + pack + torch.save shards) with 1 / 2 worker processes.",),
    )]
    refs = [{"source": r["source"], **r["reference"]} for r in result["sources"] if "reference" in r]
    if refs:
        parts.append(render(
            refs, REFERENCE_COLUMNS,
            title="Vectorised vs per-sample pandas loop (MTP-GO style) neighbour search + gather, same run",
            notes=("subset: evenly spaced samples of the first recording; ours: preprocess_recording of that whole "
                   "recording (incl. window enumeration) / its samples; arrays asserted identical on the subset.",),
        ))
    if result["highd_extrapolation"]:
        e = result["highd_extrapolation"][0]
        parts.append(render(
            result["highd_extrapolation"], EXTRAPOLATION_COLUMNS,
            title=(f"Extrapolated build_dataset wall time for highD ({HIGHD_RECORDINGS} recordings, "
                   f"conf/data/{HIGHD_CONFIG}.yaml protocol)"),
            notes=(f"published: {HIGHD_VEHICLES:,} vehicles x median {HIGHD_MEDIAN_VISIBLE_S} s visible x "
                   f"{HIGHD_FRAME_RATE:g} Hz = {HIGHD_VEHICLES * HIGHD_MEDIAN_VISIBLE_S * HIGHD_FRAME_RATE / 1e6:.1f} M "
                   "rows (16.5 h, 60 x ~17 min); a lower bound, the mean visible time exceeds the median.",
                   f"model: build_dataset (highD protocol) on the simulated highway recordings repeated to "
                   f"{e['scaled_recordings']} ({e['scaled_rows'] / 1e6:.2f} M rows): {e['us_per_row_w1']:.2f} / "
                   f"{e['us_per_row_w2']:.2f} us per row with 1 / 2 workers (speed-up "
                   f"{e['speedup_2_workers']:.2f}x), times the rows above.",
                   "memory: build_dataset holds every recording's sample arrays (last column), then a "
                   "concatenated copy, before writing shards."),
        ))
    return "\n\n".join(parts)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(prog="python -m trajpred.bench.data", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one short simulated recording per scene, 1 repetition")
    parser.add_argument("--cache-dir", default=os.environ.get("TRAJPRED_CACHE", "data_cache"), type=Path,
                        help="where simulated recordings are cached (default: $TRAJPRED_CACHE or data_cache, "
                        "as conf/train.yaml)")
    parser.add_argument("--reps", type=int, help="timing repetitions (default 3; quick 1)")
    parser.add_argument("--ref-samples", type=int, help="samples the reference loop runs on (default 150; quick 10)")
    parser.add_argument("--out", type=Path, help="also write the results as JSON (atomically)")
    args = parser.parse_args(argv)
    result = run(cache_dir=args.cache_dir, quick=args.quick, reps=args.reps, ref_samples=args.ref_samples)
    print()
    print(report(result), flush=True)
    print(f"\n(total {result['wall_s']:.0f} s)")
    if args.out:
        write_json_atomic(args.out, result)
        print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
