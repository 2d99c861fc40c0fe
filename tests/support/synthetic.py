"""A small synthetic recording in the real rounD file format, for framework tests.

Agents drive on circles around rounD location 0's centre at different radii and
speeds, so constant velocity is wrong in a known way and a model can learn.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

P0 = (80.976, -46.940)
TRACK_HEADER = ("recordingId,trackId,frame,trackLifetime,xCenter,yCenter,heading,width,length,xVelocity,"
                "yVelocity,xAcceleration,yAcceleration,lonVelocity,latVelocity,lonAcceleration,latAcceleration").split(",")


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
    tracks = pd.concat(rows, ignore_index=True)[TRACK_HEADER]
    tracks.to_csv(out_dir / f"{name}_tracks.csv", index=False, float_format="%.5f")
    pd.DataFrame(meta).to_csv(out_dir / f"{name}_tracksMeta.csv", index=False)
    span = (tracks["frame"].max() - tracks["frame"].min()) / 25.0
    pd.DataFrame([{"recordingId": int(name), "locationId": 0, "frameRate": 25, "speedLimit": 13.89,
                   "weekday": "monday", "startTime": 8, "duration": round(span, 2), "numTracks": n_agents,
                   "numVehicles": n_agents, "numVRUs": 0, "latLocation": 50.0, "lonLocation": 6.0,
                   "xUtmOrigin": 0.0, "yUtmOrigin": 0.0, "orthoPxToMeter": 0.01}]).to_csv(
        out_dir / f"{name}_recordingMeta.csv", index=False)
    return out_dir
