"""Preprocessing protocol settings (MTP-GO's, DESIGN §2) and their validation."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from trajpred.data.readers import SOURCES
from trajpred.data.recording import AGENT_CLASSES
from trajpred.errors import ConfigError

#: Scene centres p0 (metres, recording frame), from MTP-GO. rounD by locationId;
#: inD by recording number, since the published table is per recording range.
ROUND_CENTRES: dict[int, tuple[float, float]] = {0: (80.976, -46.940)}
IND_CENTRES: tuple[tuple[range, tuple[float, float]], ...] = (
    (range(0, 7), (143.255, -57.912)),
    (range(7, 18), (55.721, -32.748)),
    (range(18, 30), (47.412, -28.838)),
    (range(30, 33), (40.080, -25.417)),
)


def known_scene_centre(source: str, location: int, name: str) -> tuple[float, float] | None:
    """MTP-GO's p0 for a rounD location or an inD recording, None when unknown."""
    if source == "round":
        return ROUND_CENTRES.get(location)
    if source == "ind" and name.isdigit():
        for recordings, centre in IND_CENTRES:
            if int(name) in recordings:
                return centre
    return None


#: How windows become samples: MTP-GO's one target + nearest neighbours, or
#: Social GAN's whole scene (every agent present in the whole window).
WINDOW_MODES = ("target", "scene")


@dataclass(frozen=True)
class Protocol:
    """How recordings become samples.

    Args:
        source: raw format, one of :data:`SOURCES`.
        obs_len: observed steps at ``sample_rate`` (highD 10, rounD/inD 15).
        pred_len: predicted steps (25 = 5 s at 5 Hz).
        sample_rate: Hz after downsampling; the native rate must be a multiple.
        max_neighbours: neighbours kept per sample, nearest first, at the last
            observed frame.
        radius: neighbour radius in metres (highD 300, rounD/inD 50).
        same_direction: keep only neighbours driving in the target's highD
            direction.
        target_classes: classes that can be a sample's target.
        stride: window stride in native frames (rounD/inD 50; highD
            lane-changing vehicles 12).
        keep_stride: highD only: stride for lane-keeping vehicles, which MTP-GO
            subsamples heavily (0 = same as ``stride``).
        split_fractions: train/val/test shares of each recording's time.
        split_blocks: each recording's time is cut into this many equal blocks,
            assigned to splits at random (``split_seed``); a window must lie in
            one split's blocks, so no frame is seen by two splits.
        split_seed: seed of that assignment.
        scene_centre: p0 override (x, y) for round/ind/interaction; None looks
            it up with :func:`known_scene_centre`, falling back to the median position of
            the recording.
        windows: ``"target"`` (MTP-GO): one sample per target agent and
            window, with its ``max_neighbours`` nearest neighbours within
            ``radius``. ``"scene"`` (Social GAN): one sample per window, holding
            every agent of ``target_classes`` present in all its steps (the
            nodes in track order; ``max_neighbours`` and ``radius`` unused).
        min_agents: ``"scene"`` windows with fewer agents are dropped (Social
            GAN keeps windows with at least 2).
    """

    source: str
    obs_len: int
    pred_len: int = 25
    sample_rate: float = 5.0
    max_neighbours: int = 10
    radius: float = 50.0
    same_direction: bool = False
    target_classes: tuple[str, ...] = ("car", "truck", "van")
    stride: int = 50
    keep_stride: int = 0
    split_fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)
    split_blocks: int = 10
    split_seed: int = 1234
    scene_centre: tuple[float, float] | None = field(default=None)
    windows: str = "target"
    min_agents: int = 1

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> ConfigError:
            return ConfigError(f"data.{name}={getattr(self, name)!r}: expected {expected}")

        if self.source not in SOURCES:
            raise bad("source", f"one of {', '.join(SOURCES)}")
        if self.windows not in WINDOW_MODES:
            raise bad("windows", f"one of {', '.join(WINDOW_MODES)}")
        for name in ("obs_len", "pred_len", "max_neighbours", "stride", "split_blocks", "min_agents"):
            if int(getattr(self, name)) < 1:
                raise bad(name, "a positive integer")
        if self.keep_stride < 0:
            raise bad("keep_stride", "0 (same as stride) or a positive integer")
        if not self.sample_rate > 0:
            raise bad("sample_rate", "a positive rate in Hz")
        if not self.radius > 0:
            raise bad("radius", "a positive distance in metres")
        unknown = [c for c in self.target_classes if c not in AGENT_CLASSES]
        if unknown or not self.target_classes:
            raise bad("target_classes", f"a non-empty list drawn from {', '.join(AGENT_CLASSES)}")
        fr = self.split_fractions
        if len(fr) != 3 or any(f < 0 for f in fr) or not math.isclose(sum(fr), 1.0, abs_tol=1e-6):
            raise bad("split_fractions", "three non-negative shares (train, val, test) summing to 1")
        if self.split_blocks < 3:
            raise bad("split_blocks", "at least 3 (one block per split)")

    @property
    def window_len(self) -> int:
        return self.obs_len + self.pred_len

    @property
    def dt(self) -> float:
        return 1.0 / self.sample_rate

    def to_dict(self) -> dict:
        d = asdict(self)
        d["target_classes"] = list(self.target_classes)
        d["split_fractions"] = list(self.split_fractions)
        d["scene_centre"] = None if self.scene_centre is None else list(self.scene_centre)
        return d
