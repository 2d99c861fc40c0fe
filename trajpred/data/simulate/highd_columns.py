"""Derived highD columns: laneId, neighbour ids, headways, sight distances.

All functions take flat per-row arrays of one recording (image frame, y down,
highD conventions) and are vectorised with sorting + ``searchsorted``.
"""
from __future__ import annotations

import numpy as np


def lane_ids(y_center: np.ndarray, markings: np.ndarray) -> np.ndarray:
    """highD laneId: 1 + number of lane markings above the box centre.

    ``markings`` is the upper list followed by the lower list; both are
    ascending and the upper carriageway lies above the lower one, so the
    concatenation is sorted and ``searchsorted`` counts markings with y < y_c.
    """
    return 1 + np.searchsorted(np.asarray(markings, dtype=np.float64), y_center, side="left")


def lane_change_counts(track: np.ndarray, lane: np.ndarray, num_tracks: int) -> np.ndarray:
    """Number of laneId changes per track (rows sorted by track, then frame)."""
    change = np.zeros(len(track), dtype=bool)
    change[1:] = (track[1:] == track[:-1]) & (lane[1:] != lane[:-1])
    return np.bincount(track[change], minlength=num_tracks)


def _group_keys(frame: np.ndarray, lane: np.ndarray, s: np.ndarray) -> np.ndarray:
    """One sortable float per (frame, lane, position along travel)."""
    # s is within +-1000 m of the section, lanes < 16: the key keeps cm
    # resolution up to ~1e6 frames in float64.
    return (frame.astype(np.float64) * 16.0 + lane) * 1e4 + (s + 2000.0)


def neighbours(
    *,
    frame: np.ndarray,
    lane: np.ndarray,
    s: np.ndarray,
    length: np.ndarray,
    ident: np.ndarray,
    left_lane: np.ndarray,
    right_lane: np.ndarray,
) -> dict[str, np.ndarray]:
    """Neighbour ids of every row, 0 where there is none (highD convention).

    Args:
        frame, lane: frame number and laneId per row.
        s: box-centre position along the driving direction (larger = ahead).
        length: box length along travel.
        ident: the row's vehicle id (>= 1).
        left_lane, right_lane: laneId of the lane to the driver's left/right
            (any value that no row has, e.g. -1, where there is no such lane).

    Returns:
        ``precedingId``, ``followingId``, ``leftPrecedingId``,
        ``leftAlongsideId``, ``leftFollowingId`` and the ``right*`` likewise;
        plus ``precedingIndex`` (row index of the preceding vehicle, -1 if none).
        A neighbour is "alongside" when the two boxes overlap along travel.
    """
    key = _group_keys(frame, lane, s)
    order = np.argsort(key, kind="stable")
    skey = key[order]
    group = frame.astype(np.int64) * 16 + lane
    sgroup = group[order]
    n = len(key)
    out: dict[str, np.ndarray] = {}

    # Same lane: the next row in sorted order of the same group is ahead.
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(n)
    ahead = pos + 1
    behind = pos - 1
    has_ahead = (ahead < n) & (sgroup[np.minimum(ahead, n - 1)] == group)
    has_behind = (behind >= 0) & (sgroup[np.maximum(behind, 0)] == group)
    pre_idx = np.where(has_ahead, order[np.minimum(ahead, n - 1)], -1)
    fol_idx = np.where(has_behind, order[np.maximum(behind, 0)], -1)
    out["precedingIndex"] = pre_idx
    out["precedingId"] = np.where(pre_idx >= 0, ident[pre_idx], 0)
    out["followingId"] = np.where(fol_idx >= 0, ident[fol_idx], 0)

    for side, other in (("left", left_lane), ("right", right_lane)):
        ogroup = frame.astype(np.int64) * 16 + other
        qkey = _group_keys(frame, other, s)
        p = np.searchsorted(skey, qkey, side="left")  # first row at or ahead of s

        def at(i: np.ndarray) -> np.ndarray:
            """Row index at sorted position i if it is in the other lane, else -1."""
            ok = (i >= 0) & (i < n) & (sgroup[np.clip(i, 0, n - 1)] == ogroup)
            return np.where(ok, order[np.clip(i, 0, n - 1)], -1)

        a, b = at(p), at(p - 1)

        def overlaps(j: np.ndarray) -> np.ndarray:
            jj = np.maximum(j, 0)
            return (j >= 0) & (np.abs(s[jj] - s) < 0.5 * (length[jj] + length))

        a_over, b_over = overlaps(a), overlaps(b)
        alongside = np.where(a_over, a, np.where(b_over, b, -1))
        preceding = np.where(a_over, at(p + 1), a)
        following = np.where(b_over & ~a_over, at(p - 2), b)
        # Both candidates overlapping: the one ahead is alongside, the one
        # behind stays the follower.
        for name, idx in (("Preceding", preceding), ("Alongside", alongside), ("Following", following)):
            out[f"{side}{name}Id"] = np.where(idx >= 0, ident[np.maximum(idx, 0)], 0)
    return out


def headways(
    *, s: np.ndarray, length: np.ndarray, speed: np.ndarray, preceding: np.ndarray
) -> dict[str, np.ndarray]:
    """Distance / time headway and time to collision to the preceding vehicle.

    ``dhw`` is the net gap (front bumper to the leader's rear bumper); ``thw``
    = dhw / own speed; ``ttc`` = dhw / closing speed where closing, else 0.
    All three are 0 without a leader (highD convention).
    """
    has = preceding >= 0
    j = np.maximum(preceding, 0)
    dhw = np.where(has, (s[j] - 0.5 * length[j]) - (s + 0.5 * length), 0.0)
    dhw = np.maximum(dhw, 0.0)
    closing = speed - speed[j]
    thw = np.where(has & (speed > 0.1), dhw / np.maximum(speed, 0.1), 0.0)
    ttc = np.where(has & (closing > 1e-3), dhw / np.maximum(closing, 1e-3), 0.0)
    return {"dhw": dhw, "thw": thw, "ttc": ttc}


def per_track_min_positive(values: np.ndarray, track: np.ndarray, num_tracks: int) -> np.ndarray:
    """Per-track minimum of the positive values, -1 where a track has none (highD)."""
    out = np.full(num_tracks, np.inf)
    pos = values > 0
    np.minimum.at(out, track[pos], values[pos])
    return np.where(np.isfinite(out), out, -1.0)
