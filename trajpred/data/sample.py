"""The sample contract: one prediction scene as a PyG ``Data`` object.

A sample is one target agent plus up to ``max_neighbours`` agents chosen at the
last observed step (MTP-GO protocol, DESIGN §2). Node 0 is always the target.
Every node is present at the last observed step (neighbours are chosen among
the agents present there), so ``x[:, -1]`` is a valid current state for all
nodes.

Fields (N nodes, T_obs observed steps, T_pred future steps, E edges):

==============  ======================  =======================================
field           shape / dtype           meaning
==============  ======================  =======================================
``x``           [N, T_obs, F] float32   node features per observed step, in the
                                        sample frame: x, y, vx, vy, ax, ay,
                                        heading, ctx0, ctx1 (F = 9). Masked
                                        steps hold zeros.
``obs_mask``    [N, T_obs] bool         agent observed at that step
``y``           [N, T_pred, 6] float32  future x, y, vx, vy, ax, ay
``fut_mask``    [N, T_pred] bool        future step exists in the data
``static``      [N, C + 2] float32      class one-hot (``AGENT_CLASSES``),
                                        width, length (m)
``target_mask`` [N] bool                True for the target node only
``edge_index``  [2, E] long             ordered pairs (src, dst) of agents both
                                        present at step ``edge_time``
``edge_time``   [E] long                observed step of each edge
``edge_attr``   [E, 1] float32          distance between the pair (m)
``origin``      [1, 2] float32          sample-frame origin in recording frame
``flip``        [1, 2] float32          per-axis sign (+1/-1) applied after
                                        translation: p_rec = p * flip + origin
``meta``        [1, 3] long             recording index, first observed frame,
                                        target's dense track index
==============  ======================  =======================================

Batching with ``torch_geometric.data.Batch`` concatenates nodes (``x``,
``y``, masks, ``static``) along dim 0, increments ``edge_index`` and stacks
the graph-level ``origin``/``flip``/``meta`` to [B, ·]. ``batch.batch`` maps
nodes to samples.
"""
from __future__ import annotations

import torch
from torch import Tensor
from torch_geometric.data import Data




def presence_edges(pos: Tensor, mask: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """All ordered pairs of agents present at the same step, with distances.

    Args:
        pos: positions ``[N, T, 2]``.
        mask: presence ``[N, T]`` bool.

    Returns:
        ``edge_index [2, E]``, ``edge_time [E]``, ``edge_attr [E, 1]``, ordered
        by step, then source, then destination. Self-pairs are excluded.
    """
    n, t = mask.shape
    both = mask.T.unsqueeze(2) & mask.T.unsqueeze(1)  # [T, N, N]
    both &= ~torch.eye(n, dtype=torch.bool, device=mask.device)
    step, src, dst = both.nonzero(as_tuple=True)
    ps = pos.permute(1, 0, 2)  # [T, N, 2]
    dist = (ps[step, src] - ps[step, dst]).norm(dim=-1, keepdim=True)
    return torch.stack([src, dst]), step, dist.to(torch.float32)


def make_sample(
    *,
    x: Tensor,
    obs_mask: Tensor,
    y: Tensor,
    fut_mask: Tensor,
    static: Tensor,
    origin: Tensor,
    flip: Tensor,
    meta: Tensor,
) -> Data:
    """Assemble one sample (node 0 = target) with its presence edges."""
    edge_index, edge_time, edge_attr = presence_edges(x[..., :2], obs_mask)
    target_mask = torch.zeros(x.shape[0], dtype=torch.bool)
    target_mask[0] = True
    return Data(
        x=x,
        obs_mask=obs_mask,
        y=y,
        fut_mask=fut_mask,
        static=static,
        target_mask=target_mask,
        edge_index=edge_index,
        edge_time=edge_time,
        edge_attr=edge_attr,
        origin=origin.reshape(1, 2),
        flip=flip.reshape(1, 2),
        meta=meta.reshape(1, 3),
        num_nodes=x.shape[0],
    )
