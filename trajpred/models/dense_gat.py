"""GATv2 attention on dense per-sample blocks: the same function as PyG's ``GATv2Conv`` on complete graphs.

Every sample of the contract holds at most ``max_neighbours + 1`` agents, and
on the last observed step all of them are present, so its graph is complete.
There, attention over padded ``[samples, n, n]`` blocks replaces the edge
list's gathers and scatters by batched dense ops. :class:`DenseBlocks` maps
nodes to blocks; :func:`gatv2_dense` evaluates a ``GATv2Conv``'s own modules
(``lin_l``, ``lin_r``, ``lin_edge``, ``att``, ``res``, ``bias``) on them.
The PyG layer stays the reference (tested equal) and the path for graphs
that are not complete or would pad too much.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor
from torch_geometric.nn import GATv2Conv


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

    def to_dense(self, x: Tensor) -> Tensor:
        """[A, ...] -> [S, n_max, ...], zeros in the padding."""
        out = x.new_zeros(self.valid.shape[0], self.n_max, *x.shape[1:])
        out[self.graph, self.slot] = x
        return out

    def to_nodes(self, x: Tensor) -> Tensor:
        """[S, n_max, ...] -> [A, ...]."""
        return x[self.graph, self.slot]


def gatv2_dense(conv: GATv2Conv, x: Tensor, edge_attr: Tensor | None, blocks: DenseBlocks, *,
                edge_embedding: Tensor | None = None) -> Tensor:
    """``conv(x, complete graph with self loops, edge_attr)`` evaluated on dense blocks.

    Args:
        conv: a ``GATv2Conv`` with ``concat=True``, ``share_weights=False``.
        x: [S, n, F] node features (zeros in the padding).
        edge_attr: [S, n (target i), n (source j), D] edge features, self loops on the diagonal.
        blocks: the layout (its ``valid`` masks the padding).
        edge_embedding: ``conv.lin_edge(edge_attr)`` [S, n, n, heads * out_channels], for a caller
            that computes it more cheaply (then ``edge_attr`` is None).

    Returns:
        [S, n, heads * out_channels], as the PyG layer gives for each real node.
    """
    s, n, _ = x.shape
    h, c = conv.heads, conv.out_channels
    xl = conv.lin_l(x).view(s, n, h, c)
    xr = conv.lin_r(x).view(s, n, h, c)
    if (edge_attr is None) == (edge_embedding is None):
        raise ValueError("gatv2_dense needs exactly one of edge_attr and edge_embedding")
    edge = conv.lin_edge(edge_attr) if edge_embedding is None else edge_embedding
    z = xr.unsqueeze(2) + xl.unsqueeze(1) + edge.view(s, n, n, h, c)
    logits = (F.leaky_relu(z, conv.negative_slope) * conv.att.view(1, 1, 1, h, c)).sum(-1)  # [S, i, j, H]
    pair = blocks.valid.unsqueeze(2) & blocks.valid.unsqueeze(1)
    logits = logits.masked_fill(~pair.unsqueeze(-1), float("-inf"))
    alpha = torch.softmax(logits, dim=2).nan_to_num(0.0)  # a padding row has no pair: all -inf
    alpha = F.dropout(alpha, p=conv.dropout, training=conv.training)
    out = torch.einsum("sijh,sjhc->sihc", alpha, xl).reshape(s, n, h * c)
    if conv.res is not None:
        out = out + conv.res(x)
    if conv.bias is not None:
        out = out + conv.bias
    return out
