"""Per-step graph attention encoder (paper eq. 9-10).

At every observed step, each present agent attends (GATv2, multi-head) over the
agents present at that step, with the distance edge feature. All steps run in
one ``GATv2Conv`` call on a flattened (step, node) graph: node id
``t * A + n``, edges shifted by ``edge_time * A``. A node absent at step ``t``
has no edges there (the sample's presence edges only join present pairs), so it
sends no message to anyone; ``add_self_loops`` gives it a self loop only, and
its output is zeroed by the mask.

Input scaling: a fixed per-feature scale, not a data normalisation. Reasons:
the encoding of a scene must not depend on the other scenes of its batch
(BatchNorm) or on running statistics that masked zeros would bias and that
differ between train and eval; and positions of all agents must share one
*linear* scale so that differences of features stay relative offsets the
attention can compare (a per-agent or non-linear squash would break that).
Defaults fit both highway (neighbours up to ~±300 m -> ±6) and roundabout
scenes; a dataset config can override ``feature_scale``. Heading (radians)
enters as (cos, sin) so its ±pi wrap is no discontinuity. The two context
features differ in kind between datasets (highD: lane positions in [-1, 1];
rounD/inD: polar (rho [m], theta [rad]) around the scene centre), so they pass
``asinh`` after scaling: ~identity on [-1, 1], logarithmic beyond (rho = 60 m
-> 4.8), one default for both without a per-dataset setting.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import GATv2Conv

from trajpred.errors import ConfigError
from trajpred.models.dense_gat import DenseBlocks, gatv2_dense
from trajpred.models.softplus import inv_softplus

#: Default divisors for the 9 node features x, y, vx, vy, ax, ay, heading,
#: ctx0, ctx1: 50 m, 10 m/s, 3 m/s^2; heading's entry is unused (it is encoded
#: as cos, sin); context 1 (then asinh, see above).
DEFAULT_FEATURE_SCALE: tuple[float, ...] = (50.0, 50.0, 10.0, 10.0, 3.0, 3.0, 1.0, 1.0, 1.0)
#: Index of the heading feature, encoded as (cos, sin).
HEADING_INDEX: int = 6
#: Context features, passed through asinh after scaling.
CONTEXT_INDICES: tuple[int, ...] = (7, 8)


def relative_history(x: Tensor, obs_mask: Tensor) -> Tensor:
    """``x`` with positions taken relative to each agent's last observed position.

    The sample frame's origin is one agent's (or the scene centre's) position,
    so raw positions of other agents are large offsets unrelated to their own
    motion; relative to the agent's current position they describe its track.
    Masked steps stay zero.
    """
    rel = x.clone()
    rel[..., :2] = (x[..., :2] - x[:, -1:, :2]) * obs_mask[..., None].to(x.dtype)
    return rel


class NodeFeatureScaler(nn.Module):
    """Fixed scaling of node and static features, zeroed at masked steps.

    Args:
        in_features: node features per step (9 for the sample contract).
        static_features: static features per agent (class one-hot + width +
            length; the last two are divided by ``size_scale``).
        feature_scale: divisor per node feature; ``None`` -> the defaults
            above (only for ``in_features == 9``).
        heading_index: node feature replaced by its (cos, sin); ``-1`` for
            none; ``None``: 6 for the 9 contract features, else none.
        squash_indices: node features passed through ``asinh`` after scaling;
            ``None``: (7, 8) for the 9 contract features, else none.
        size_scale: divisor of width and length (m).
        read_heading: ``False`` leaves the heading feature out (for data whose
            heading is not measured but derived from the velocity, as ETH/UCY's:
            it then repeats the velocity's direction for movers and, for agents
            that stand, holds the direction they last moved in, the one input
            that gives a standing agent an orientation; see model study s15).

    Shapes:
        x: [A, T, in_features]; obs_mask: [A, T]; static: [A, static_features].
        returns: [A, T, out_features] with ``out_features = in_features +
        (1 if the heading is encoded, -1 if it is left out) + static_features``.
    """

    def __init__(
        self,
        *,
        in_features: int,
        static_features: int = 8,
        feature_scale: Sequence[float] | None = None,
        heading_index: int | None = None,
        squash_indices: Sequence[int] | None = None,
        size_scale: float = 5.0,
        read_heading: bool = True,
    ) -> None:
        super().__init__()
        contract = in_features == len(DEFAULT_FEATURE_SCALE)
        if heading_index is None:
            heading_index = HEADING_INDEX if contract else -1
        if squash_indices is None:
            squash_indices = CONTEXT_INDICES if contract else ()
        if feature_scale is None:
            if in_features != len(DEFAULT_FEATURE_SCALE):
                raise ConfigError(
                    f"encoder: feature_scale must be given for in_features={in_features} "
                    f"(defaults exist only for the {len(DEFAULT_FEATURE_SCALE)} contract features)"
                )
            feature_scale = DEFAULT_FEATURE_SCALE
        scale = torch.as_tensor(list(feature_scale), dtype=torch.float32)
        if scale.numel() != in_features or bool((scale <= 0).any()):
            raise ConfigError(f"encoder: feature_scale needs {in_features} positive entries, got {list(feature_scale)}")
        if not -1 <= heading_index < in_features:
            raise ConfigError(f"encoder: heading_index {heading_index} out of range for {in_features} features")
        squash = torch.zeros(in_features, dtype=torch.bool)
        for i in squash_indices:
            if not 0 <= i < in_features or i == heading_index:
                raise ConfigError(f"encoder: squash index {i} out of range (or the heading) for {in_features} features")
            squash[i] = True
        static_scale = torch.ones(static_features)
        if static_features >= 2:
            static_scale[-2:] = size_scale
        self.register_buffer("scale", scale, persistent=False)
        self.register_buffer("static_scale", static_scale, persistent=False)
        self.register_buffer("squash", squash, persistent=False)
        self.heading_index = None if heading_index < 0 else heading_index
        if not read_heading and self.heading_index is None:
            raise ConfigError(f"encoder: read_heading=false needs a heading feature ({in_features} features have none)")
        self.read_heading = bool(read_heading)
        heading_width = 0 if self.heading_index is None else (1 if self.read_heading else -1)
        self.out_features = in_features + heading_width + static_features

    def forward(self, x: Tensor, obs_mask: Tensor, static: Tensor) -> Tensor:
        f = x / self.scale
        f = torch.where(self.squash, torch.asinh(f), f)
        if self.heading_index is not None:
            h = x[..., self.heading_index]
            heading = [torch.cos(h)[..., None], torch.sin(h)[..., None]] if self.read_heading else []
            f = torch.cat([f[..., : self.heading_index], *heading, f[..., self.heading_index + 1 :]], dim=-1)
        st = (static / self.static_scale).unsqueeze(1).expand(-1, x.shape[1], -1)
        f = torch.cat([f, st], dim=-1)
        # cos(0) = 1 etc.: masked steps must be exactly zero, as the contract's x is.
        return f * obs_mask.unsqueeze(-1).to(f.dtype)


class GraphEncoder(nn.Module):
    r"""GATv2 attention over the agents present at each observed step (eq. 9-10).

    .. math::
        h'_{t,v} = b + W_1 h_{t,v} + \sum_{\tau \in \tilde N_t(v)} \alpha_{t,v\tau} W_2 h_{t,\tau}

    with GATv2 attention ``alpha`` over the inclusive neighbourhood (self loop
    added) and edge feature ``w = exp(-(d / bw)^2)`` of the distance ``d``,
    bandwidth ``bw`` learnable, initially 20 m (MTP-GO). The root term
    ``W_1 h_v`` is GATv2Conv's ``residual``; self loops get ``w = 1``
    (distance 0). Output passes a SiLU and is zeroed at masked steps.

    Args:
        in_features: node features per step.
        static_features: static features per agent (appended to every step).
        out_features: output width (divisible by ``heads``; heads concatenated).
        heads: attention heads.
        feature_scale, size_scale: see :class:`NodeFeatureScaler`.
        edge_bandwidth: initial bandwidth of the distance weight (m).
        dropout: attention dropout.
        relative: translation-invariant inputs: node positions relative to
            the agent's last observed position (:func:`relative_history`), and
            each edge also carries the source's offset from the destination at
            that step, ``(p_src - p_dst) / position scale``, so attention still
            knows where a neighbour is. ``False``: positions in the sample
            frame, edges carry the distance weight only (the paper's eq. 9-10).
        dense_attention: where the caller passes the samples' dense layout and each
            step's graph joins every pair of present agents (the sample contract's
            presence edges), attend on ``[steps x samples, n, n]`` blocks
            (:func:`~trajpred.models.dense_gat.gatv2_dense`, the same function; the
            edge embedding as its rank-one terms, so the fused pair-logits kernel runs);
            ``False``: always the PyG edge list.
        neighbours: attend over the present agents (eq. 9-10); ``False``: over the
            agent itself only (its self loop), so its features are its own track's
            and no neighbour's motion enters them (model study s14, the default).
        read_heading: see :class:`NodeFeatureScaler`.

    Shapes:
        x: [A, T, in_features]; obs_mask: [A, T] bool; static: [A, S];
        edge_index: [2, E] (agent ids, batch-global); edge_time: [E];
        edge_attr: [E, 1] distance (m); blocks: the samples' layout or None.
        returns: [A, T, out_features].
    """

    def __init__(
        self,
        *,
        in_features: int,
        static_features: int = 8,
        out_features: int = 32,
        heads: int = 4,
        feature_scale: Sequence[float] | None = None,
        size_scale: float = 5.0,
        edge_bandwidth: float = 20.0,
        dropout: float = 0.0,
        relative: bool = False,
        dense_attention: bool = True,
        neighbours: bool = True,
        read_heading: bool = True,
    ) -> None:
        super().__init__()
        self.relative = bool(relative)
        self.dense_attention = bool(dense_attention)
        self.neighbours = bool(neighbours)
        if out_features % heads:
            raise ConfigError(f"encoder: hidden={out_features} must be divisible by heads={heads}")
        self.scaler = NodeFeatureScaler(
            in_features=in_features, static_features=static_features, feature_scale=feature_scale, size_scale=size_scale,
            read_heading=read_heading,
        )
        # softplus^-1(bandwidth): the bandwidth stays positive without clamping
        bw = torch.tensor(float(edge_bandwidth))
        self.raw_bandwidth = nn.Parameter(inv_softplus(bw))
        self.conv = GATv2Conv(
            self.scaler.out_features,
            out_features // heads,
            heads=heads,
            concat=True,
            edge_dim=3 if self.relative else 1,
            add_self_loops=True,
            # self loop = distance 0 -> weight exp(0) = 1, offset 0
            fill_value=torch.tensor([1.0, 0.0, 0.0]) if self.relative else 1.0,
            residual=True,  # the root weight W_1 h_v of eq. 10
            dropout=dropout,
        )
        self.out_features = out_features
        if not self.neighbours:
            # One edge per node: the attention (lin_r, att, lin_edge, the bandwidth) never reaches the output.
            # Frozen, not removed, so the layer is built (and seeded) as with neighbours; without gradients it
            # is also no unused parameter for DDP.
            for p in (*self.conv.lin_r.parameters(), self.conv.att, *self.conv.lin_edge.parameters(), self.raw_bandwidth):
                p.requires_grad_(False)

    @property
    def bandwidth(self) -> Tensor:
        """Distance bandwidth ``bw`` (m) of the edge weight ``exp(-(d/bw)^2)``."""
        return F.softplus(self.raw_bandwidth)

    def forward(
        self, *, x: Tensor, obs_mask: Tensor, static: Tensor, edge_index: Tensor, edge_time: Tensor, edge_attr: Tensor,
        blocks: DenseBlocks | None = None,
    ) -> Tensor:
        n_agents, n_steps = obs_mask.shape
        feats = self.scaler(relative_history(x, obs_mask) if self.relative else x, obs_mask, static)  # [A, T, F]
        if not self.neighbours:
            h = self._self_only(feats)
        elif blocks is not None and self.dense_attention and blocks.steps_pay_off(obs_mask, edge_index.shape[1]):
            h = self._dense(x, obs_mask, feats, edge_index, edge_time, edge_attr, blocks)
        else:
            flat = feats.transpose(0, 1).reshape(n_steps * n_agents, -1)  # node id t * A + n
            ei = edge_index + edge_time.unsqueeze(0) * n_agents
            w = self._distance_weight(edge_attr.reshape(-1, 1)).to(flat.dtype)
            if self.relative:
                src, dst = edge_index
                offset = (x[src, edge_time, :2] - x[dst, edge_time, :2]) / self.scaler.scale[:2]
                w = torch.cat([w, offset.to(flat.dtype)], dim=-1)
            h = self.conv(flat, ei, w).reshape(n_steps, n_agents, -1).transpose(0, 1)  # [A, T, out]
        h = F.silu(h)
        return h * obs_mask.unsqueeze(-1).to(h.dtype)

    def _distance_weight(self, d: Tensor) -> Tensor:
        return torch.exp(-((d / self.bandwidth) ** 2))

    def _self_only(self, feats: Tensor) -> Tensor:
        """The layer on self loops alone, [A, T, out] before the SiLU: a softmax over one edge is 1, so each
        node's output is its own message ``lin_l h`` plus the root term and the bias (the PyG layer on the
        self loops gives the same, tested), with the attention dropout's mask and scale on that 1."""
        conv = self.conv
        out = conv.lin_l(feats)
        if self.training and conv.dropout > 0:  # as the layer drops an attention coefficient
            keep = F.dropout(feats.new_ones(*feats.shape[:2], conv.heads, 1), p=conv.dropout)
            out = (out.unflatten(-1, (conv.heads, -1)) * keep).flatten(-2)
        if conv.res is not None:
            out = out + conv.res(feats)
        return out if conv.bias is None else out + conv.bias

    def _dense(self, x: Tensor, obs_mask: Tensor, feats: Tensor, edge_index: Tensor, edge_time: Tensor,
               edge_attr: Tensor, blocks: DenseBlocks) -> Tensor:
        """The attention of every step on ``[T x S, n, n]`` blocks (block ``t * S + s``): [A, T, out] before the SiLU.

        The distances are the edges' own (scattered, not recomputed); the self loops' are 0, as
        ``fill_value`` gives them. The offsets' edge term is a difference of per-node projections.
        """
        n_steps, n_samples, n = obs_mask.shape[1], blocks.valid.shape[0], blocks.n_max

        def per_step(t: Tensor) -> Tensor:  # [A, T, ...] -> [T * S, n, ...]
            d = blocks.to_dense(t)  # [S, n, T, ...]
            return d.movedim(2, 0).reshape(n_steps * n_samples, n, *t.shape[2:])

        src, dst = edge_index
        dist = feats.new_zeros(n_steps * n_samples, n, n)
        dist[edge_time * n_samples + blocks.graph[dst], blocks.slot[dst], blocks.slot[src]] = (
            edge_attr.reshape(-1).to(feats.dtype))
        W = self.conv.lin_edge.weight  # [H C, edge_dim]; no bias
        q = None
        if self.relative:  # lin_edge of (p_j - p_i) / scale = q_j - q_i
            q = per_step((x[..., :2] / self.scaler.scale[:2]).to(feats.dtype)) @ W[:, 1:3].T
        out = gatv2_dense(self.conv, per_step(feats), None, per_step(obs_mask),
                          edge_terms=(q, self._distance_weight(dist), W[:, 0]))  # [T * S, n, out]
        return blocks.to_nodes(out.view(n_steps, n_samples, n, -1).movedim(0, 2))  # [A, T, out]
