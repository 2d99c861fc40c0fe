"""GATv2 attention on dense per-sample blocks: the same function as PyG's ``GATv2Conv`` on complete graphs.

Every sample of the contract holds at most ``max_neighbours + 1`` agents, and
on the last observed step all of them are present, so its graph is complete.
There, attention over padded ``[samples, n, n]`` blocks replaces the edge
list's gathers and scatters by batched dense ops. :class:`DenseBlocks` maps
nodes to blocks; :func:`gatv2_dense` evaluates a ``GATv2Conv``'s own modules
(``lin_l``, ``lin_r``, ``lin_edge``, ``att``, ``res``, ``bias``) on them.
With a rank-one edge term (the graph decoder's), the logits of all pairs are
one fused CPU kernel (:func:`pair_logits`). The PyG layer stays the reference
(tested equal) and the path for graphs that are not complete or would pad too
much.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor
from torch_geometric.nn import GATv2Conv

from trajpred.models import cpu_kernels


#: The padded pairs per real pair up to which the graph encoder's per-step blocks beat the edge list: with
#: the fused pair logits, a ZARA1 test batch with 3.2 padded pairs per real one took 9.8 ms forward +
#: backward dense against 13.0 ms on the edge list (1 thread), a UNIV batch (1.9) 0.25 s against 2.2 s.
STEP_PADDING = 4


@dataclass(frozen=True)
class DenseBlocks:
    """Where each node sits in the padded ``[samples, n_max]`` layout.

    Attributes:
        graph, slot: [A] sample index and position within its sample.
        valid: [S, n_max] bool, a real node.
        n_max: the largest sample.
    """

    graph: Tensor
    slot: Tensor
    valid: Tensor
    n_max: int

    @classmethod
    def from_ptr(cls, ptr: Tensor) -> "DenseBlocks":
        """From PyG's ``batch.ptr`` [S + 1] (node offsets of the samples)."""
        sizes = ptr.diff()
        graph = torch.repeat_interleave(torch.arange(len(sizes), device=ptr.device), sizes)
        slot = torch.arange(int(ptr[-1]), device=ptr.device) - ptr[graph]
        n_max = int(sizes.max()) if len(sizes) else 0
        valid = torch.arange(n_max, device=ptr.device)[None, :] < sizes[:, None]
        return cls(graph=graph, slot=slot, valid=valid, n_max=n_max)

    def complete_edges(self) -> int:
        """Edges of complete graphs without self loops on every sample: ``sum n (n - 1)``."""
        sizes = self.valid.sum(1)
        return int((sizes * (sizes - 1)).sum())

    def pays_off(self, n_edges: int) -> bool:
        """Whether ``n_edges`` are the complete graphs and padding at most doubles the pairs computed."""
        pairs = int(self.valid.sum()) + n_edges  # with self loops
        return n_edges == self.complete_edges() and self.valid.numel() * self.n_max <= 2 * pairs

    def steps_pay_off(self, present: Tensor, n_edges: int) -> bool:
        """:meth:`pays_off` for per-step graphs: whether ``n_edges`` are the complete graphs of the agents
        ``present`` [A, T] at each step, and the ``[T, S, n_max, n_max]`` pairs are at most
        :data:`STEP_PADDING` times the real ones."""
        counts = self.to_dense(present.to(torch.long)).sum(1)  # [S, T] agents present per sample and step
        pairs = int(counts.sum()) + n_edges  # with self loops
        complete = int((counts * (counts - 1)).sum()) == n_edges
        return complete and present.shape[1] * self.valid.numel() * self.n_max <= STEP_PADDING * pairs

    def to_dense(self, x: Tensor) -> Tensor:
        """[A, ...] -> [S, n_max, ...], zeros in the padding."""
        out = x.new_zeros(self.valid.shape[0], self.n_max, *x.shape[1:])
        out[self.graph, self.slot] = x
        return out

    def to_nodes(self, x: Tensor) -> Tensor:
        """[S, n_max, ...] -> [A, ...]."""
        return x[self.graph, self.slot]


class _PairLogitsKernel(torch.autograd.Function):
    """:func:`pair_logits` through the fused C kernel; saves its inputs, the backward recomputes the rest."""

    @staticmethod
    def forward(ctx, a: Tensor, b: Tensor, w: Tensor, e: Tensor, att: Tensor, valid: Tensor, heads: int,
                slope: float) -> Tensor:
        ctx.save_for_backward(a, b, w, e, att, valid)
        ctx.heads, ctx.slope = heads, slope
        return cpu_kernels.pair_logits_forward(a, b, w, e, att, valid, heads=heads, slope=slope)

    @staticmethod
    def backward(ctx, g: Tensor):  # type: ignore[override]
        grads = cpu_kernels.pair_logits_backward(*ctx.saved_tensors, g.contiguous(), heads=ctx.heads, slope=ctx.slope)
        return *grads, None, None, None


def pair_logits(a: Tensor, b: Tensor, w: Tensor, e: Tensor, att: Tensor, valid: Tensor, *, heads: int,
                slope: float) -> Tensor:
    r"""GATv2 attention logits of every pair of a dense block with a rank-one edge term.

    .. math::
        l_{s,i,j,h} = \sum_{c \in h} \mathrm{att}_c\, \mathrm{LeakyReLU}(a_{s,i,c} + b_{s,j,c} + w_{s,i,j}\, e_c)

    (Brody et al., 2022, eq. 7, with the target's and the source's parts
    ``a``, ``b`` and an edge embedding ``w_ij e``). On the CPU one fused
    kernel (:mod:`~trajpred.models.cpu_kernels`), else torch ops; the pairs
    with a padding node are for the caller to mask (the kernel gives 0).

    Args:
        a: target part [S, n, K] (K = heads x channels, head-major).
        b: source part [S, n, K].
        w: per-pair weight [S, n (target i), n (source j)].
        e: edge column [K].
        att: attention vector [K].
        valid: [S, n] bool, a real node.
        heads: H.
        slope: LeakyReLU's negative slope.

    Shapes:
        returns [S, n, n, H].
    """
    s, n, k = a.shape
    if cpu_kernels.supports(a, b, w, e, att):
        return _PairLogitsKernel.apply(a.contiguous(), b.contiguous(), w.contiguous(), e.contiguous(),
                                       att.contiguous(), valid.to(a.dtype).contiguous(), heads, float(slope))
    z = a.unsqueeze(2) + b.unsqueeze(1) + w.unsqueeze(-1) * e
    return (F.leaky_relu(z, slope) * att).view(s, n, n, heads, k // heads).sum(-1)


def gatv2_dense(conv: GATv2Conv, x: Tensor, edge_attr: Tensor | None, valid: Tensor, *,
                edge_terms: tuple[Tensor | None, Tensor, Tensor] | None = None) -> Tensor:
    """``conv(x, complete graph with self loops, edge_attr)`` evaluated on dense blocks.

    Args:
        conv: a ``GATv2Conv`` with ``concat=True``, ``share_weights=False``.
        x: [S, n, F] node features (zeros in the padding).
        edge_attr: [S, n (target i), n (source j), D] edge features, self loops on the diagonal.
        valid: [S, n] bool, the nodes that attend and are attended to (a block's
            real nodes, e.g. :class:`DenseBlocks`' ``valid``, or those present at a
            step); every pair of valid nodes is an edge, self loops included. A
            node that is not valid gets ``res(x) + bias``: its output is for the
            caller to mask.
        edge_terms: ``(q, w, e)`` for a caller whose ``conv.lin_edge(edge_attr)`` is
            ``q_j - q_i + w_ij e`` (q [S, n, heads * out_channels] or None for 0, w
            [S, n, n], e [heads * out_channels]; then ``edge_attr`` is None): the logits
            are then :func:`pair_logits` of ``xr - q`` and ``xl + q``, the same function.

    Returns:
        [S, n, heads * out_channels], as the PyG layer gives for each real node.
    """
    s, n, _ = x.shape
    h, c = conv.heads, conv.out_channels
    xl = conv.lin_l(x)
    xr = conv.lin_r(x)
    if (edge_attr is None) == (edge_terms is None):
        raise ValueError("gatv2_dense needs exactly one of edge_attr and edge_terms")
    if edge_terms is not None:
        q, w, e = edge_terms
        a, b = (xr, xl) if q is None else (xr - q, xl + q)
        logits = pair_logits(a, b, w, e, conv.att.reshape(-1), valid, heads=h, slope=conv.negative_slope)
    else:
        z = (xr.view(s, n, 1, h, c) + xl.view(s, 1, n, h, c) + conv.lin_edge(edge_attr).view(s, n, n, h, c))
        logits = (F.leaky_relu(z, conv.negative_slope) * conv.att.view(1, 1, 1, h, c)).sum(-1)  # [S, i, j, H]
    pair = valid.unsqueeze(2) & valid.unsqueeze(1)
    logits = logits.masked_fill(~pair.unsqueeze(-1), float("-inf"))
    alpha = torch.softmax(logits, dim=2).nan_to_num(0.0)  # a padding row has no pair: all -inf
    alpha = F.dropout(alpha, p=conv.dropout, training=conv.training)
    out = torch.einsum("sijh,sjhc->sihc", alpha, xl.view(s, n, h, c)).reshape(s, n, h * c)
    if conv.res is not None:
        out = out + conv.res(x)
    if conv.bias is not None:
        out = out + conv.bias
    return out
