"""Read SUMO FCD CSV output and turn it into clean per-track kinematics.

Everything here is vectorised over all rows of a recording: tracks are
contiguous row blocks after sorting, and per-track operations (finite
differences, rolling means, run selection) are done with shifted arrays and
cumulative sums, never with a Python loop over rows or tracks.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.simulate.sumo_tools import SimulationError

#: levelX frame rate; SUMO runs with one step per frame.
FRAME_RATE = 25
STEP_LENGTH = 1.0 / FRAME_RATE

#: Attributes asked from SUMO (``--fcd-output.attributes``); the CSV columns
#: are these prefixed by ``vehicle_`` (persons are written into the same columns).
FCD_ATTRIBUTES: tuple[str, ...] = ("id", "x", "y", "angle", "type", "speed")


def read_fcd_csv(path: Path, *, step_length: float) -> pd.DataFrame:
    """Read an FCD CSV written by ``sumo --fcd-output X.csv``.

    Returns:
        DataFrame with columns ``step`` (int, simulation step index), ``id``
        (str), ``type`` (str), ``x``, ``y`` (front bumper centre, SUMO frame,
        y up), ``angle`` (SUMO degrees: clockwise from north), ``speed``.
        Rows of empty time steps are dropped.
    """
    cols = {"timestep_time": "time", **{f"vehicle_{a}": a for a in FCD_ATTRIBUTES}}
    try:
        raw = pd.read_csv(
            path,
            sep=";",
            usecols=list(cols),
            dtype={"vehicle_id": "string", "vehicle_type": "string"},
            engine="c",
        )
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise SimulationError(f"cannot read SUMO FCD output {path}: {err}") from err
    raw = raw.rename(columns=cols)
    raw = raw[raw["id"].notna()]
    # Time stamps are printed with fixed decimals; rounding to the step grid
    # gives exact integer frame numbers.
    step = np.rint(raw["time"].to_numpy(dtype=np.float64) / step_length).astype(np.int64)
    return pd.DataFrame(
        {
            "step": step,
            "id": raw["id"].astype(str).to_numpy(),
            "type": raw["type"].astype(str).to_numpy(),
            "x": raw["x"].to_numpy(dtype=np.float64),
            "y": raw["y"].to_numpy(dtype=np.float64),
            "angle": raw["angle"].to_numpy(dtype=np.float64),
            "speed": raw["speed"].to_numpy(dtype=np.float64),
        }
    )


def sort_tracks(df: pd.DataFrame) -> pd.DataFrame:
    """Sort rows by track then step; add ``track`` = dense index by first appearance.

    Numbering by first appearance (then id, for ties) is what levelX does and
    is independent of the id strings' lexical order.
    """
    first = df.groupby("id", sort=False)["step"].min()
    order = first.reset_index().sort_values(["step", "id"], kind="stable")["id"].to_numpy()
    code = pd.Series(np.arange(len(order), dtype=np.int64), index=order)
    out = df.assign(track=code.loc[df["id"].to_numpy()].to_numpy())
    return out.sort_values(["track", "step"], kind="stable").reset_index(drop=True)


def _block_bounds(track: np.ndarray, step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each row, index of the first and last row of its contiguous block.

    A block is a maximal run of rows of one track with consecutive steps.
    """
    n = len(track)
    block = block_ids(track, step)
    new = np.ones(n, dtype=bool)
    new[1:] = block[1:] != block[:-1]
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], n] - 1
    return starts[block], ends[block]


def block_ids(track: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Dense id of each row's contiguous block (one track, consecutive steps)."""
    n = len(track)
    new = np.ones(n, dtype=bool)
    if n > 1:
        new[1:] = (track[1:] != track[:-1]) | (step[1:] != step[:-1] + 1)
    return np.cumsum(new) - 1


def keep_longest_run(df: pd.DataFrame, visible: np.ndarray, *, min_steps: int) -> pd.DataFrame:
    """Keep, per track, only its longest run of consecutive visible steps.

    Dropping everything outside the visible area can split a track (a
    pedestrian leaving and re-entering); levelX tracks are one contiguous run
    each, so only the longest run is kept, and runs shorter than
    ``min_steps`` are dropped entirely.

    Args:
        df: output of :func:`sort_tracks`.
        visible: bool per row.
        min_steps: minimum run length kept.
    """
    sub = df[visible].reset_index(drop=True)
    if sub.empty:
        return sub
    track = sub["track"].to_numpy()
    start, end = _block_bounds(track, sub["step"].to_numpy())
    length = end - start + 1
    # Longest block per track; ties go to the earliest block (smallest start).
    key = pd.DataFrame({"track": track, "length": length, "start": start})
    best = key.sort_values(["track", "length", "start"], ascending=[True, False, True], kind="stable")
    best_start = best.drop_duplicates("track").set_index("track")["start"]
    keep = (start == best_start.loc[track].to_numpy()) & (length >= min_steps)
    return sub[keep].reset_index(drop=True)


def rolling_mean(values: np.ndarray, track: np.ndarray, *, half_width: int) -> np.ndarray:
    """Centred moving average over ``2*half_width+1`` rows, never across tracks.

    Rows must be sorted by track then step with consecutive steps (as after
    :func:`keep_longest_run`). Near a track's ends the window shrinks
    symmetrically so the mean stays centred (no lag at the ends).
    Works on 1-D or 2-D ``values`` (rows x channels).
    """
    if half_width <= 0 or len(values) == 0:
        return values.astype(np.float64, copy=True)
    n = len(values)
    idx = np.arange(n)
    start, end = _block_bounds(track, idx)
    w = np.minimum(np.minimum(idx - start, end - idx), half_width)
    lo, hi = idx - w, idx + w
    v = values.astype(np.float64)
    csum = np.concatenate([np.zeros((1,) + v.shape[1:]), np.cumsum(v, axis=0)])
    cnt = (hi - lo + 1).astype(np.float64)
    if v.ndim == 2:
        cnt = cnt[:, None]
    return (csum[hi + 1] - csum[lo]) / cnt


def gradient(values: np.ndarray, track: np.ndarray, *, dt: float) -> np.ndarray:
    """Time derivative per track: central differences, one-sided at track ends.

    Single-row tracks get 0. Works on 1-D or 2-D ``values``.
    """
    v = values.astype(np.float64)
    n = len(v)
    out = np.zeros_like(v)
    if n < 2:
        return out
    same_next = np.zeros(n, dtype=bool)
    same_next[:-1] = track[1:] == track[:-1]
    same_prev = np.zeros(n, dtype=bool)
    same_prev[1:] = same_next[:-1]
    nxt = np.concatenate([v[1:], v[-1:]])
    prv = np.concatenate([v[:1], v[:-1]])
    both = same_next & same_prev
    fwd = same_next & ~same_prev
    bwd = same_prev & ~same_next
    if v.ndim == 2:
        both, fwd, bwd = both[:, None], fwd[:, None], bwd[:, None]
    out = np.where(both, (nxt - prv) / (2 * dt), out)
    out = np.where(fwd, (nxt - v) / dt, out)
    out = np.where(bwd, (v - prv) / dt, out)
    return out


def kinematics(
    df: pd.DataFrame, *, length: np.ndarray, dt: float, smooth_half_width: int
) -> dict[str, np.ndarray]:
    """Box centre, heading, velocity and acceleration in the SUMO frame (y up).

    SUMO reports the front-bumper centre and a heading that follows the lane
    polyline, so it turns in small jumps at polyline vertices. The heading is
    therefore smoothed (moving average of its unit vector over
    ``2*smooth_half_width+1`` steps); velocity = speed along that heading, and
    acceleration is the smoothed time derivative of the velocity vector, so it
    includes the centripetal part in curves (SUMO's own ``acceleration`` is
    the longitudinal part only).

    Args:
        df: rows sorted by track then step, one contiguous run per track.
        length: vehicle length per row (m), to move from the front bumper to
            the centre.
        dt: step length (s).
        smooth_half_width: half width of the smoothing windows, in steps.

    Returns:
        ``x``, ``y`` (centre), ``heading`` (rad, CCW from +x), ``vx``, ``vy``,
        ``ax``, ``ay``.
    """
    # Smoothing and differences run within contiguous blocks of steps, so a
    # gap in a track (never expected, teleports are off) cannot leak across it.
    track = block_ids(df["track"].to_numpy(), df["step"].to_numpy())
    raw_h = np.radians(90.0 - df["angle"].to_numpy(dtype=np.float64))
    unit = np.stack([np.cos(raw_h), np.sin(raw_h)], axis=1)
    # The centre is taken with SUMO's own heading: that is how SUMO placed the
    # vehicle body behind the bumper.
    cx = df["x"].to_numpy() - 0.5 * length * unit[:, 0]
    cy = df["y"].to_numpy() - 0.5 * length * unit[:, 1]
    smooth = rolling_mean(unit, track, half_width=smooth_half_width)
    norm = np.linalg.norm(smooth, axis=1)
    # A full reversal inside the window (never seen, but possible for a
    # pedestrian) would give a zero vector: fall back to the raw heading.
    smooth = np.where(norm[:, None] > 1e-6, smooth / np.maximum(norm, 1e-12)[:, None], unit)
    heading = np.arctan2(smooth[:, 1], smooth[:, 0])
    speed = df["speed"].to_numpy(dtype=np.float64)
    vel = smooth * speed[:, None]
    acc = rolling_mean(gradient(vel, track, dt=dt), track, half_width=smooth_half_width)
    return {
        "x": cx,
        "y": cy,
        "heading": heading,
        "vx": vel[:, 0],
        "vy": vel[:, 1],
        "ax": acc[:, 0],
        "ay": acc[:, 1],
    }
