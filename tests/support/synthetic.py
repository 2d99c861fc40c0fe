"""A small synthetic recording in the real rounD file format, for framework tests.

Agents drive on circles around rounD location 0's centre at different radii and
speeds, so constant velocity is wrong in a known way and a model can learn.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.levelx_schema import DRONE_TRACKS, HIGHD_TRACKS

P0 = (80.976, -46.940)


def write_round_recording(out_dir: Path, *, name: str = "00", n_agents: int = 14, n_frames: int = 4000,
                          seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, meta = [], []
    for tid in range(n_agents):
        start = int(rng.integers(0, n_frames // 3))
        stop = int(min(n_frames - 1, start + rng.integers(n_frames // 2, n_frames)))
        frames = np.arange(start, stop + 1)
        t = frames / 25.0
        radius, omega, phase = rng.uniform(10, 35), rng.uniform(0.15, 0.4) * rng.choice([-1, 1]), rng.uniform(0, 6.3)
        ang = phase + omega * t
        x, y = P0[0] + radius * np.cos(ang), P0[1] + radius * np.sin(ang)
        vx, vy = -radius * omega * np.sin(ang), radius * omega * np.cos(ang)
        ax, ay = -radius * omega**2 * np.cos(ang), -radius * omega**2 * np.sin(ang)
        heading = np.degrees(np.arctan2(vy, vx)) % 360
        cls = "car" if tid % 4 else "pedestrian"
        rows.append(pd.DataFrame({
            "recordingId": int(name), "trackId": tid, "frame": frames, "trackLifetime": frames - start,
            "xCenter": x, "yCenter": y, "heading": heading, "width": 1.8, "length": 4.2,
            "xVelocity": vx, "yVelocity": vy, "xAcceleration": ax, "yAcceleration": ay,
            "lonVelocity": np.hypot(vx, vy), "latVelocity": 0.0, "lonAcceleration": 0.0,
            "latAcceleration": radius * omega**2,
        }))
        meta.append({"recordingId": int(name), "trackId": tid, "initialFrame": start, "finalFrame": stop,
                     "numFrames": len(frames), "width": 1.8, "length": 4.2, "class": cls})
    tracks = pd.concat(rows, ignore_index=True)[list(DRONE_TRACKS)]
    tracks.to_csv(out_dir / f"{name}_tracks.csv", index=False, float_format="%.5f")
    pd.DataFrame(meta).to_csv(out_dir / f"{name}_tracksMeta.csv", index=False)
    span = (tracks["frame"].max() - tracks["frame"].min()) / 25.0
    pd.DataFrame([{"recordingId": int(name), "locationId": 0, "frameRate": 25, "speedLimit": 13.89,
                   "weekday": "monday", "startTime": 8, "duration": round(span, 2), "numTracks": n_agents,
                   "numVehicles": n_agents, "numVRUs": 0, "latLocation": 50.0, "lonLocation": 6.0,
                   "xUtmOrigin": 0.0, "yUtmOrigin": 0.0, "orthoPxToMeter": 0.01}]).to_csv(
        out_dir / f"{name}_recordingMeta.csv", index=False)
    return out_dir




def write_highd_recording(out_dir: Path, *, name: str = "01", n_agents: int = 16, n_frames: int = 1500,
                          seed: int = 0) -> Path:
    """A highD-format recording: cars at constant speed in two lanes per direction, 25 Hz.

    ``(x, y)`` is the box's upper-left corner, ``width`` its x-extent (the car's
    length), as in highD.
    """
    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    upper, lower = (1.0, 4.75, 8.5), (13.0, 16.75, 20.5)  # lane markings (m, y down)
    rows, meta = [], []
    for tid in range(1, n_agents + 1):
        direction = 1 if tid % 2 else 2  # 1: driving left (upper lanes), 2: right (lower lanes)
        lane = int(rng.integers(0, 2))
        centre_y = (upper if direction == 1 else lower)[lane] + 1.875
        speed = rng.uniform(20, 35) * (-1 if direction == 1 else 1)
        start = int(rng.integers(0, n_frames // 2))
        frames = np.arange(start, min(n_frames, start + int(rng.integers(200, 400))))
        t = (frames - start) / 25.0
        x0 = 380.0 if direction == 1 else 20.0
        length, width = (4.5, 1.9) if tid % 5 else (12.0, 2.5)
        xc = x0 + speed * t
        rows.append(pd.DataFrame({
            "frame": frames, "id": tid, "x": xc - length / 2, "y": centre_y - width / 2, "width": length,
            "height": width, "xVelocity": speed, "yVelocity": 0.0, "xAcceleration": 0.0, "yAcceleration": 0.0,
            **{c: 0 for c in list(HIGHD_TRACKS)[10:24]}, "laneId": 2 + lane if direction == 1 else 5 + lane,
        }))
        meta.append({"id": tid, "width": length, "height": width, "initialFrame": int(frames[0]),
                     "finalFrame": int(frames[-1]), "numFrames": len(frames), "class": "Car" if tid % 5 else "Truck",
                     "drivingDirection": direction, "traveledDistance": abs(speed) * t[-1],
                     "minXVelocity": abs(speed), "maxXVelocity": abs(speed), "meanXVelocity": abs(speed),
                     "minDHW": -1, "minTHW": -1, "minTTC": -1, "numLaneChanges": 0})
    tracks = pd.concat(rows, ignore_index=True)[list(HIGHD_TRACKS)]
    tracks.to_csv(out_dir / f"{name}_tracks.csv", index=False, float_format="%.3f")
    pd.DataFrame(meta).to_csv(out_dir / f"{name}_tracksMeta.csv", index=False, float_format="%.3f")
    span = (tracks["frame"].max() - tracks["frame"].min()) / 25.0
    pd.DataFrame([{"id": int(name), "frameRate": 25, "locationId": 2, "speedLimit": -1, "month": "09.2017",
                   "weekDay": "Tue", "startTime": "08:00", "duration": round(span, 2), "totalDrivenDistance": 0,
                   "totalDrivenTime": 0, "numVehicles": n_agents, "numCars": n_agents, "numTrucks": 0,
                   "upperLaneMarkings": ";".join(map(str, upper)),
                   "lowerLaneMarkings": ";".join(map(str, lower))}]).to_csv(
        out_dir / f"{name}_recordingMeta.csv", index=False)
    return out_dir


INTERACTION_HEADER = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width".split(",")


def write_interaction_recording(out_dir: Path, *, stem: str = "000", n_agents: int = 12, n_frames: int = 1200,
                                seed: int = 0) -> Path:
    """An INTERACTION-format ``vehicle_tracks_<stem>.csv``: cars on circles, 10 Hz, 100 ms per frame."""
    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for tid in range(1, n_agents + 1):
        start = int(rng.integers(1, n_frames // 3))
        frames = np.arange(start, min(n_frames, start + int(rng.integers(n_frames // 2, n_frames))))
        t = frames / 10.0
        radius, omega, phase = rng.uniform(10, 30), rng.uniform(0.2, 0.4) * rng.choice([-1, 1]), rng.uniform(0, 6.3)
        ang = phase + omega * t
        vx, vy = -radius * omega * np.sin(ang), radius * omega * np.cos(ang)
        rows.append(pd.DataFrame({
            "track_id": tid, "frame_id": frames, "timestamp_ms": frames * 100, "agent_type": "car",
            "x": 1000.0 + radius * np.cos(ang), "y": 980.0 + radius * np.sin(ang), "vx": vx, "vy": vy,
            "psi_rad": np.arctan2(vy, vx), "length": 4.5, "width": 1.8,
        }))
    pd.concat(rows, ignore_index=True)[INTERACTION_HEADER].to_csv(
        out_dir / f"vehicle_tracks_{stem}.csv", index=False, float_format="%.3f")
    return out_dir


def write_eth_ucy_scene(scene_dir: Path, *, n_peds: int = 10, n_frames: int = 60, seed: int = 0) -> Path:
    """An ETH/UCY-format scene: ``train/``, ``val/``, ``test/`` each with one tab-separated
    ``frame ped x y`` file of pedestrians walking straight lines, annotated every 10 frames (2.5 Hz)."""
    rng = np.random.default_rng(seed)
    for k, split in enumerate(("train", "val", "test")):
        lines = []
        for ped in range(1, n_peds + 1):
            start = int(rng.integers(0, n_frames // 3))
            x0, y0 = rng.uniform(-5, 5, size=2)
            vx, vy = rng.uniform(-1.5, 1.5, size=2)
            for j, f in enumerate(range(start, min(n_frames, start + int(rng.integers(25, 45))))):
                lines.append((f * 10, ped + 100 * k, x0 + vx * 0.4 * j, y0 + vy * 0.4 * j))
        lines.sort()
        (scene_dir / split).mkdir(parents=True, exist_ok=True)
        (scene_dir / split / f"{split}.txt").write_text(
            "".join(f"{f}\t{p:.1f}\t{x:.3f}\t{y:.3f}\n" for f, p, x, y in lines))
    return scene_dir


def write_round_recordings(out_dir: Path, *, names: tuple[str, ...] = ("00", "01"), **kwargs) -> Path:
    """Several :func:`write_round_recording` files in one folder, recording ``i`` with seed ``i``."""
    for seed, name in enumerate(names):
        write_round_recording(out_dir, name=name, seed=seed, **kwargs)
    return out_dir
