"""Vectorised MTP-GO preprocessing: one :class:`Recording` -> sample arrays.

Every step works on whole columns with NumPy: window enumeration, neighbour
search at the last observed frame, the gather of all nodes x steps, frame
normalisation and context features. Nothing loops over rows or samples.

Array layout of the result (S samples, N = 1 + max_neighbours node slots, L =
obs_len + pred_len steps); node slot 0 is the target, empty slots have
``node_valid == False``:

``protocol.windows == "scene"`` makes N the largest number of agents in one
window of the recording instead.

- ``feat``   [S, N, L, 9] float32: x, y, vx, vy, ax, ay, heading, ctx0, ctx1
- ``present`` [S, N, L] bool
- ``static`` [S, N, 8] float32: class one-hot, width, length
- ``node_valid`` [S, N] bool
- ``origin``, ``flip`` [S, 2] float32; ``meta`` [S, 3] int64 (recording
  index, first observed frame, target track); ``split`` [S] int8 (0/1/2)
"""
from __future__ import annotations

import numpy as np

from trajpred.contract import NODE_FEATURES
from trajpred.data.protocol import Protocol, known_scene_centre
from trajpred.data.recording import AGENT_CLASSES, Recording
from trajpred.errors import DataError

#: Sources framed on their scene centre, whose context is the polar position around it: ``ctx0`` the distance,
#: ``ctx1`` the angle. highD's context is its lane features; ETH/UCY has none (both 0).
POLAR_CONTEXT_SOURCES: tuple[str, ...] = ("round", "ind", "interaction")

SPLITS = ("train", "val", "test")


def downsample_factor(frame_rate: float, sample_rate: float, *, path: str = "") -> int:
    """Native frames per sample step; the native rate must be a multiple."""
    factor = frame_rate / sample_rate
    if factor < 1 or abs(factor - round(factor)) > 1e-6:
        raise DataError(
            f"{path or 'recording'}: frame rate {frame_rate:g} Hz is not a whole multiple of "
            f"the sample rate {sample_rate:g} Hz (data.sample_rate)"
        )
    return int(round(factor))


def split_of_frames(first: int, last: int, protocol: Protocol) -> tuple[np.ndarray, np.ndarray]:
    """Split label and contiguous-run id of every frame in ``[first, last]``.

    The span is cut into ``split_blocks`` equal blocks; a seeded permutation
    gives each split its share of blocks. ``run`` increases wherever the split
    changes, so a window is leak-free iff its first and last frame share a run.
    """
    n = last - first + 1
    blocks = protocol.split_blocks
    fractions = np.asarray(protocol.split_fractions)
    counts = np.floor(fractions * blocks).astype(int)
    # A split with a positive share gets at least one block, so val/test are never silently empty.
    counts[1:] = np.where((fractions[1:] > 0) & (counts[1:] == 0), 1, counts[1:])
    counts[0] = blocks - counts[1:].sum()
    labels = np.repeat(np.arange(3, dtype=np.int8), counts)
    labels = np.random.default_rng(protocol.split_seed).permutation(labels)
    block_of_frame = np.minimum(np.arange(n) * blocks // max(n, 1), blocks - 1)
    split = labels[block_of_frame]
    run = np.concatenate([[0], np.cumsum(split[1:] != split[:-1])])
    return split, run


def scene_centre(rec: Recording, protocol: Protocol) -> np.ndarray:
    """p0 of a non-highD recording: the override, MTP-GO's table, else the median position.

    The median, not the mean: one stray track far away must not move the frame.
    """
    if protocol.scene_centre is not None:
        return np.asarray(protocol.scene_centre, dtype=np.float64)
    known = known_scene_centre(rec.source, rec.location, rec.name)
    if known is not None:
        return np.asarray(known, dtype=np.float64)
    return np.median(rec.tracks[["x", "y"]].to_numpy(), axis=0)


def _lane_context(y: np.ndarray, markings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lateral position within the lane and across the carriageway, in [-1, 1]."""
    m = np.sort(markings)
    lane = np.clip(np.searchsorted(m, y, side="right") - 1, 0, len(m) - 2)
    lo, hi = m[lane], m[lane + 1]
    in_lane = 2.0 * (y - lo) / (hi - lo) - 1.0
    across = 2.0 * (y - m[0]) / (m[-1] - m[0]) - 1.0
    return np.clip(in_lane, -1, 1), np.clip(across, -1, 1)


def _empty(protocol: Protocol) -> dict[str, np.ndarray]:
    n, length = 1 + protocol.max_neighbours, protocol.window_len
    return {
        "feat": np.zeros((0, n, length, 9), np.float32),
        "present": np.zeros((0, n, length), bool),
        "static": np.zeros((0, n, len(AGENT_CLASSES) + 2), np.float32),
        "node_valid": np.zeros((0, n), bool),
        "origin": np.zeros((0, 2), np.float32),
        "flip": np.zeros((0, 2), np.float32),
        "meta": np.zeros((0, 3), np.int64),
        "split": np.zeros((0,), np.int8),
    }


def _split_of_windows(rec: Recording, protocol: Protocol, f0: np.ndarray, span: int,
                      t_first: int, t_last: int) -> tuple[np.ndarray, np.ndarray]:
    """Which windows are leak-free and their split: the recording's own, else by time blocks."""
    if rec.split is not None:
        return np.ones(len(f0), dtype=bool), np.full(len(f0), SPLITS.index(rec.split), dtype=np.int8)
    split, run = split_of_frames(t_first, t_last, protocol)
    ok = run[f0 - t_first] == run[f0 + span - t_first]
    return ok, split[f0 - t_first]


def _target_windows(rec: Recording, protocol: Protocol, factor: int, first: np.ndarray, last: np.ndarray):
    """Target track and first frame of every window, plus its split."""
    agents = rec.agents
    is_target = agents["cls"].isin(protocol.target_classes).to_numpy()
    stride = np.full(len(agents), protocol.stride, dtype=np.int64)
    if protocol.keep_stride and "num_lane_changes" in agents:
        keeping = agents["num_lane_changes"].to_numpy() == 0
        stride[keeping] = protocol.keep_stride
    span = factor * (protocol.window_len - 1)
    n_win = np.where(is_target & (last - first >= span), (last - first - span) // stride + 1, 0)
    track = np.repeat(np.arange(len(agents)), n_win)
    offset = np.arange(n_win.sum()) - np.repeat(np.cumsum(n_win) - n_win, n_win)
    f0 = first[track] + offset * stride[track]
    ok, split = _split_of_windows(rec, protocol, f0, span, int(first.min()), int(last.max()))
    return track[ok], f0[ok], split[ok]


def _target_nodes(rec: Recording, protocol: Protocol, factor: int, first: np.ndarray, last: np.ndarray,
                  pos: np.ndarray, start: np.ndarray, has_rows: np.ndarray):
    """MTP-GO samples: node slots [S, 1 + max_neighbours] (target, then nearest neighbours; -1 empty)."""
    target, f0, split = _target_windows(rec, protocol, factor, first, last)
    if len(target) == 0:
        return np.zeros((0, 1 + protocol.max_neighbours), np.int64), f0, split
    tr = rec.tracks
    track_col = tr["track"].to_numpy()
    frame_col = tr["frame"].to_numpy()
    direction = rec.agents["driving_direction"].to_numpy()
    # Neighbours: agents present at the last observed frame, nearest first.
    t_first = int(first[has_rows].min())
    fo = f0 + factor * (protocol.obs_len - 1)
    order = np.lexsort((track_col, frame_col))
    frames_sorted = frame_col[order]
    n_frames = int(frame_col.max()) - t_first + 1
    fptr = np.searchsorted(frames_sorted, np.arange(t_first, t_first + n_frames + 1))
    per_frame = np.diff(fptr)
    width_cap = int(per_frame.max())
    slot = np.arange(width_cap)
    cand_rows = fptr[fo - t_first, None] + slot[None, :]  # [S, M] index into `order`
    cand_ok = slot[None, :] < per_frame[fo - t_first, None]
    cand_rows = order[np.where(cand_ok, cand_rows, 0)]
    cand_track = np.where(cand_ok, track_col[cand_rows], -1)
    target_row = start[target] + fo - first[target]
    dist = np.linalg.norm(pos[cand_rows] - pos[target_row, None, :], axis=-1)
    keep = cand_ok & (cand_track != target[:, None]) & (dist <= protocol.radius)
    if protocol.same_direction:
        keep &= direction[np.maximum(cand_track, 0)] == direction[target, None]
    dist = np.where(keep, dist, np.inf)
    k = min(protocol.max_neighbours, width_cap)
    nearest = np.argsort(dist, axis=1, kind="stable")[:, :k]
    nb_track = np.take_along_axis(cand_track, nearest, 1)
    nb_ok = np.isfinite(np.take_along_axis(dist, nearest, 1))
    nodes = np.full((len(target), 1 + protocol.max_neighbours), -1, dtype=np.int64)
    nodes[:, 0] = target
    nodes[:, 1 : 1 + k] = np.where(nb_ok, nb_track, -1)
    return nodes, f0, split


def _scene_nodes(rec: Recording, protocol: Protocol, factor: int, first: np.ndarray, last: np.ndarray,
                 has_rows: np.ndarray):
    """Social-GAN samples: every window start at ``stride``, nodes = agents present in all its steps.

    Node slots [S, max agents of a window] in track order (-1 empty); windows
    with fewer than ``min_agents`` agents are dropped.
    """
    span = factor * (protocol.window_len - 1)
    t_first, t_last = int(first[has_rows].min()), int(last[has_rows].max())
    f0 = np.arange(t_first, t_last - span + 1, protocol.stride, dtype=np.int64)
    eligible = has_rows & rec.agents["cls"].isin(protocol.target_classes).to_numpy()
    inside = eligible[None, :] & (first[None, :] <= f0[:, None]) & (last[None, :] >= f0[:, None] + span)  # [S, A]
    count = inside.sum(axis=1)
    ok, split = _split_of_windows(rec, protocol, f0, span, t_first, t_last)
    ok &= count >= protocol.min_agents
    inside, count, f0, split = inside[ok], count[ok], f0[ok], split[ok]
    width = int(count.max()) if len(count) else 1
    # Stable sort puts each window's agents first, in track order.
    agent = np.argsort(~inside, axis=1, kind="stable")[:, :width]
    nodes = np.where(np.arange(width)[None, :] < count[:, None], agent, -1).astype(np.int64)
    return nodes, f0, split


def _framed_features(rec: Recording, protocol: Protocol, present: np.ndarray, rows: np.ndarray, pos: np.ndarray,
                     sin_h: np.ndarray, cos_h: np.ndarray, *, target: np.ndarray, start_row: np.ndarray,
                     direction: np.ndarray, track_col: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``feat`` [S, N, L, 9], ``origin`` and ``flip`` [S, 2] where each sample has a frame of its own (highD: the
    target's first position and driving direction; ETH/UCY: its agents' mean last observed position).

    Computed only at the present node steps (the rest stay 0); the trigonometric and lane features once per
    track row, then gathered. ``start_row``: each target's row at its first window frame.
    """
    flat = np.flatnonzero(present)  # index of each present (sample, node, step) in present.ravel()
    sample_of = flat // (present.shape[1] * present.shape[2])
    r = rows.reshape(-1)[flat]
    p = pos[r]  # [P, 2]
    v = rec.tracks[["vx", "vy"]].to_numpy(np.float64)[r]
    a = rec.tracks[["ax", "ay"]].to_numpy(np.float64)[r]
    if rec.source == "highd":
        origin = pos[start_row]
        flip = np.where((direction[target] == 1)[:, None], [[-1.0, 1.0]], [[1.0, -1.0]])
        lane_y = rec.tracks["y"].to_numpy(np.float64)
        row_direction = direction[track_col]
        ctx0 = np.zeros_like(lane_y)
        ctx1 = np.zeros_like(lane_y)
        for d, markings in ((1, rec.upper_lane_markings), (2, rec.lower_lane_markings)):
            if markings is None or len(markings) < 2:
                raise DataError(f"{rec.path}: highD recording needs at least two lane markings per carriageway")
            on = row_direction == d
            in_lane, across = _lane_context(lane_y[on], np.asarray(markings, dtype=np.float64))
            ctx0[on], ctx1[on] = in_lane, across
        f = flip[sample_of]
        ctx0 = ctx0[r] * f[:, 1]
        ctx1 = ctx1[r] * f[:, 1]
        p = (p - origin[sample_of]) * f
        v = v * f
        a = a * f
        # arctan2(sin h * fy, cos h * fx) for the two flips a target's direction gives
        upper = np.arctan2(sin_h * 1.0, cos_h * -1.0)[r]
        lower = np.arctan2(sin_h * -1.0, cos_h * 1.0)[r]
        heading = np.where(f[:, 0] == -1.0, upper, lower)
    else:  # eth_ucy: no map, so each scene is framed on its agents' mean last observed position; no flip
        seen = present[:, :, protocol.obs_len - 1]
        last_obs = np.where(seen[..., None], pos[rows[:, :, protocol.obs_len - 1]], 0.0)
        origin = last_obs.sum(axis=1) / seen.sum(axis=1, keepdims=True)
        flip = np.ones((len(target), 2))
        ctx0 = ctx1 = np.zeros(len(r))
        p = p - origin[sample_of]
        heading = np.arctan2(sin_h, cos_h)[r]
    values = np.empty((len(flat), len(NODE_FEATURES)), np.float32)  # float64 -> float32 on assignment
    for i, column in enumerate((p[:, 0], p[:, 1], v[:, 0], v[:, 1], a[:, 0], a[:, 1], heading, ctx0, ctx1)):
        values[:, i] = column
    feat = np.zeros((*present.shape, len(NODE_FEATURES)), np.float32)
    feat.reshape(-1, len(NODE_FEATURES))[flat] = values
    return feat, origin, flip


def preprocess_recording(rec: Recording, protocol: Protocol, *, index: int = 0) -> dict[str, np.ndarray]:
    """Turn one recording into sample arrays (see module docstring).

    Args:
        rec: canonical recording from a reader.
        protocol: sample protocol.
        index: recording index stored in ``meta[:, 0]``.
    """
    if rec.source != protocol.source:
        raise DataError(f"{rec.path}: recording is {rec.source!r} data but data.source is {protocol.source!r}")
    factor = downsample_factor(rec.frame_rate, protocol.sample_rate, path=rec.path)
    tr = rec.tracks
    track_col = tr["track"].to_numpy()
    frame_col = tr["frame"].to_numpy()
    n_agents = rec.num_agents
    # Tracks are sorted by (track, frame) with consecutive frames, so the row
    # of (track, frame) is start[track] + frame - first[track].
    start = np.searchsorted(track_col, np.arange(n_agents))
    counts = np.bincount(track_col, minlength=n_agents)
    has_rows = counts > 0
    first = np.where(has_rows, frame_col[np.minimum(start, len(tr) - 1)], 0)
    last = first + counts - 1

    if len(tr) == 0:
        return _empty(protocol)
    agents = rec.agents
    direction = agents["driving_direction"].to_numpy()
    length_m = agents["length"].to_numpy(np.float64)
    pos = tr[["x", "y"]].to_numpy(np.float64, copy=True)
    if rec.source == "highd":
        # MTP-GO works with the front centre of each vehicle.
        ahead = np.where(direction[track_col] == 1, -1.0, 1.0)
        pos[:, 0] += ahead * 0.5 * length_m[track_col]
    if protocol.windows == "scene":
        nodes, f0, split = _scene_nodes(rec, protocol, factor, first, last, has_rows)
    else:
        nodes, f0, split = _target_nodes(rec, protocol, factor, first, last, pos, start, has_rows)
    if len(f0) == 0:
        return _empty(protocol)
    target = nodes[:, 0]
    node_valid = nodes >= 0

    # Gather every node at every window step.
    frames = f0[:, None] + factor * np.arange(protocol.window_len)[None, :]  # [S, L]
    safe = np.maximum(nodes, 0)[:, :, None]
    fr = frames[:, None, :]
    present = node_valid[:, :, None] & (fr >= first[safe]) & (fr <= last[safe])
    rows = np.where(present, start[safe] + fr - first[safe], 0)

    heading_col = tr["heading"].to_numpy(np.float64)
    sin_h, cos_h = np.sin(heading_col), np.cos(heading_col)
    if rec.source in POLAR_CONTEXT_SOURCES:
        # Every sample in the scene-centre frame, unflipped: each feature is a function of its track row
        # alone, so one table of them per row (and a zero row for the absent slots) is gathered once.
        centre = scene_centre(rec, protocol)
        origin = np.broadcast_to(centre, (len(target), 2)).copy()
        flip = np.ones((len(target), 2))
        rel = pos - centre
        vel, acc = tr[["vx", "vy"]].to_numpy(np.float64), tr[["ax", "ay"]].to_numpy(np.float64)
        # the heading only wrapped to (-pi, pi], as on highD (its flip here is x 1, which is exact)
        columns = (rel[:, 0], rel[:, 1], vel[:, 0], vel[:, 1], acc[:, 0], acc[:, 1], np.arctan2(sin_h, cos_h),
                   np.linalg.norm(rel, axis=-1), np.arctan2(rel[:, 1], rel[:, 0]))
        table = np.zeros((len(tr) + 1, len(NODE_FEATURES)), np.float32)  # float64 -> float32 on assignment
        for i, column in enumerate(columns):
            table[:-1, i] = column
        feat = table[np.where(present, rows, len(tr))]
    else:
        feat, origin, flip = _framed_features(rec, protocol, present, rows, pos, sin_h, cos_h, target=target,
                                              start_row=start[target] + f0 - first[target], direction=direction,
                                              track_col=track_col)

    cls_index = {c: i for i, c in enumerate(AGENT_CLASSES)}
    cls = agents["cls"].map(cls_index).to_numpy(np.int64)
    static_table = np.zeros((n_agents, len(AGENT_CLASSES) + 2), np.float32)
    static_table[np.arange(n_agents), cls] = 1.0
    static_table[:, -2] = agents["width"].to_numpy(np.float32)
    static_table[:, -1] = agents["length"].to_numpy(np.float32)
    static = np.where(node_valid[..., None], static_table[safe[..., 0]], 0.0).astype(np.float32)

    meta = np.stack([np.full(len(target), index), f0, target], axis=1).astype(np.int64)
    return {
        "feat": feat,
        "present": present,
        "static": static,
        "node_valid": node_valid,
        "origin": origin.astype(np.float32),
        "flip": flip.astype(np.float32),
        "meta": meta,
        "split": split.astype(np.int8),
    }
