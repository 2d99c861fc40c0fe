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

from trajpred.contract import FUTURE_VECTOR_PAIRS, NODE_FEATURES, NODE_VECTOR_PAIRS
from trajpred.data.preprocess import POLAR_CONTEXT_SOURCES
from trajpred.errors import ConfigError
from trajpred.geometry import rotate_pairs

#: Sources whose sample frame has no fixed direction: no lanes in the context
#: features (highD's lane features and its driving-direction frame would turn
#: into nonsense), and an origin the context is measured from.
ROTATABLE_SOURCES: tuple[str, ...] = ("eth_ucy", "round", "ind", "interaction")

_HEADING = NODE_FEATURES.index("heading")
_CTX1 = NODE_FEATURES.index("ctx1")


def rotate_sample(data: Data, angle: float, *, turn_ctx1: bool) -> Data:
    """A copy of ``data`` rotated by ``angle`` (rad, counter-clockwise) about its frame origin.

    Positions, velocities and accelerations (observed and future) turn as
    vectors, the heading gains ``angle`` (wrapped to (-pi, pi]), and so does
    ``ctx1`` where ``turn_ctx1`` (it is the polar angle around the scene
    centre, :data:`~trajpred.data.preprocess.POLAR_CONTEXT_SOURCES`, or the
    rotation angle itself, see :class:`RandomRotation`; ETH/UCY's is 0 and
    stays 0 otherwise); distances (``edge_attr``), masks,
    static features and the other context are unchanged. Masked steps stay
    zero. ``origin``/``flip`` keep describing the unrotated frame: rotated
    samples are for training and are never exported.
    """
    out = data.clone()
    cos = torch.tensor(math.cos(angle), dtype=data.x.dtype)
    sin = torch.tensor(math.sin(angle), dtype=data.x.dtype)
    x = rotate_pairs(data.x, NODE_VECTOR_PAIRS, cos, sin)
    for k in (_HEADING, _CTX1) if turn_ctx1 else (_HEADING,):
        turned = data.x[..., k] + angle
        x[..., k] = torch.atan2(torch.sin(turned), torch.cos(turned))
    out.x = x * data.obs_mask[..., None].to(x.dtype)
    y = rotate_pairs(data.y, FUTURE_VECTOR_PAIRS, cos, sin)
    out.y = y * data.fut_mask[..., None].to(y.dtype)
    return out


class RandomRotation(BaseTransform):
    """Rotate each sample about its frame origin by an angle drawn uniformly from [-pi, pi).

    Draws from torch's global generator, so ``seed_everything`` makes a run
    repeatable.

    Args:
        source: the dataset's raw format; must be one of :data:`ROTATABLE_SOURCES`.
        angle_input: (sources without context only, ETH/UCY) write the drawn
            angle into ``ctx1``, which is 0 in the unrotated validation and test
            samples: a model can then tell a rotated training sample's
            orientation in the recording's own frame, as a model trained without
            rotation can, and still sees every direction. ``False``: the models
            see nothing of the rotation (invariance must be learnt). Every
            ETH/UCY result here before 20 Dec 2026 trained as ``True`` (the
            rotation turned the zero context as a polar angle).
    """

    def __init__(self, *, source: str, angle_input: bool = False) -> None:
        if source not in ROTATABLE_SOURCES:
            raise ConfigError(
                f"data.augment_rotation=true with source {source!r}: rotation needs a frame without "
                f"lanes; expected one of {', '.join(ROTATABLE_SOURCES)}"
            )
        if angle_input and source in POLAR_CONTEXT_SOURCES:
            raise ConfigError(
                f"data.rotation_angle_input=true with source {source!r}: its ctx1 holds the polar angle around "
                f"the scene centre; the rotation angle can be an input only for sources without context "
                f"({', '.join(s for s in ROTATABLE_SOURCES if s not in POLAR_CONTEXT_SOURCES)})"
            )
        self.source = source
        self.angle_input = bool(angle_input)
        self.turn_ctx1 = source in POLAR_CONTEXT_SOURCES or self.angle_input

    def forward(self, data: Data) -> Data:
        angle = (torch.rand(()).item() * 2.0 - 1.0) * math.pi
        return rotate_sample(data, angle, turn_ctx1=self.turn_ctx1)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(source={self.source!r}, angle_input={self.angle_input})"
