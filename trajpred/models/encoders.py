"""Graph + Mamba encoders: observed history -> initial control ``u_0``.

Paper §"Graph mixed Mamba encoder" (eq. 9-13, Fig. 2). Both encoders first
run the per-step :class:`~trajpred.models.graph_encoder.GraphEncoder`, then a
Mamba model over each agent's sequence of graph features, and map the output at
the last observed step (where every agent is present) to ``u_0``.
:class:`GraphGRUEncoder` puts a GRU where the Mamba model is (an ablation, not
the paper's).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from trajpred.models.arguments import require_dropout, require_int_in, require_positive_int
from trajpred.models.dense_gat import DenseBlocks
from trajpred.models.graph_encoder import GraphEncoder, relative_history
from trajpred.models.mamba import MambaStack


class _GraphSequenceEncoder(nn.Module, ABC):
    """Shared parts: graph encoder, output head, forward over the batch fields; subclasses give the sequence model."""

    def __init__(
        self,
        *,
        in_features: int,
        out_features: int,
        hidden: int,
        static_features: int,
        heads: int,
        feature_scale: Sequence[float] | None,
        edge_bandwidth: float,
        dropout: float,
        relative: bool,
        zero_head: bool,
        dense_attention: bool,
        neighbours: bool,
        read_heading: bool,
        history_skip: int,
        feature_dropout: float,
    ) -> None:
        super().__init__()
        require_dropout(group="encoder", feature_dropout=feature_dropout)
        # Up to 1000 steps: a window longer than any observed history only adds zero inputs.
        require_int_in(0, 1000, group="encoder", history_skip=history_skip)
        self.graph = GraphEncoder(
            in_features=in_features,
            static_features=static_features,
            out_features=hidden,
            heads=heads,
            feature_scale=feature_scale,
            edge_bandwidth=edge_bandwidth,
            relative=relative,
            dropout=dropout,
            dense_attention=dense_attention,
            neighbours=neighbours,
            read_heading=read_heading,
        )
        self.head = nn.Linear(hidden, out_features)
        # Identity at 0, not Dropout(0): that would still draw its masks and move the training's random stream.
        self.feature_dropout = nn.Dropout(feature_dropout) if feature_dropout else nn.Identity()
        self.zero_head = bool(zero_head)
        if zero_head:
            # u_0 = 0 at the start: the rollout begins as constant velocity, the
            # model learns corrections (as the learned baselines start from CV).
            nn.init.zeros_(self.head.weight)
            nn.init.zeros_(self.head.bias)
        self.out_features = out_features
        self.history_skip = int(history_skip)
        # The kinematic node features: those before the heading (x, y, vx, vy, ax, ay), all where there is none.
        heading = self.graph.scaler.heading_index
        self.n_kinematic = in_features if heading is None else heading
        self.skip_weight = None
        if self.history_skip:
            # Zeros, not a random init: the encoder starts as without the skip, and the modules built after it
            # draw the same initial weights (the skip's effect is measured against the same start).
            self.skip_weight = nn.Parameter(torch.zeros(out_features, self.history_skip * (self.n_kinematic + 1)))

    @abstractmethod
    def sequence(self, h: Tensor, mask: Tensor) -> Tensor:
        """The sequence model over each agent's graph features. Shapes: h [A, T, hidden]; mask [A, T]; returns [A, T, hidden]."""

    def forward(
        self,
        *,
        x: Tensor,
        obs_mask: Tensor,
        static: Tensor,
        edge_index: Tensor,
        edge_time: Tensor,
        edge_attr: Tensor,
        blocks: DenseBlocks | None = None,
    ) -> Tensor:
        h = self.graph(
            x=x, obs_mask=obs_mask, static=static, edge_index=edge_index, edge_time=edge_time, edge_attr=edge_attr,
            blocks=blocks,
        )
        out = self.sequence(h, obs_mask)
        # The last observed step is present for every agent (sample contract).
        head = self.head(self.feature_dropout(out[:, -1]))
        if self.skip_weight is None:
            return head
        return head + F.linear(self.recent_motion(x, obs_mask), self.skip_weight)

    def recent_motion(self, x: Tensor, obs_mask: Tensor) -> Tensor:
        """The skip's input: the last ``history_skip`` steps' scaled kinematic features and presence.

        Positions are relative to the agent's last observed one (translation invariant whatever
        ``relative``), each feature divided by the graph encoder's scale; a masked step, and a step
        before the observed window where ``history_skip`` exceeds it, is all zeros, presence included.

        Shapes:
            x: [A, T, in_features]; obs_mask: [A, T]. returns: [A, history_skip * (n_kinematic + 1)].
        """
        k, n = self.history_skip, self.n_kinematic
        present = obs_mask.to(x.dtype).unsqueeze(-1)
        kin = relative_history(x, obs_mask)[..., :n] / self.graph.scaler.scale[:n] * present
        recent = torch.cat([kin, present], dim=-1)[:, -k:]
        return F.pad(recent, (0, 0, k - recent.shape[1], 0)).flatten(1)  # zero steps in front of a short history


class SingleMambaEncoder(_GraphSequenceEncoder):
    """Graph encoder -> Mamba stack -> last step -> linear -> ``u_0`` (paper: "single Mamba").

    Args:
        in_features: node features per observed step (9).
        out_features: control dimension ``d_u``.
        hidden: width of the graph features and of the Mamba model.
        static_features: static features per agent (8).
        n_layers: Mamba blocks in the stack (pre-norm residual).
        heads: GATv2 heads (``hidden`` must be divisible by it).
        d_state, d_conv, expand: Mamba sizes (paper: 10, 4, 4).
        dt_rank: rank of Mamba's Δ projection (``None``: ``ceil(hidden/16)``).
        feature_scale: per-feature input divisors (see ``graph_encoder``).
        edge_bandwidth: initial distance bandwidth of the edge weight (m).
        dropout: attention dropout of the graph encoder.
        dense_attention: the graph encoder attends on dense per-step blocks where
            the caller passes them and the graphs are complete (the same function;
            see :class:`~trajpred.models.graph_encoder.GraphEncoder`).
        neighbours: the graph encoder attends over the present agents; ``False``:
            over the agent itself only (model study s14).
        read_heading: ``False``: the heading feature is left out of the inputs
            (see :class:`~trajpred.models.graph_encoder.NodeFeatureScaler`).
        relative: translation-invariant graph-encoder inputs (see
            :class:`~trajpred.models.graph_encoder.GraphEncoder`).
        zero_head: initialise the output head to zero, so ``u_0 = 0`` and the
            untrained model predicts constant velocity (``False``: PyTorch's
            default init, random controls at the start).
        history_skip: a linear map, zero at init, from the last ``history_skip``
            observed steps' kinematic features (positions relative to the last
            one, velocities, accelerations, each scaled, and presence) straight to
            the output, beside the sequence model (not in the paper; 0: none, the
            paper). It gives the control a path to the present motion that does not
            pass the sequence model's LayerNorms (model study s32).
        feature_dropout: dropout on the sequence model's last-step features before
            the output head, in training only (not in the paper; 0: none, the
            paper). The skip is not dropped, so the control leans on the linear
            path where the sequence model's features do not carry (model study s34;
            Trajectron++ drops its LSTM encodings at 0.25).

    Shapes:
        x: [A, T, in_features]; obs_mask: [A, T]; static: [A, static_features];
        edge_index: [2, E]; edge_time: [E]; edge_attr: [E, 1]; blocks: the
        samples' :class:`~trajpred.models.dense_gat.DenseBlocks` or None.
        returns: u_0 [A, out_features].
    """

    def __init__(
        self,
        *,
        in_features: int,
        out_features: int,
        hidden: int = 32,
        static_features: int = 8,
        n_layers: int = 2,
        heads: int = 4,
        d_state: int = 10,
        d_conv: int = 4,
        expand: int = 4,
        dt_rank: int | None = None,
        feature_scale: Sequence[float] | None = None,
        edge_bandwidth: float = 20.0,
        relative: bool = False,
        zero_head: bool = False,
        dropout: float = 0.0,
        dense_attention: bool = True,
        neighbours: bool = True,
        read_heading: bool = True,
        history_skip: int = 0,
        feature_dropout: float = 0.0,
    ) -> None:
        require_positive_int(group="encoder", hidden=hidden, n_layers=n_layers, heads=heads, d_state=d_state,
                             d_conv=d_conv, expand=expand)
        super().__init__(
            in_features=in_features,
            out_features=out_features,
            hidden=hidden,
            static_features=static_features,
            heads=heads,
            feature_scale=feature_scale,
            edge_bandwidth=edge_bandwidth,
            relative=relative,
            zero_head=zero_head,
            dropout=dropout,
            dense_attention=dense_attention,
            neighbours=neighbours,
            read_heading=read_heading,
            history_skip=history_skip,
            feature_dropout=feature_dropout,
        )
        self.mamba = MambaStack(
            d_model=hidden, n_layers=n_layers, d_state=d_state, d_conv=d_conv, expand=expand, dt_rank=dt_rank
        )

    def sequence(self, h: Tensor, mask: Tensor) -> Tensor:
        """Mamba over the graph-feature sequences. Shapes: h [A, T, hidden]; mask [A, T]."""
        return self.mamba(h, mask)


class MixedMambaEncoder(_GraphSequenceEncoder):
    r"""Mixed Mamba encoder (paper Fig. 2).

    With graph features ``h`` [A, T, hidden]:

    .. math::
        f = M_{fwd}(h), \quad r = \mathrm{flip}(M_{rev}(\mathrm{flip}(h))), \quad
        o = M_{out}(f + r \odot h), \quad u_0 = W\, o_{T-1} + b

    ``flip`` reverses time (mask flipped alongside), so ``r_t`` summarises the
    steps ``t..T-1`` (anti-causal) while ``f_t`` summarises ``0..t``; the
    reversed branch *multiplies* the input features, the sum of both branches is
    refined by the final block.

    Args:
        in_features, out_features, hidden, static_features, heads, d_state,
        d_conv, expand, dt_rank, feature_scale, edge_bandwidth, dropout, relative,
        zero_head, dense_attention, neighbours, read_heading, history_skip,
        feature_dropout: as in :class:`SingleMambaEncoder`.
        n_layers: Mamba blocks in *each* of the three stacks.

    Shapes:
        as :class:`SingleMambaEncoder`.
    """

    def __init__(
        self,
        *,
        in_features: int,
        out_features: int,
        hidden: int = 32,
        static_features: int = 8,
        n_layers: int = 1,
        heads: int = 4,
        d_state: int = 10,
        d_conv: int = 4,
        expand: int = 4,
        dt_rank: int | None = None,
        feature_scale: Sequence[float] | None = None,
        edge_bandwidth: float = 20.0,
        relative: bool = False,
        zero_head: bool = False,
        dropout: float = 0.0,
        dense_attention: bool = True,
        neighbours: bool = True,
        read_heading: bool = True,
        history_skip: int = 0,
        feature_dropout: float = 0.0,
    ) -> None:
        require_positive_int(group="encoder", hidden=hidden, n_layers=n_layers, heads=heads, d_state=d_state,
                             d_conv=d_conv, expand=expand)
        super().__init__(
            in_features=in_features,
            out_features=out_features,
            hidden=hidden,
            static_features=static_features,
            heads=heads,
            feature_scale=feature_scale,
            edge_bandwidth=edge_bandwidth,
            relative=relative,
            zero_head=zero_head,
            dropout=dropout,
            dense_attention=dense_attention,
            neighbours=neighbours,
            read_heading=read_heading,
            history_skip=history_skip,
            feature_dropout=feature_dropout,
        )
        kw = dict(d_model=hidden, n_layers=n_layers, d_state=d_state, d_conv=d_conv, expand=expand, dt_rank=dt_rank)
        self.forward_branch = MambaStack(**kw)
        self.reverse_branch = MambaStack(**kw)
        self.final = MambaStack(**kw)

    def reversed_sequence(self, h: Tensor, mask: Tensor) -> Tensor:
        """The reversed branch, flipped back to forward time: ``r`` above. Shapes: [A, T, hidden]."""
        return self.reverse_branch(h.flip(1), mask.flip(1)).flip(1)

    def sequence(self, h: Tensor, mask: Tensor) -> Tensor:
        f = self.forward_branch(h, mask)
        r = self.reversed_sequence(h, mask)
        return self.final(f + r * h, mask)


class GraphGRUEncoder(_GraphSequenceEncoder):
    r"""Graph encoder -> GRU -> last step -> linear -> ``u_0``: the paper's encoder with its Mamba model replaced.

    Not in the paper: an ablation of the sequence model. The recurrent encoders of
    Seq2Seq and GNN-RNN read the same history, so the swap tells whether the
    Mamba model is what separates the proposed model from them. As in
    :mod:`~trajpred.models.mamba`, a masked step takes zero time: each layer's
    state is carried through it unchanged,

    .. math::
        h^{(l)}_t = m_t\, \mathrm{GRU}^{(l)}(h^{(l-1)}_t, h^{(l)}_{t-1}) + (1 - m_t)\, h^{(l)}_{t-1},
        \quad h^{(l)}_{-1} = 0,

    so an agent entering late starts from the zero state at its first observed step.

    Args:
        in_features, out_features, hidden, static_features, heads,
        feature_scale, edge_bandwidth, dropout, relative, zero_head,
        dense_attention, neighbours, read_heading, history_skip, feature_dropout: as in
        :class:`SingleMambaEncoder`.
        n_layers: stacked GRU cells (each ``hidden`` wide).

    Shapes:
        as :class:`SingleMambaEncoder`.
    """

    def __init__(
        self,
        *,
        in_features: int,
        out_features: int,
        hidden: int = 32,
        static_features: int = 8,
        n_layers: int = 1,
        heads: int = 4,
        feature_scale: Sequence[float] | None = None,
        edge_bandwidth: float = 20.0,
        relative: bool = False,
        zero_head: bool = False,
        dropout: float = 0.0,
        dense_attention: bool = True,
        neighbours: bool = True,
        read_heading: bool = True,
        history_skip: int = 0,
        feature_dropout: float = 0.0,
    ) -> None:
        require_positive_int(group="encoder", hidden=hidden, n_layers=n_layers, heads=heads)
        super().__init__(
            in_features=in_features,
            out_features=out_features,
            hidden=hidden,
            static_features=static_features,
            heads=heads,
            feature_scale=feature_scale,
            edge_bandwidth=edge_bandwidth,
            relative=relative,
            zero_head=zero_head,
            dropout=dropout,
            dense_attention=dense_attention,
            neighbours=neighbours,
            read_heading=read_heading,
            history_skip=history_skip,
            feature_dropout=feature_dropout,
        )
        self.cells = nn.ModuleList(nn.GRUCell(hidden, hidden) for _ in range(n_layers))

    def sequence(self, h: Tensor, mask: Tensor) -> Tensor:
        """The top layer's state at every step (0 before the first observed one). Shapes: [A, T, hidden]."""
        state = [h.new_zeros(h.shape[0], h.shape[2]) for _ in self.cells]
        keep = mask.unsqueeze(-1).to(h.dtype)
        out = []
        for t in range(h.shape[1]):
            inp = h[:, t]
            for layer, cell in enumerate(self.cells):
                state[layer] = keep[:, t] * cell(inp, state[layer]) + (1 - keep[:, t]) * state[layer]
                inp = state[layer]
            out.append(inp)
        return torch.stack(out, dim=1)
