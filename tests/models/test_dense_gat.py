"""Dense-block GATv2 equals PyG's GATv2Conv on complete graphs; the proposed model's two paths agree."""
from __future__ import annotations

import torch
from torch_geometric.nn import GATv2Conv

from trajpred.data.synthetic import highway_batch
from trajpred.bench.model import _loss, build_model, compose_model_config
from trajpred.models.dense_gat import DenseBlocks, gatv2_dense


def complete_graph_edges(ptr: torch.Tensor) -> torch.Tensor:
    edges = []
    for lo, hi in zip(ptr[:-1].tolist(), ptr[1:].tolist()):
        idx = torch.arange(lo, hi)
        src, dst = torch.meshgrid(idx, idx, indexing="ij")
        keep = src != dst
        edges.append(torch.stack([src[keep], dst[keep]]))
    return torch.cat(edges, dim=1)


def test_dense_gatv2_equals_the_pyg_layer_forward_and_backward():
    torch.manual_seed(0)
    ptr = torch.tensor([0, 3, 4, 9])  # samples of 3, 1 and 5 nodes: padding and a lone node
    conv = GATv2Conv(6, 4, heads=3, edge_dim=2, add_self_loops=False, residual=True).double()
    x = torch.randn(9, 6, dtype=torch.float64, requires_grad=True)
    pos = torch.randn(9, 2, dtype=torch.float64)
    ei = torch.cat([complete_graph_edges(ptr), torch.arange(9).expand(2, 9)], dim=1)  # + self loops
    ref = conv(x, ei, pos[ei[0]] - pos[ei[1]])
    blocks = DenseBlocks.from_ptr(ptr)
    assert blocks.n_max == 5 and blocks.valid.sum() == 9 and blocks.complete_edges() == 6 + 0 + 20
    dense_pos = blocks.to_dense(pos)
    edge = dense_pos.unsqueeze(1) - dense_pos.unsqueeze(2)  # [S, target i, source j]
    out = blocks.to_nodes(gatv2_dense(conv, blocks.to_dense(x), edge, blocks))
    torch.testing.assert_close(out, ref, atol=1e-12, rtol=1e-12)
    g = torch.randn_like(ref)
    grads_ref = torch.autograd.grad(ref, [x, *conv.parameters()], g)
    grads = torch.autograd.grad(out, [x, *conv.parameters()], g)
    for a, b in zip(grads, grads_ref):
        torch.testing.assert_close(a, b, atol=1e-12, rtol=1e-12)


def test_blocks_are_used_only_for_complete_graphs_with_little_padding():
    even = DenseBlocks.from_ptr(torch.tensor([0, 11, 22]))
    assert even.pays_off(2 * 110) and not even.pays_off(2 * 110 - 1)  # an edge missing: not complete
    lopsided = DenseBlocks.from_ptr(torch.tensor([0, 40, 41, 42, 43, 44, 45, 46, 47]))  # 40 + seven lone agents
    assert not lopsided.pays_off(lopsided.complete_edges())  # 8 x 40 x 40 pairs for 1607 real ones


def test_proposed_model_dense_and_edge_list_decoders_agree():
    cfg = compose_model_config(data="sim_highway", model="proposed")
    torch.manual_seed(0)
    net = build_model(cfg).double()
    batch = highway_batch(samples=6, nodes=11, obs_len=10, pred_len=25, dt=0.2, seed=1)
    for key in ("x", "y", "static", "edge_attr"):
        batch[key] = batch[key].double()
    results = []
    for dense in (True, False):
        net.decoder.dense_attention = dense
        pred = net(batch)
        loss = _loss(net, pred, batch)
        results.append((pred, torch.autograd.grad(loss, [p for p in net.parameters()], allow_unused=True)))
    (p1, g1), (p2, g2) = results
    torch.testing.assert_close(p1.mean, p2.mean, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(p1.cov, p2.cov, atol=1e-10, rtol=1e-10)
    for a, b in zip(g1, g2):
        if a is not None:
            torch.testing.assert_close(a, b, atol=1e-9, rtol=1e-9)
