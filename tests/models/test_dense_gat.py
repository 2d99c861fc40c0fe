"""Dense-block GATv2 equals PyG's GATv2Conv on complete graphs; the proposed model's two paths agree."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch_geometric.nn import GATv2Conv

from trajpred.data.synthetic import highway_batch
from trajpred.bench.model import _loss, build_model, compose_model_config
from trajpred.models import cpu_kernels
from trajpred.models.dense_gat import DenseBlocks, gatv2_dense, pair_logits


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
    out = blocks.to_nodes(gatv2_dense(conv, blocks.to_dense(x), edge, blocks.valid))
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


@pytest.fixture(params=["kernel", "torch"])
def impl(request, monkeypatch):
    """Run a test on the fused pair-logits kernel (where it builds) and on the torch ops it replaces."""
    if request.param == "torch":
        monkeypatch.setattr(cpu_kernels, "supports", lambda *tensors: False)
    elif cpu_kernels.kernel() is None:
        pytest.skip("the CPU kernels do not build here")
    return request.param


def _naive_pair_logits(a, b, w, e, att, valid, heads, slope):
    """Pair by pair, channel by channel, in float64; NaN where a padding node is (the caller masks those)."""
    a, b, w, e, att = (t.detach().double().numpy() for t in (a, b, w, e, att))
    S, n, K = a.shape
    C = K // heads
    out = np.full((S, n, n, heads), np.nan)
    for s in range(S):
        for i in range(n):
            for j in range(n):
                if not (valid[s, i] and valid[s, j]):
                    continue
                for h in range(heads):
                    total = 0.0
                    for c in range(h * C, (h + 1) * C):
                        v = a[s, i, c] + b[s, j, c] + w[s, i, j] * e[c]
                        total += att[c] * (v if v > 0 else slope * v)
                    out[s, i, j, h] = total
    return torch.from_numpy(out)


def test_pair_logits_equal_the_naive_sum(impl):
    g = torch.Generator().manual_seed(0)
    S, n, heads, C = 3, 4, 2, 3
    a, b = (torch.randn(S, n, heads * C, generator=g, dtype=torch.float64) for _ in range(2))
    w = torch.rand(S, n, n, generator=g, dtype=torch.float64)
    e, att = (torch.randn(heads * C, generator=g, dtype=torch.float64) for _ in range(2))
    valid = torch.tensor([[1, 1, 1, 1], [1, 1, 0, 0], [1, 0, 0, 0]], dtype=torch.bool)  # padding, a lone node
    args = [t.requires_grad_() for t in (a, b, w, e, att)]
    out = pair_logits(*args, valid, heads=heads, slope=0.2)
    ref = _naive_pair_logits(*args, valid, heads, 0.2)
    pair = (valid.unsqueeze(2) & valid.unsqueeze(1)).unsqueeze(-1).expand_as(ref)
    torch.testing.assert_close(out[pair], ref[pair], rtol=1e-12, atol=1e-12)
    # gradients through the valid pairs only (as gatv2_dense masks the rest): numerically
    weights = torch.randn(S, n, n, heads, generator=g, dtype=torch.float64) * pair
    assert torch.autograd.gradcheck(lambda *t: (pair_logits(*t, valid, heads=heads, slope=0.2) * weights).sum(), args)
    grads = torch.autograd.grad((out * weights).sum(), args)
    assert grads[0][2, 1:].abs().amax() == 0 and grads[2][1, 2:].abs().amax() == 0  # padding: no gradient


def test_proposed_model_dense_and_edge_list_decoders_agree(impl):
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
        trainable = [p for p in net.parameters() if p.requires_grad]  # the encoder's unused attention is frozen
        results.append((pred, torch.autograd.grad(loss, trainable, allow_unused=True)))
    (p1, g1), (p2, g2) = results
    torch.testing.assert_close(p1.mean, p2.mean, atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(p1.cov, p2.cov, atol=1e-10, rtol=1e-10)
    for a, b in zip(g1, g2):
        if a is not None:
            torch.testing.assert_close(a, b, atol=1e-9, rtol=1e-9)
