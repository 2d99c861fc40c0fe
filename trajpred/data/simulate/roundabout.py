"""rounD-like roundabout scene: single-lane roundabout, 4 arms, mixed traffic.

Geometry (SUMO frame, y up, roundabout centre at the origin; the output frame
translates it to rounD location 0's scene centre p0): a ring of radius
``ring_radius`` (lane centre line) driven counter-clockwise; each arm has a
two-way approach road that splits, ``split_distance`` from the ring, into a
one-way entry and a one-way exit around a splitter island (so entering and
leaving are flared, not right-angled). A zebra crossing (pedestrians have
priority) sits at the split node of each arm, and sidewalks run along the
outer edge of the arms and of the ring, so pedestrians walk around the
roundabout and cross the arms there.

Vehicles (cars, vans, trucks, bicycles on the road) enter on every arm and
leave on another; pedestrians walk from one arm to another. Everything is
inserted on invisible feeder roads outside the visible disc, so tracks start
at the border of the scene as in a drone recording.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from trajpred.data.simulate import fcd
from trajpred.data.simulate.fcd import FRAME_RATE, STEP_LENGTH
from trajpred.data.levelx_schema import DRONE_RECORDING_META, DRONE_TRACKS, DRONE_TRACKS_META
from trajpred.data.simulate.levelx_writer import ROUND_FORMATS, write_recording
from trajpred.data.simulate import sumo_tools
from trajpred.data.simulate.sumo_tools import SimulationError, simulation_args
from trajpred.data.simulate.sumo_xml import element, write_document

#: Default dataset: see ``default_params("roundabout")``.
ROUNDABOUT_DEFAULTS: dict[str, object] = {"num_recordings": 4, "duration_s": 400.0, "seed": 1234}

#: rounD location 0's scene centre p0 (DESIGN §2): the roundabout centre in
#: the output frame, so the rounD preprocessing centres it correctly.
SCENE_CENTRE: tuple[float, float] = (80.976, -46.940)
LOCATION_ID = 0

#: Arm names, counter-clockwise (the order vehicles meet them on the ring).
ARM_NAMES: tuple[str, ...] = ("E", "N", "W", "S")


@dataclass(frozen=True)
class RoundaboutConfig:
    """Geometry and demand of the roundabout scene (part of the cache key)."""

    ring_radius: float = 20.0
    #: Direction of each arm axis from the centre (degrees, CCW from +x),
    #: ascending. Not a right-angled cross: real arms are not axis-aligned,
    #: and neither should be the velocities a model sees.
    arm_angles: tuple[float, ...] = (12.0, 97.0, 195.0, 283.0)
    lane_width: float = 3.5
    #: Visible part of each arm, from the ring (rounD arms: ~60-80 m in view).
    arm_length: float = 70.0
    #: Invisible feeder beyond the visible arm, where agents are inserted.
    feeder_length: float = 60.0
    #: Distance from the ring to the split node / zebra crossing.
    split_distance: float = 14.0
    #: Half-angle between an arm's exit and entry on the ring (degrees).
    split_half_angle: float = 11.0
    sidewalk_width: float = 2.0
    arm_speed: float = 13.89
    ring_speed: float = 8.33
    #: Vehicles per hour entering on each arm (mean; scaled per recording).
    #: ~360 keeps entry queues realistic (15-25 % of vehicle time standing);
    #: above ~420 SUMO's single-lane entries saturate and queues grow.
    vehicles_per_arm_vph: float = 360.0
    #: Bicycles ride on the road; a slow cyclist blocks the single lane, so
    #: more of them lower the vehicles' throughput noticeably.
    bicycles_per_arm_vph: float = 12.0
    pedestrians_per_arm_ph: float = 40.0
    #: Simulated time before frame 0, to fill the scene.
    warmup_s: float = 60.0


#: Type id -> (length, width, rounD class, share within motor vehicles).
VEHICLE_TYPES: dict[str, tuple[float, float, str, float]] = {
    "car_s": (4.05, 1.78, "car", 0.30),
    "car_m": (4.45, 1.83, "car", 0.30),
    "car_l": (4.85, 1.90, "car", 0.20),
    "van": (5.60, 2.05, "van", 0.12),
    "truck_s": (8.50, 2.45, "truck", 0.05),
    "truck_l": (11.50, 2.55, "truck", 0.03),
}
BICYCLE_TYPE = ("bike", 1.80, 0.65, "bicycle")
PEDESTRIAN_TYPE = ("ped", 0.45, 0.65, "pedestrian")
AGENT_TYPES: dict[str, tuple[float, float, str]] = {
    **{k: v[:3] for k, v in VEHICLE_TYPES.items()},
    BICYCLE_TYPE[0]: BICYCLE_TYPE[1:],
    PEDESTRIAN_TYPE[0]: PEDESTRIAN_TYPE[1:],
}

#: Turn probabilities by number of arms passed (1 = first exit = right turn).
TURN_SHARES: dict[int, float] = {1: 0.35, 2: 0.40, 3: 0.25}


@dataclass(frozen=True)
class RoundaboutNetwork:
    """A built network; output frame = SUMO frame + ``SCENE_CENTRE``."""

    net_file: Path
    #: Agents are visible within this distance of the centre.
    visible_radius: float


def config_dict(cfg: RoundaboutConfig) -> dict[str, object]:
    """The config as plain JSON-able values (manifest)."""
    return asdict(cfg)


def _polar(r: float, deg: float) -> tuple[float, float]:
    a = math.radians(deg)
    return (r * math.cos(a), r * math.sin(a))


def _shape(points: list[tuple[float, float]]) -> str:
    return " ".join(f"{x:.3f},{y:.3f}" for x, y in points)


def _flare(cfg: RoundaboutConfig, axis: float, *, entry: bool) -> list[tuple[float, float]]:
    """Curved entry / exit from the split node to the ring, without kinks.

    In polar coordinates the angle moves away from the arm axis
    quadratically, so the road leaves the split node straight along the axis
    and meets the ring at a slant: heading (and hence velocity) changes
    smoothly instead of turning at polyline corners.
    """
    n = 12
    pts = []
    for j in range(n + 1):
        t = j / n  # 0 at the split node, 1 at the ring
        r = cfg.ring_radius + cfg.split_distance * (1.0 - t)
        side = 1.0 if entry else -1.0
        pts.append(_polar(r, axis + side * cfg.split_half_angle * t * t))
    return pts if entry else pts[::-1]


def build_network(workdir: Path, cfg: RoundaboutConfig) -> RoundaboutNetwork:
    """Write the plain XML (nodes, edges, crossings), run netconvert."""
    R, d = cfg.ring_radius, cfg.split_half_angle
    arms = dict(zip(ARM_NAMES, cfg.arm_angles, strict=True))
    names = list(arms)
    nodes, edges, crossings, ring_edges = [], [], [], []
    lane = {"numLanes": 1, "width": cfg.lane_width}
    walk = {"sidewalkWidth": cfg.sidewalk_width}
    for k, a in arms.items():
        for nid, pos in (
            (f"f{k}", _polar(R + cfg.arm_length + cfg.feeder_length, a)),  # feeder end
            (f"a{k}", _polar(R + cfg.arm_length, a)),  # border of the visible area
            (f"x{k}", _polar(R + cfg.split_distance, a)),  # split node, zebra crossing
            (f"ex{k}", _polar(R, a - d)),  # exit from the ring (reached first, CCW)
            (f"en{k}", _polar(R, a + d)),  # entry onto the ring
        ):
            nodes.append(element("node", {"id": nid, "x": round(pos[0], 3), "y": round(pos[1], 3), "type": "priority"}))
        arm = {**lane, "speed": cfg.arm_speed, **walk}
        edges += [
            element("edge", {"id": f"fin{k}", "from": f"f{k}", "to": f"a{k}", **arm}),
            element("edge", {"id": f"ain{k}", "from": f"a{k}", "to": f"x{k}", **arm}),
            element("edge", {"id": f"in{k}", "from": f"x{k}", "to": f"en{k}", **lane, "speed": cfg.ring_speed,
                             **walk, "shape": _shape(_flare(cfg, a, entry=True))}),
            element("edge", {"id": f"out{k}", "from": f"ex{k}", "to": f"x{k}", **lane, "speed": cfg.arm_speed,
                             **walk, "shape": _shape(_flare(cfg, a, entry=False))}),
            element("edge", {"id": f"aout{k}", "from": f"x{k}", "to": f"a{k}", **arm}),
            element("edge", {"id": f"fout{k}", "from": f"a{k}", "to": f"f{k}", **arm}),
        ]  # fmt: skip
        crossings.append(element("crossing", {"node": f"x{k}", "edges": f"ain{k} aout{k}", "priority": True}))
    for i, k in enumerate(names):
        nxt = names[(i + 1) % len(names)]
        a0 = arms[k]
        a1 = arms[nxt] if arms[nxt] > a0 else arms[nxt] + 360.0
        # Two ring edges per arm: exit -> entry (splitter side, no sidewalk:
        # it would be a sidewalk on the island) and entry -> next exit.
        for eid, frm, to, b0, b1, side in (
            (f"r{k}", f"ex{k}", f"en{k}", a0 - d, a0 + d, {}),
            (f"r{k}{nxt}", f"en{k}", f"ex{nxt}", a0 + d, a1 - d, walk),
        ):
            n_pts = max(2, int(abs(b1 - b0) / 2.0))  # a vertex every ~2 degrees
            pts = [_polar(R, b0 + (b1 - b0) * j / n_pts) for j in range(n_pts + 1)]
            edges.append(element("edge", {
                "id": eid, "from": frm, "to": to, **lane, "speed": cfg.ring_speed, **side,
                "shape": _shape(pts),
            }))  # fmt: skip
            ring_edges.append(eid)
    edges.append(element("roundabout", {
        "nodes": " ".join(f"{p}{k}" for k in names for p in ("ex", "en")),
        "edges": " ".join(ring_edges),
    }))  # fmt: skip
    nod = write_document(workdir / "roundabout.nod.xml", "nodes", nodes)
    edg = write_document(workdir / "roundabout.edg.xml", "edges", edges)
    con = write_document(workdir / "roundabout.con.xml", "connections", crossings)
    net = workdir / "roundabout.net.xml"
    sumo_tools.run_tool(
        "netconvert",
        ["-n", nod.name, "-e", edg.name, "-x", con.name, "-o", net.name,
         "--no-turnarounds", "true", "--walkingareas", "true",
         "--offset.disable-normalization", "true", "--no-warnings", "true",
         # Smoother curves through junctions: heading changes in smaller steps.
         "--junctions.internal-link-detail", "20",
         # Entries see the ring well: no creeping up to a 9 m sight line.
         "--roundabouts.visibility-distance", "30",
         # Turning speeds for at most 3.5 m/s^2 lateral acceleration (SUMO's
         # default 5.5 is more than drivers accept in a roundabout).
         "--junctions.limit-turn-speed", "3.5"],
        cwd=workdir,
        what="roundabout network",
    )  # fmt: skip
    return RoundaboutNetwork(net, visible_radius=R + cfg.arm_length)


def _types() -> list[str]:
    """vTypes: a motor-vehicle distribution, bicycles and pedestrians."""
    common = {"carFollowModel": "IDM", "delta": 4, "tau": 1.2, "minGap": 2.0}
    motor = [
        element("vType", {
            "id": tid, "vClass": {"car": "passenger", "van": "delivery", "truck": "truck"}[cls],
            "length": length, "width": width, "probability": share,
            "accel": 1.2 if cls == "truck" else 2.2, "decel": 3.0,
            "speedFactor": "normc(1.0,0.1,0.75,1.2)", **common,
        })
        for tid, (length, width, cls, share) in VEHICLE_TYPES.items()
    ]  # fmt: skip
    bike = element("vType", {
        "id": BICYCLE_TYPE[0], "vClass": "bicycle", "length": BICYCLE_TYPE[1], "width": BICYCLE_TYPE[2],
        "maxSpeed": 7.0, "accel": 1.5, "decel": 2.5, "speedFactor": "normc(0.9,0.1,0.65,1.1)",
        "minGap": 1.0, "carFollowModel": "IDM", "delta": 4, "tau": 1.0,
    })  # fmt: skip
    ped = element("vType", {
        "id": PEDESTRIAN_TYPE[0], "vClass": "pedestrian", "length": PEDESTRIAN_TYPE[1],
        "width": PEDESTRIAN_TYPE[2], "speedFactor": "normc(1.0,0.15,0.6,1.4)",
    })  # fmt: skip
    return [element("vTypeDistribution", {"id": "motor"}, motor), bike, ped]


def write_routes(path: Path, cfg: RoundaboutConfig, *, end_s: float, demand_factor: float) -> Path:
    """Random-arrival flows from every arm to every other arm."""
    names = list(ARM_NAMES)
    items = _types()
    rate = {  # agents per second per arm; a zero rate is no flow (SUMO rejects probability 0)
        "veh": cfg.vehicles_per_arm_vph * demand_factor / 3600.0,
        "bike": cfg.bicycles_per_arm_vph * demand_factor / 3600.0,
        "ped": cfg.pedestrians_per_arm_ph * demand_factor / 3600.0,
    }
    for i, k in enumerate(names):
        for passed, share in TURN_SHARES.items():
            to = names[(i + passed) % len(names)]
            common = {"from": f"fin{k}", "to": f"fout{to}", "begin": 0.0, "end": end_s}
            for kind, vtype in (("veh", "motor"), ("bike", BICYCLE_TYPE[0])):
                if rate[kind] > 0:
                    items.append(element("flow", {
                        "id": f"{kind}{k}{to}", "type": vtype, **common,
                        "probability": rate[kind] * share, "departSpeed": "max",
                    }))  # fmt: skip
            if rate["ped"] > 0:
                # Pedestrians: every destination equally likely.
                items.append(element("personFlow", {
                    "id": f"ped{k}{to}", "type": PEDESTRIAN_TYPE[0], "begin": 0.0, "end": end_s,
                    "probability": rate["ped"] / len(TURN_SHARES), "departPos": "random",
                }, [element("walk", {"from": f"fin{k}", "to": f"fout{to}", "arrivalPos": "random"})]))  # fmt: skip
    return write_document(path, "routes", items)


def run_sumo(
    workdir: Path, network: RoundaboutNetwork, cfg: RoundaboutConfig, *, duration_s: float, sumo_seed: int,
    demand_factor: float, what: str,
) -> Path:
    """Simulate one recording; returns the FCD CSV (vehicles and persons)."""
    end_s = cfg.warmup_s + duration_s
    routes = write_routes(workdir / "routes.rou.xml", cfg, end_s=end_s, demand_factor=demand_factor)
    out = workdir / "fcd.csv"
    args = simulation_args(
        net_file=network.net_file, route_file=routes, fcd_file=out, step_length=STEP_LENGTH,
        end_s=end_s, record_from_s=cfg.warmup_s, seed=sumo_seed, attributes=fcd.FCD_ATTRIBUTES,
    )  # fmt: skip
    sumo_tools.run_tool("sumo", args, cwd=workdir, what=what)
    return out


def convert(
    raw: pd.DataFrame, network: RoundaboutNetwork, *, recording: int, warmup_steps: int, num_frames: int
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """FCD rows -> rounD ``tracks`` and ``tracksMeta`` columns."""
    raw = raw[(raw["step"] >= warmup_steps) & (raw["step"] < warmup_steps + num_frames)]
    unknown = set(raw["type"].unique()) - set(AGENT_TYPES)
    if unknown:
        raise SimulationError(f"unexpected agent types in roundabout FCD output: {sorted(unknown)}")
    df = fcd.sort_tracks(raw)
    length = df["type"].map({k: v[0] for k, v in AGENT_TYPES.items()}).to_numpy(dtype=np.float64)
    kin = fcd.kinematics(df, length=length, dt=STEP_LENGTH, smooth_half_width=5)
    df = df.assign(length=length, **kin)
    visible = np.hypot(df["x"].to_numpy(), df["y"].to_numpy()) <= network.visible_radius
    df = fcd.keep_longest_run(df, visible, min_steps=FRAME_RATE)
    df = fcd.sort_tracks(df.drop(columns="track"))  # ids by first appearance in view
    track = df["track"].to_numpy()
    n_tracks = int(track.max()) + 1 if len(track) else 0
    frame = df["step"].to_numpy() - warmup_steps  # rounD frames start at 0
    first_row = np.r_[0, np.flatnonzero(np.diff(track)) + 1] if len(track) else np.zeros(0, dtype=np.int64)
    counts = np.bincount(track, minlength=n_tracks)
    initial = frame[first_row]
    h = df["heading"].to_numpy()
    vx, vy, ax, ay = (df[c].to_numpy() for c in ("vx", "vy", "ax", "ay"))
    cos, sin = np.cos(h), np.sin(h)
    width = df["type"].map({k: v[1] for k, v in AGENT_TYPES.items()}).to_numpy(dtype=np.float64)
    tracks = {
        "recordingId": np.full(len(track), recording),
        "trackId": track,
        "frame": frame,
        "trackLifetime": frame - np.repeat(initial, counts),
        "xCenter": df["x"].to_numpy() + SCENE_CENTRE[0],
        "yCenter": df["y"].to_numpy() + SCENE_CENTRE[1],
        "heading": np.degrees(h) % 360.0,
        "width": width,
        "length": df["length"].to_numpy(),
        "xVelocity": vx,
        "yVelocity": vy,
        "xAcceleration": ax,
        "yAcceleration": ay,
        # Velocity / acceleration in the agent's frame (longitudinal, lateral to the left).
        "lonVelocity": vx * cos + vy * sin,
        "latVelocity": -vx * sin + vy * cos,
        "lonAcceleration": ax * cos + ay * sin,
        "latAcceleration": -ax * sin + ay * cos,
    }
    meta = {
        "recordingId": np.full(n_tracks, recording),
        "trackId": np.arange(n_tracks),
        "initialFrame": initial,
        "finalFrame": initial + counts - 1,
        "numFrames": counts,
        "width": width[first_row],
        "length": df["length"].to_numpy()[first_row],
        "class": df["type"].map({k: v[2] for k, v in AGENT_TYPES.items()}).to_numpy()[first_row],
    }
    return tracks, meta


def recording_meta(recording: int, tracks: dict[str, np.ndarray], meta: dict[str, np.ndarray]) -> dict[str, list[object]]:
    """rounD recordingMeta row (fixed calendar / geo fields: synthetic scene)."""
    frames = tracks["frame"]
    cls = np.asarray(meta["class"])
    vru = int(np.sum(np.isin(cls, ["pedestrian", "bicycle"])))
    return {
        "recordingId": [recording],
        "locationId": [LOCATION_ID],
        "frameRate": [FRAME_RATE],
        "speedLimit": [13.8889],
        "weekday": ["monday"],
        "startTime": [8],
        "duration": [float(frames.max() - frames.min()) / FRAME_RATE if len(frames) else 0.0],
        "numTracks": [len(cls)],
        "numVehicles": [len(cls) - vru],
        "numVRUs": [vru],
        # Synthetic scene: no geo-reference.
        "latLocation": [0.0],
        "lonLocation": [0.0],
        "xUtmOrigin": [0.0],
        "yUtmOrigin": [0.0],
        "orthoPxToMeter": [0.1],
    }


def simulate_recording(
    *, workdir: Path, network: RoundaboutNetwork, cfg: RoundaboutConfig, out_dir: Path, recording: int,
    duration_s: float, rng: np.random.Generator,
) -> Path:
    """Simulate recording ``recording`` and write its three rounD files; returns tracks.csv."""
    name = f"{recording:02d}"
    sumo_seed = int(rng.integers(1, 2**31 - 1))
    demand = float(rng.uniform(0.85, 1.15))
    fcd_file = run_sumo(
        workdir, network, cfg, duration_s=duration_s, sumo_seed=sumo_seed, demand_factor=demand,
        what=f"roundabout recording {name}",
    )  # fmt: skip
    raw = fcd.read_fcd_csv(fcd_file, step_length=STEP_LENGTH)
    warmup_steps = int(round(cfg.warmup_s / STEP_LENGTH))
    num_frames = int(round(duration_s * FRAME_RATE))
    tracks, meta = convert(raw, network, recording=recording, warmup_steps=warmup_steps, num_frames=num_frames)
    if len(meta["trackId"]) == 0:
        raise SimulationError(f"roundabout recording {name}: nobody entered the scene in {duration_s} s")
    columns = (DRONE_TRACKS, DRONE_TRACKS_META, DRONE_RECORDING_META)
    return write_recording(out_dir, name, columns=columns, tracks=tracks, meta=meta,
                           recording_meta=recording_meta(recording, tracks, meta), formats=ROUND_FORMATS)
