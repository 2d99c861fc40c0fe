"""Preprocessing on hand-built recordings whose features are worked out by hand."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from trajpred.data.preprocess import preprocess_recording, split_of_frames
from trajpred.data.protocol import Protocol
from trajpred.data.recording import AGENT_CLASSES, Recording
from trajpred.errors import ConfigError, DataError


def make_recording(source: str, agents: list[dict], *, frame_rate: float = 25.0, location: int = 0,
                   upper=None, lower=None) -> Recording:
    """Agents: dicts with frames (array), x, y, vx, vy (arrays or scalars), cls, direction, lane changes."""
    rows = []
    for i, a in enumerate(agents):
        frames = np.asarray(a["frames"])
        n = len(frames)
        col = lambda k, default=0.0: np.broadcast_to(np.asarray(a.get(k, default), dtype=float), (n,))  # noqa: E731
        rows.append(pd.DataFrame({
            "track": i, "frame": frames, "x": col("x"), "y": col("y"), "vx": col("vx"), "vy": col("vy"),
            "ax": col("ax"), "ay": col("ay"), "heading": col("heading"), "lane": -1,
        }))
    tracks = pd.concat(rows, ignore_index=True).astype({"track": "int64", "frame": "int64", "lane": "int64"})
    agents_df = pd.DataFrame({
        "track_id": [str(i + 1) for i in range(len(agents))],
        "cls": [a.get("cls", "car") for a in agents],
        "width": [a.get("width", 2.0) for a in agents],
        "length": [a.get("length", 4.0) for a in agents],
        "driving_direction": [a.get("direction", 0) for a in agents],
        "num_lane_changes": [a.get("lane_changes", 0) for a in agents],
    })
    return Recording(source=source, name="01", frame_rate=frame_rate, location=location, tracks=tracks,
                     agents=agents_df, upper_lane_markings=upper, lower_lane_markings=lower, path="rec01")


def proto(source: str, **kw) -> Protocol:
    base = dict(obs_len=2, pred_len=3, stride=1000, split_fractions=(1.0, 0.0, 0.0), split_blocks=3)
    base.update(kw)
    return Protocol(source=source, **base)


FRAMES = np.arange(0, 21)  # 25 Hz: window of 5 steps spans frames 0, 5, 10, 15, 20


def test_highd_direction_2_frame_normalisation():
    # Lower carriageway, travelling towards +x at 20 m/s; image y points down.
    x = 100.0 + 20.0 * FRAMES / 25.0
    rec = make_recording("highd", [
        dict(frames=FRAMES, x=x, y=22.0, vx=20.0, vy=0.5, ay=0.1, heading=0.0, direction=2, length=4.0),
        dict(frames=FRAMES, x=x + 10.0, y=25.0, vx=20.0, direction=2, length=6.0),
    ], upper=np.array([8.0, 12.0, 16.0]), lower=np.array([20.0, 24.0, 28.0]))
    out = preprocess_recording(rec, proto("highd", radius=300.0, same_direction=True))
    assert out["feat"].shape == (2, 11, 5, 9)  # both cars are targets; sample 0 is track 0
    feat = out["feat"][0]
    # Origin: target's front centre (x + length/2 = 102) at the first observed frame.
    np.testing.assert_allclose(out["origin"][0], [102.0, 22.0])
    np.testing.assert_allclose(out["flip"][0], [1.0, -1.0])
    np.testing.assert_allclose(feat[0, :, 0], [0.0, 4.0, 8.0, 12.0, 16.0], atol=1e-5)
    np.testing.assert_allclose(feat[0, :, 1], 0.0, atol=1e-6)
    np.testing.assert_allclose(feat[0, :, 3], -0.5)  # vy negated
    np.testing.assert_allclose(feat[0, :, 5], -0.1)  # ay negated
    # Neighbour: front centre 110 + 3 = 113 -> x = 11; y = -(25 - 22) = -3.
    np.testing.assert_allclose(feat[1, 0, :2], [11.0, -3.0], atol=1e-5)
    # Lane context of the target: y=22 in lane [20, 24] -> 2*(2/4)-1 = 0, across
    # [20, 28] -> 2*(2/8)-1 = -0.5; both negated by the y flip.
    np.testing.assert_allclose(feat[0, 0, 7:9], [0.0, 0.5], atol=1e-6)
    # Neighbour y=25: lane [24, 28] -> -0.5, across -> 0.25; negated.
    np.testing.assert_allclose(feat[1, 0, 7:9], [0.5, -0.25], atol=1e-6)


def test_highd_direction_1_frame_normalisation():
    # Upper carriageway, travelling towards -x at 30 m/s.
    x = 300.0 - 30.0 * FRAMES / 25.0
    rec = make_recording("highd", [
        dict(frames=FRAMES, x=x, y=10.0, vx=-30.0, vy=0.0, ax=-1.0, heading=math.pi, direction=1, length=4.0),
        dict(frames=FRAMES, x=x, y=22.0, vx=20.0, direction=2),  # other carriageway: never a neighbour
    ], upper=np.array([8.0, 12.0, 16.0]), lower=np.array([20.0, 24.0, 28.0]))
    out = preprocess_recording(rec, proto("highd", radius=300.0, same_direction=True, target_classes=("car",)))
    # Both vehicles are targets, the opposite-direction one is nobody's neighbour.
    assert out["feat"].shape[0] == 2
    assert out["node_valid"][:, 1:].sum() == 0
    feat = out["feat"][0]
    np.testing.assert_allclose(out["origin"][0], [298.0, 10.0])  # front = x - length/2
    np.testing.assert_allclose(out["flip"][0], [-1.0, 1.0])
    np.testing.assert_allclose(feat[0, :, 0], [0.0, 6.0, 12.0, 18.0, 24.0], atol=1e-4)
    np.testing.assert_allclose(feat[0, :, 2], 30.0)  # vx negated: travel is +x
    np.testing.assert_allclose(feat[0, :, 4], 1.0)
    np.testing.assert_allclose(feat[0, :, 6], 0.0, atol=1e-6)  # heading pi mirrored to 0
    # y=10 in lane [8, 12] -> 0; across [8, 16] -> -0.5; y not flipped for direction 1.
    np.testing.assert_allclose(feat[0, 0, 7:9], [0.0, -0.5], atol=1e-6)


def test_round_polar_features_and_scene_frame():
    p0 = (80.976, -46.940)
    rec = make_recording("round", [
        dict(frames=FRAMES, x=p0[0] + 3.0, y=p0[1] + 4.0, heading=0.3),
        dict(frames=FRAMES, x=p0[0] - 2.0, y=p0[1], cls="pedestrian", width=0.5, length=0.5),
    ])
    out = preprocess_recording(rec, proto("round"))
    assert out["feat"].shape[0] == 1  # the pedestrian is no target
    feat = out["feat"][0]
    np.testing.assert_allclose(out["origin"][0], p0, atol=1e-4)
    np.testing.assert_allclose(feat[0, 0, :2], [3.0, 4.0], atol=1e-4)
    np.testing.assert_allclose(feat[0, 0, 7:9], [5.0, math.atan2(4.0, 3.0)], atol=1e-4)
    np.testing.assert_allclose(feat[1, 0, 7:9], [2.0, math.pi], atol=1e-4)
    np.testing.assert_allclose(feat[0, 0, 6], 0.3, atol=1e-6)
    static = out["static"][0]
    assert static[1, AGENT_CLASSES.index("pedestrian")] == 1.0
    np.testing.assert_allclose(static[1, -2:], [0.5, 0.5])


def test_downsampling_indices_and_strides():
    frames = np.arange(0, 60)
    rec = make_recording("round", [dict(frames=frames, x=frames.astype(float))])
    out = preprocess_recording(rec, proto("round", stride=7))
    # Windows span 20 frames; starts 0, 7, ..., 35 (35 + 20 = 55 <= 59; 42 + 20 > 59).
    np.testing.assert_array_equal(out["meta"][:, 1], [0, 7, 14, 21, 28, 35])
    # x encodes the frame number: each window samples every 5th frame.
    centre_x = 80.976
    np.testing.assert_allclose(out["feat"][2, 0, :, 0] + centre_x, 14 + 5 * np.arange(5), atol=1e-4)


def test_frame_rate_not_multiple_of_sample_rate_is_an_error():
    rec = make_recording("round", [dict(frames=FRAMES)], frame_rate=12.0)
    with pytest.raises(DataError, match="12 Hz is not a whole multiple"):
        preprocess_recording(rec, proto("round"))


def test_neighbour_choice_radius_and_order():
    # Target at the centre; 12 others at distances 1..12 m, plus one at 60 m.
    agents = [dict(frames=FRAMES, x=80.976, y=-46.940)]
    dists = [7, 3, 12, 1, 9, 5, 11, 2, 8, 4, 10, 6, 60]
    agents += [dict(frames=FRAMES, x=80.976 + d, y=-46.940, cls="pedestrian") for d in dists]
    rec = make_recording("round", agents)
    out = preprocess_recording(rec, proto("round", radius=50.0))
    feat = out["feat"][0]
    assert out["node_valid"][0].all()
    # Ten nearest, nearest first: distances 1..10, the 11 m, 12 m and 60 m ones dropped.
    np.testing.assert_allclose(feat[1:, 1, 0], np.arange(1, 11), atol=1e-4)
    out = preprocess_recording(rec, proto("round", radius=4.5))
    assert out["node_valid"][0].sum() == 1 + 4


def test_masks_for_agents_that_enter_and_leave():
    rec = make_recording("round", [
        dict(frames=FRAMES, x=80.976, y=-46.940),
        dict(frames=np.arange(3, 13), x=81.976, y=-46.940, cls="pedestrian"),  # present at 5, 10
        dict(frames=np.arange(5, 40), x=82.976, y=-46.940, cls="pedestrian"),  # present from 5 on
    ])
    out = preprocess_recording(rec, proto("round"))
    present = out["present"][0]
    np.testing.assert_array_equal(present[0], [True] * 5)
    np.testing.assert_array_equal(present[1], [False, True, True, False, False])
    np.testing.assert_array_equal(present[2], [False, True, True, True, True])
    # Absent steps hold zeros, never stale values.
    assert (out["feat"][0, 1, [0, 3, 4]] == 0).all()


def test_no_window_crosses_a_split_boundary():
    frames = np.arange(0, 2000)
    rec = make_recording("round", [dict(frames=frames, x=80.976 + 0.01 * frames, y=-46.940)])
    p = Protocol(source="round", obs_len=15, pred_len=25, stride=10, split_blocks=10)
    out = preprocess_recording(rec, p)
    split, run = split_of_frames(0, 1999, p)
    f0 = out["meta"][:, 1]
    span = 5 * (p.window_len - 1)
    assert len(f0) > 0
    np.testing.assert_array_equal(run[f0], run[f0 + span])
    np.testing.assert_array_equal(out["split"], split[f0])
    assert set(np.unique(out["split"])) == {0, 1, 2}
    # Every window is fully inside one split's frames.
    for s in range(3):
        starts = f0[out["split"] == s]
        assert (split[starts[:, None] + np.arange(span + 1)] == s).all()
    counts = np.bincount(split, minlength=3)
    np.testing.assert_array_equal(counts, [1600, 200, 200])


def test_identical_output_for_identical_input():
    rng = np.random.default_rng(0)
    agents = [dict(frames=np.arange(s, s + 80), x=80.976 + rng.normal(size=80).cumsum(),
                   y=-46.940 + rng.normal(size=80).cumsum()) for s in rng.integers(0, 40, size=8)]
    rec = make_recording("round", agents)
    p = Protocol(source="round", obs_len=3, pred_len=4, stride=3, split_blocks=3)
    a, b = preprocess_recording(rec, p), preprocess_recording(rec, p)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_protocol_rejects_out_of_range_settings():
    with pytest.raises(ConfigError, match="data.pred_len=-1"):
        Protocol(source="round", obs_len=15, pred_len=-1)
    with pytest.raises(ConfigError, match="target_classes"):
        Protocol(source="round", obs_len=15, target_classes=("tank",))
    with pytest.raises(ConfigError, match="data.source='foo'"):
        Protocol(source="foo", obs_len=15)


def test_scene_centres_follow_mtpgo_tables():
    from trajpred.data.protocol import known_scene_centre

    assert known_scene_centre("round", 0, "09") == (80.976, -46.940)
    assert known_scene_centre("ind", 4, "00") == (143.255, -57.912)
    assert known_scene_centre("ind", 1, "12") == (55.721, -32.748)
    assert known_scene_centre("ind", 2, "18") == (47.412, -28.838)
    assert known_scene_centre("ind", 3, "31") == (40.080, -25.417)
    assert known_scene_centre("round", 1, "02") is None
    # Unknown location: the mean position of the recording is the centre.
    rec = make_recording("round", [dict(frames=FRAMES, x=10.0, y=20.0), dict(frames=FRAMES, x=30.0, y=40.0)],
                         location=5)
    out = preprocess_recording(rec, proto("round"))
    np.testing.assert_allclose(out["origin"][0], [20.0, 30.0])
