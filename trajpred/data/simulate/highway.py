"""highD-like highway scene: two 3-lane carriageways, cars and trucks.

SUMO frame (y up): the eastbound carriageway (towards +x) lies south of the
westbound one, as in right-hand traffic. The highD image frame has y pointing
down, so the westbound carriageway is the *upper* one (small image y,
drivingDirection 1, travel towards -x) and the eastbound one the *lower*
(drivingDirection 2), exactly as in highD.

Lane changes come from speed differences (a wide car speed spread, trucks at
75-90 km/h, strong ``lcSpeedGain`` and ``lcKeepRight``) and are gradual
because of the sublane model: vehicles move laterally at most
``maxSpeedLat`` m/s with ``lcAccelLat`` m/s^2, i.e. about 4-6 s per lane change.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.simulate import fcd
from trajpred.data.simulate.fcd import FRAME_RATE, STEP_LENGTH
from trajpred.data.simulate.highd_columns import (
    headways,
    lane_change_counts,
    lane_ids,
    neighbours,
    per_track_min_positive,
)
from trajpred.data.levelx_schema import HIGHD_RECORDING_META, HIGHD_TRACKS, HIGHD_TRACKS_META
from trajpred.data.simulate.levelx_writer import HIGHD_FORMATS, write_recording
from trajpred.data.simulate import sumo_tools
from trajpred.data.simulate.sumo_tools import SimulationError, simulation_args
from trajpred.data.simulate.sumo_xml import element, lane_shapes, write_document

#: Default dataset: see ``default_params("highway")``.
HIGHWAY_DEFAULTS: dict[str, object] = {"num_recordings": 4, "duration_s": 300.0, "seed": 1234}


@dataclass(frozen=True)
class HighwayConfig:
    """Geometry and demand of the highway scene (part of the cache key)."""

    lanes_per_direction: int = 3
    lane_width: float = 3.75
    median_width: float = 4.0
    #: Visible section, as a highD drone image is ~420 m long.
    section_length: float = 420.0
    #: Road before the section in each direction, so traffic has sorted
    #: itself into lanes (and lane changes are under way) when it arrives.
    upstream_length: float = 500.0
    #: Downstream road after the section (vehicles leave without end effects).
    downstream_length: float = 150.0
    #: Lane speed (130 km/h); cars draw speedFactor around it, trucks are capped.
    lane_speed: float = 36.11
    #: Mean demand per direction; each recording scales it by U(0.8, 1.2).
    flow_per_direction_vph: float = 2000.0
    truck_share: float = 0.17
    #: Simulated time before frame 1, to fill the road.
    warmup_s: float = 60.0
    lateral_resolution: float = 0.8
    #: Image y of the topmost lane marking (highD recording 01: 8.51).
    image_top_margin: float = 8.5


#: (id, length, width, class, probability within class, extra vType attributes)
_CAR_TYPES = (
    ("car_s", 4.25, 1.92, 0.30, {}),
    ("car_m", 4.60, 1.98, 0.35, {}),
    ("car_l", 4.90, 2.05, 0.25, {}),
    ("car_x", 5.15, 2.12, 0.10, {}),
)
_TRUCK_TYPES = (
    ("truck_s", 10.0, 2.50, 0.25, {"maxSpeed": 25.0}),
    ("truck_m", 16.5, 2.55, 0.45, {"maxSpeed": 25.0}),
    ("truck_l", 18.75, 2.55, 0.30, {"maxSpeed": 23.6}),
)

#: Type id -> (length, width, highD class).
VEHICLE_TYPES: dict[str, tuple[float, float, str]] = {
    **{t[0]: (t[1], t[2], "Car") for t in _CAR_TYPES},
    **{t[0]: (t[1], t[2], "Truck") for t in _TRUCK_TYPES},
}


@dataclass(frozen=True)
class HighwayNetwork:
    """A built network and the mapping from SUMO frame to highD image frame."""

    net_file: Path
    #: SUMO x of the section's start; image x = sumo x - section_start.
    section_start: float
    #: image y = y_flip - sumo y.
    y_flip: float
    upper_markings: np.ndarray
    lower_markings: np.ndarray


def config_dict(cfg: HighwayConfig) -> dict[str, object]:
    """The config as plain JSON-able values (manifest)."""
    return asdict(cfg)


def build_network(workdir: Path, cfg: HighwayConfig) -> HighwayNetwork:
    """Write the plain XML, run netconvert and read back the lane markings."""
    road = cfg.upstream_length + cfg.section_length + cfg.upstream_length
    # Carriageway centre lines; spreadType="center" puts the lanes around them.
    half = 0.5 * cfg.median_width + 0.5 * cfg.lanes_per_direction * cfg.lane_width
    nodes = [
        element("node", {"id": "w0", "x": 0.0, "y": -half}),
        element("node", {"id": "w1", "x": road + cfg.downstream_length, "y": -half}),
        element("node", {"id": "e0", "x": road, "y": half}),
        element("node", {"id": "e1", "x": -cfg.downstream_length, "y": half}),
    ]
    common = {
        "numLanes": cfg.lanes_per_direction,
        "speed": cfg.lane_speed,
        "width": cfg.lane_width,
        "spreadType": "center",
    }
    edges = [
        element("edge", {"id": "east", "from": "w0", "to": "w1", **common}),
        element("edge", {"id": "west", "from": "e0", "to": "e1", **common}),
    ]
    nod = write_document(workdir / "highway.nod.xml", "nodes", nodes)
    edg = write_document(workdir / "highway.edg.xml", "edges", edges)
    net = workdir / "highway.net.xml"
    sumo_tools.run_tool(
        "netconvert",
        ["-n", nod.name, "-e", edg.name, "-o", net.name, "--no-turnarounds", "true",
         "--offset.disable-normalization", "true", "--no-warnings", "true",
         # Lane centres are at 3 decimals (3.75 m lanes): keep them exact.
         "--precision", "3"],
        cwd=workdir,
        what="highway network",
    )  # fmt: skip
    shapes = lane_shapes(net)

    def borders(edge: str) -> np.ndarray:
        ys = []
        for i in range(cfg.lanes_per_direction):
            width, pts = shapes[f"{edge}_{i}"]
            ys += [pts[0][1] - width / 2, pts[0][1] + width / 2]
        return np.unique(np.round(ys, 3))

    north, south = borders("west"), borders("east")
    y_flip = float(north.max()) + cfg.image_top_margin
    # Rounded as written to recordingMeta, so laneIds recomputed by a reader
    # from the file agree with the ones written.
    upper = np.round(np.sort(y_flip - north), 2)
    lower = np.round(np.sort(y_flip - south), 2)
    if len(upper) != cfg.lanes_per_direction + 1 or len(lower) != cfg.lanes_per_direction + 1:
        raise SimulationError(f"unexpected lane layout in {net}: markings {upper} / {lower}")
    section_start = cfg.upstream_length
    return HighwayNetwork(net, section_start, y_flip, upper, lower)


def _vtypes(cfg: HighwayConfig) -> list[str]:
    """vType definitions and one distribution ``mix`` with the truck share."""
    lc = {
        "laneChangeModel": "SL2015",
        "lcSublane": 1.0,
        "lcStrategic": 1.0,
        "lcCooperative": 1.0,
        "lcKeepRight": 1.5,
        "lcAccelLat": 0.6,
        "latAlignment": "center",
        "carFollowModel": "IDM",
    }
    types = []
    for tid, length, width, prob, extra in _CAR_TYPES:
        types.append(element("vType", {
            "id": tid, "vClass": "passenger", "length": length, "width": width,
            "minGap": 2.0, "accel": 2.0, "decel": 3.0, "tau": 1.2, "delta": 4,
            # 100-140 km/h desired at a 130 km/h lane speed.
            "speedFactor": "normc(0.94,0.09,0.77,1.08)", "maxSpeed": 45.0,
            "lcSpeedGain": 3.0, "lcAssertive": 1.2, "maxSpeedLat": 1.0,
            "probability": (1 - cfg.truck_share) * prob, **lc, **extra,
        }))  # fmt: skip
    for tid, length, width, prob, extra in _TRUCK_TYPES:
        types.append(element("vType", {
            "id": tid, "vClass": "truck", "length": length, "width": width,
            "minGap": 2.5, "accel": 0.8, "decel": 2.5, "tau": 1.5, "delta": 4,
            # 75-90 km/h: speedFactor below the lane speed, capped by maxSpeed.
            "speedFactor": "normc(0.66,0.03,0.58,0.72)",
            "lcSpeedGain": 0.5, "maxSpeedLat": 0.7,
            "probability": cfg.truck_share * prob, **lc, **extra,
        }))  # fmt: skip
    return [element("vTypeDistribution", {"id": "mix"}, types)]


def write_routes(path: Path, cfg: HighwayConfig, *, end_s: float, demand_factor: float) -> Path:
    """Routes: one random-arrival flow per direction over the whole horizon."""
    prob = cfg.flow_per_direction_vph * demand_factor / 3600.0
    flows = [
        element("flow", {
            "id": direction, "type": "mix", "from": direction, "to": direction,
            "begin": 0.0, "end": end_s, "probability": prob,
            "departLane": "random", "departSpeed": "desired", "departPosLat": "center",
        })
        for direction in ("east", "west")
    ]  # fmt: skip
    return write_document(path, "routes", _vtypes(cfg) + flows)


def run_sumo(
    workdir: Path, network: HighwayNetwork, cfg: HighwayConfig, *, duration_s: float, sumo_seed: int,
    demand_factor: float, what: str,
) -> Path:
    """Simulate one recording; returns the FCD CSV."""
    end_s = cfg.warmup_s + duration_s
    routes = write_routes(workdir / "routes.rou.xml", cfg, end_s=end_s, demand_factor=demand_factor)
    out = workdir / "fcd.csv"
    args = simulation_args(
        net_file=network.net_file, route_file=routes, fcd_file=out, step_length=STEP_LENGTH,
        end_s=end_s, record_from_s=cfg.warmup_s, seed=sumo_seed, attributes=fcd.FCD_ATTRIBUTES,
        extra=("--lateral-resolution", repr(cfg.lateral_resolution)),
    )  # fmt: skip
    sumo_tools.run_tool("sumo", args, cwd=workdir, what=what)
    return out


def convert(
    raw: pd.DataFrame, network: HighwayNetwork, cfg: HighwayConfig, *, warmup_steps: int, num_frames: int,
) -> tuple[dict[str, np.ndarray], dict[str, list[object] | np.ndarray]]:
    """FCD rows -> highD ``tracks`` and ``tracksMeta`` columns.

    Returns:
        (tracks columns, tracksMeta columns), each a column -> array mapping.
    """
    raw = raw[(raw["step"] >= warmup_steps) & (raw["step"] < warmup_steps + num_frames)]
    unknown = set(raw["type"].unique()) - set(VEHICLE_TYPES)
    if unknown:
        raise SimulationError(f"unexpected vehicle types in highway FCD output: {sorted(unknown)}")
    df = fcd.sort_tracks(raw)
    dims = df["type"].map({k: v[0] for k, v in VEHICLE_TYPES.items()}).to_numpy(dtype=np.float64)
    kin = fcd.kinematics(df, length=dims, dt=STEP_LENGTH, smooth_half_width=5)
    df = df.assign(
        length=dims,
        width=df["type"].map({k: v[1] for k, v in VEHICLE_TYPES.items()}).to_numpy(dtype=np.float64),
        # SUMO frame (y up) -> highD image frame (y down).
        cx=kin["x"] - network.section_start,
        cy=network.y_flip - kin["y"],
        vx=kin["vx"],
        vy=-kin["vy"],
        ax=kin["ax"],
        ay=-kin["ay"],
    )
    # Only whole boxes inside the section, as the drone image would show them.
    visible = (df["cx"] - 0.5 * df["length"] >= 0.0) & (df["cx"] + 0.5 * df["length"] <= cfg.section_length)
    df = fcd.keep_longest_run(df, visible.to_numpy(), min_steps=FRAME_RATE)
    df = fcd.sort_tracks(df.drop(columns="track"))  # ids by first appearance in the section
    track = df["track"].to_numpy()
    n_tracks = int(track.max()) + 1 if len(track) else 0
    frame = df["step"].to_numpy() - warmup_steps + 1  # highD frames start at 1
    ident = track + 1
    cx, cy = df["cx"].to_numpy(), df["cy"].to_numpy()
    length, width = df["length"].to_numpy(), df["width"].to_numpy()
    vx = df["vx"].to_numpy()
    markings = np.concatenate([network.upper_markings, network.lower_markings])
    # laneId from the centre as a reader reconstructs it from the written
    # (2-decimal) corner and height, so the file is self-consistent even for
    # a centre within 5 mm of a marking.
    y_corner = np.round(cy - 0.5 * width, 2)
    lane = lane_ids(y_corner + 0.5 * np.round(width, 2), markings)
    first_row = np.r_[0, np.flatnonzero(np.diff(track)) + 1] if len(track) else np.zeros(0, dtype=np.int64)
    direction = np.where(df["id"].str.startswith("west").to_numpy(), 1, 2)
    # Position along travel and the driver's left / right lanes: direction 1
    # drives towards -x with the median (higher laneIds) on its left.
    sign = np.where(direction == 1, -1.0, 1.0)
    s = sign * cx
    upper_lanes = np.arange(2, 2 + cfg.lanes_per_direction)
    lower_lanes = upper_lanes + cfg.lanes_per_direction + 1
    left = np.where(direction == 1, lane + 1, lane - 1)
    right = np.where(direction == 1, lane - 1, lane + 1)
    valid = np.where(direction == 1, np.isin(left, upper_lanes), np.isin(left, lower_lanes))
    left = np.where(valid, left, -1)
    valid = np.where(direction == 1, np.isin(right, upper_lanes), np.isin(right, lower_lanes))
    right = np.where(valid, right, -1)
    nb = neighbours(frame=frame, lane=lane, s=s, length=length, ident=ident, left_lane=left, right_lane=right)
    hw = headways(s=s, length=length, speed=np.abs(vx), preceding=nb["precedingIndex"])
    pre = nb["precedingIndex"]
    tracks = {
        "frame": frame,
        "id": ident,
        "x": cx - 0.5 * length,  # upper-left corner of the box
        "y": y_corner,
        "width": length,  # highD: width = x-extent, height = y-extent
        "height": width,
        "xVelocity": vx,
        "yVelocity": df["vy"].to_numpy(),
        "xAcceleration": df["ax"].to_numpy(),
        "yAcceleration": df["ay"].to_numpy(),
        # Distance from the box centre to the image border ahead / behind.
        "frontSightDistance": np.where(direction == 1, cx, cfg.section_length - cx),
        "backSightDistance": np.where(direction == 1, cfg.section_length - cx, cx),
        **hw,
        "precedingXVelocity": np.where(pre >= 0, vx[np.maximum(pre, 0)], 0.0),
        **{k: v for k, v in nb.items() if k != "precedingIndex"},
        "laneId": lane,
    }
    # Per-track summaries (rows are sorted by track, then frame).
    counts = np.bincount(track, minlength=n_tracks)
    step_dist = np.zeros(len(track))
    if len(track) > 1:
        same = track[1:] == track[:-1]
        step_dist[1:] = np.where(same, np.hypot(np.diff(cx), np.diff(cy)), 0.0)
    absvx = pd.Series(np.abs(vx)).groupby(track)
    meta = {
        "id": np.arange(1, n_tracks + 1),
        "width": length[first_row],
        "height": width[first_row],
        "initialFrame": frame[first_row],
        "finalFrame": frame[first_row] + counts - 1,
        "numFrames": counts,
        "class": df["type"].map({k: v[2] for k, v in VEHICLE_TYPES.items()}).to_numpy()[first_row],
        "drivingDirection": direction[first_row],
        "traveledDistance": np.bincount(track, weights=step_dist, minlength=n_tracks),
        "minXVelocity": absvx.min().to_numpy(),
        "maxXVelocity": absvx.max().to_numpy(),
        "meanXVelocity": absvx.mean().to_numpy(),
        "minDHW": per_track_min_positive(hw["dhw"], track, n_tracks),
        "minTHW": per_track_min_positive(hw["thw"], track, n_tracks),
        "minTTC": per_track_min_positive(hw["ttc"], track, n_tracks),
        "numLaneChanges": lane_change_counts(track, lane, n_tracks),
    }
    return tracks, meta


def recording_meta(
    recording: int, network: HighwayNetwork, tracks: dict[str, np.ndarray], meta: dict[str, np.ndarray]
) -> dict[str, list[object]]:
    """highD recordingMeta row (fixed calendar fields: no wall clock in output)."""
    frames = tracks["frame"]
    cls = np.asarray(meta["class"])
    return {
        "id": [recording],
        "frameRate": [FRAME_RATE],
        "locationId": [0],  # 0 = simulated (real highD locations are 1-6)
        "speedLimit": [-1.0],  # highD writes -1 for "no limit"
        "month": ["01.2024"],
        "weekDay": ["Mon"],
        "startTime": ["08:00"],
        "duration": [float(frames.max() - frames.min()) / FRAME_RATE if len(frames) else 0.0],
        "totalDrivenDistance": [float(np.sum(meta["traveledDistance"]))],
        "totalDrivenTime": [float(np.sum(meta["numFrames"])) / FRAME_RATE],
        "numVehicles": [len(cls)],
        "numCars": [int(np.sum(cls == "Car"))],
        "numTrucks": [int(np.sum(cls == "Truck"))],
        "upperLaneMarkings": [";".join(f"{v:.2f}" for v in network.upper_markings)],
        "lowerLaneMarkings": [";".join(f"{v:.2f}" for v in network.lower_markings)],
    }


def simulate_recording(
    *, workdir: Path, network: HighwayNetwork, cfg: HighwayConfig, out_dir: Path, recording: int,
    duration_s: float, rng: np.random.Generator,
) -> Path:
    """Simulate recording ``recording`` and write its three highD files; returns tracks.csv."""
    name = f"{recording:02d}"
    sumo_seed = int(rng.integers(1, 2**31 - 1))
    demand = float(rng.uniform(0.8, 1.2))
    fcd_file = run_sumo(
        workdir, network, cfg, duration_s=duration_s, sumo_seed=sumo_seed, demand_factor=demand,
        what=f"highway recording {name}",
    )  # fmt: skip
    raw = fcd.read_fcd_csv(fcd_file, step_length=STEP_LENGTH)
    warmup_steps = int(round(cfg.warmup_s / STEP_LENGTH))
    num_frames = int(round(duration_s * FRAME_RATE))
    tracks, meta = convert(raw, network, cfg, warmup_steps=warmup_steps, num_frames=num_frames)
    if len(meta["id"]) == 0:
        raise SimulationError(f"highway recording {name}: no vehicle crossed the section in {duration_s} s")
    columns = (HIGHD_TRACKS, HIGHD_TRACKS_META, HIGHD_RECORDING_META)
    return write_recording(out_dir, name, columns=columns, tracks=tracks, meta=meta,
                           recording_meta=recording_meta(recording, network, tracks, meta), formats=HIGHD_FORMATS)
