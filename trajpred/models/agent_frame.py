"""Each agent's heading frame: the rotation that makes a per-agent model rotation invariant by construction.

An agent's frame has its origin at the agent's last observed position and its
x axis along its last observed heading (HiVT's and QCNet's agent-centric
frame, Zhou et al. 2022 and 2023). A model that reads only quantities in the
reader's own frame (its history, its neighbours' offsets rotated into it) and
rolls its dynamics out there gives predictions that turn with a turned scene,
whatever its weights: no direction has to be learned separately, which
rotation augmentation otherwise asks of the training data.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from trajpred.contract import NODE_FEATURES, NODE_VECTOR_PAIRS
from trajpred.geometry import rotate

HEADING = NODE_FEATURES.index("heading")


@dataclass(frozen=True)
class AgentFrame:
    """Per-agent rotation ``R_a = R(heading_a)`` from agent frame to sample frame, and the frame's origin.

    Attributes:
        origin: [A, 2] the last observed positions (sample frame).
        cos, sin: [A] of the last observed headings.

    Shapes:
        ``R_a`` is applied to the last dimension (2-vectors); states [A, ..., 4]
        are (position, velocity); covariances [A, ..., 4, 4].
    """

    origin: Tensor
    cos: Tensor
    sin: Tensor

    @classmethod
    def from_history(cls, x: Tensor) -> "AgentFrame":
        """The frame of each agent at its last observed step of ``x`` [A, T, 9] (the sample contract)."""
        heading = x[:, -1, HEADING]
        return cls(origin=x[:, -1, :2], cos=torch.cos(heading), sin=torch.sin(heading))

    def _cs(self, v: Tensor, inverse: bool) -> tuple[Tensor, Tensor]:
        shape = (-1,) + (1,) * (v.dim() - 2)  # per agent, broadcast over the dims between A and the vector
        return self.cos.view(shape), (-self.sin if inverse else self.sin).view(shape)

    def vectors_to_agent(self, v: Tensor) -> Tensor:
        """``R_a^T v`` of 2-vectors [A, ..., 2]."""
        return rotate(v, *self._cs(v, inverse=True))

    def vectors_to_sample(self, v: Tensor) -> Tensor:
        """``R_a v`` of 2-vectors [A, ..., 2]."""
        return rotate(v, *self._cs(v, inverse=False))

    def history_to_agent(self, x: Tensor, obs_mask: Tensor) -> Tensor:
        """The history [A, T, 9] in each agent's frame: positions relative to the origin, then every 2-vector
        feature and the heading turned by ``-heading_a``; context features as they are (they locate the
        agent in its scene, whose frame they belong to). Masked steps stay zero."""
        out = x.clone()
        keep = obs_mask[..., None].to(x.dtype)
        for i, (a, b) in enumerate(NODE_VECTOR_PAIRS):
            v = x[..., [a, b]] - (self.origin[:, None] if i == 0 else 0.0)
            out[..., [a, b]] = self.vectors_to_agent(v) * keep
        heading0 = torch.atan2(self.sin, self.cos)
        out[..., HEADING] = torch.remainder(x[..., HEADING] - heading0[:, None] + torch.pi, 2 * torch.pi) - torch.pi
        out[..., HEADING] = out[..., HEADING] * obs_mask.to(x.dtype)
        return out

    def states_to_sample(self, s: Tensor) -> Tensor:
        """Agent-frame states [A, ..., 4] (position relative to the origin, velocity) -> the sample frame."""
        origin = self.origin.view(self.origin.shape[0], *(1,) * (s.dim() - 2), 2)
        return torch.cat([origin + self.vectors_to_sample(s[..., :2]), self.vectors_to_sample(s[..., 2:])], dim=-1)

    def covariances_to_sample(self, P: Tensor) -> Tensor:
        """``T P T^T`` with ``T = diag(R_a, R_a)``: state covariances [A, ..., 4, 4] in the sample frame."""
        shape = (-1,) + (1,) * (P.dim() - 3)
        c, s = self.cos.view(shape), self.sin.view(shape)
        r = torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)  # [A, ..., 2, 2]
        T = P.new_zeros(*r.shape[:-2], 4, 4)
        T[..., :2, :2] = r
        T[..., 2:, 2:] = r
        return T @ P @ T.transpose(-1, -2)

    def repeat(self, k: int) -> "AgentFrame":
        """The frame of ``k`` mode-major copies of the agents (row ``k A + a``)."""
        return AgentFrame(origin=self.origin.repeat(k, 1), cos=self.cos.repeat(k), sin=self.sin.repeat(k))

    def rotation(self) -> Tensor:
        """``(cos, sin)`` [A, 2], what the control decoder reads."""
        return torch.stack([self.cos, self.sin], dim=-1)
