"""Training-time augmentation of samples (PyG transforms).

Pedestrian benchmarks hold out whole scenes whose walking directions differ
from the training scenes' (ETH/UCY's HOTEL runs mostly along y, the others
along x); a model that saw few directions then extrapolates badly. Rotating
every training scene by a random angle is the usual cure (Trajectron++'s
``augment``); it never touches the validation or test splits.
"""
from __future__ import annotations

import math

import torch
from torch_geometric.data import Data
from torch_geometric.transforms import BaseTransform

from trajpred.contract import FUTURE_FEATURES, NODE_FEATURES
from trajpred.errors import ConfigError

#: Sources whose sample frame has no fixed direction: no lanes in the context
#: features (highD's lane features and its driving-direction frame would turn
#: into nonsense), and an origin the context is measured from.
ROTATABLE_SOURCES: tuple[str, ...] = ("eth_ucy", "round", "ind", "interaction")
#: Sources whose ``ctx1`` is the polar angle around the scene centre, which turns
#: with the frame. ETH/UCY has no context (both features 0): turning its 0 would
#: write the augmentation's angle into every training sample and hand it to every
#: model, which at test time reads 0, the unrotated training scenes' orientation.
POLAR_CONTEXT_SOURCES: tuple[str, ...] = ("round", "ind", "interaction")

# (x, y) pairs that rotate as vectors, in node features and in the future.
_NODE_VECTORS = tuple((NODE_FEATURES.index(a), NODE_FEATURES.index(b)) for a, b in (("x", "y"), ("vx", "vy"), ("ax", "ay")))
_FUTURE_VECTORS = tuple((FUTURE_FEATURES.index(a), FUTURE_FEATURES.index(b)) for a, b in (("x", "y"), ("vx", "vy"), ("ax", "ay")))
_HEADING = NODE_FEATURES.index("heading")
_POLAR_ANGLE = NODE_FEATURES.index("ctx1")


def _rotate_pairs(t: torch.Tensor, pairs, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    out = t.clone()
    for i, j in pairs:
        a, b = t[..., i], t[..., j]
        out[..., i] = cos * a - sin * b
        out[..., j] = sin * a + cos * b
    return out


def rotate_sample(data: Data, angle: float, *, polar_context: bool) -> Data:
    """A copy of ``data`` rotated by ``angle`` (rad, counter-clockwise) about its frame origin.

    Positions, velocities and accelerations (observed and future) turn as
    vectors, the heading gains ``angle`` (wrapped to (-pi, pi]), and so does
    ``ctx1`` where ``polar_context`` (it is the polar angle around the scene
    centre, :data:`POLAR_CONTEXT_SOURCES`); distances (``edge_attr``), masks,
    static features and the other context are unchanged. Masked steps stay
    zero. ``origin``/``flip`` keep describing the unrotated frame: rotated
    samples are for training and are never exported.
    """
    out = data.clone()
    cos = torch.tensor(math.cos(angle), dtype=data.x.dtype)
    sin = torch.tensor(math.sin(angle), dtype=data.x.dtype)
    x = _rotate_pairs(data.x, _NODE_VECTORS, cos, sin)
    for k in (_HEADING, _POLAR_ANGLE) if polar_context else (_HEADING,):
        turned = data.x[..., k] + angle
        x[..., k] = torch.atan2(torch.sin(turned), torch.cos(turned))
    out.x = x * data.obs_mask[..., None].to(x.dtype)
    y = _rotate_pairs(data.y, _FUTURE_VECTORS, cos, sin)
    out.y = y * data.fut_mask[..., None].to(y.dtype)
    return out


class RandomRotation(BaseTransform):
    """Rotate each sample about its frame origin by an angle drawn uniformly from [-pi, pi).

    Draws from torch's global generator, so ``seed_everything`` makes a run
    repeatable.

    Args:
        source: the dataset's raw format; must be one of :data:`ROTATABLE_SOURCES`.
    """

    def __init__(self, *, source: str) -> None:
        if source not in ROTATABLE_SOURCES:
            raise ConfigError(
                f"data.augment_rotation=true with source {source!r}: rotation needs a frame without "
                f"lanes; expected one of {', '.join(ROTATABLE_SOURCES)}"
            )
        self.source = source
        self.polar_context = source in POLAR_CONTEXT_SOURCES

    def forward(self, data: Data) -> Data:
        angle = (torch.rand(()).item() * 2.0 - 1.0) * math.pi
        return rotate_sample(data, angle, polar_context=self.polar_context)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(source={self.source!r})"
