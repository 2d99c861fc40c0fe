import pytest
import torch
import torch.nn.functional as F
from torch_geometric.data import Batch

from trajpred.data.sample import make_sample
from trajpred.errors import ConfigError
from trajpred.models.graph_encoder import GraphEncoder, NodeFeatureScaler, relative_history


def _fields(b):
    return dict(
        x=b.x, obs_mask=b.obs_mask, static=b.static, edge_index=b.edge_index, edge_time=b.edge_time, edge_attr=b.edge_attr
    )


def _drop_node(sample, node):
    keep = torch.arange(sample.num_nodes) != node
    return make_sample(
        x=sample.x[keep], obs_mask=sample.obs_mask[keep], y=sample.y[keep], fut_mask=sample.fut_mask[keep],
        static=sample.static[keep], origin=sample.origin, flip=sample.flip, meta=sample.meta,
    )


@pytest.fixture
def encoder():
    torch.manual_seed(0)
    return GraphEncoder(in_features=9, static_features=8, out_features=16, heads=2).double()


def test_scaler_zeroes_masked_steps_and_encodes_heading():
    scaler = NodeFeatureScaler(in_features=9, static_features=8)
    x = torch.zeros(2, 3, 9)
    x[:, :, 6] = torch.pi / 2
    mask = torch.tensor([[True, True, True], [False, True, True]])
    f = scaler(x, mask, torch.ones(2, 8))
    assert f.shape == (2, 3, 18)
    assert f[1, 0].abs().max() == 0  # cos(heading) etc. must not leak into a masked step
    torch.testing.assert_close(f[0, 0, 6:8], torch.tensor([0.0, 1.0]), atol=1e-6, rtol=0)
    torch.testing.assert_close(f[0, 0, -2:], torch.tensor([0.2, 0.2]))  # width, length / 5 m
    x[0, 0, :6] = torch.tensor([100.0, -25.0, 30.0, 1.0, 3.0, -1.5])
    x[0, 0, 7:] = torch.tensor([60.0, -3.0])  # rounD-like context (rho, theta)
    f = scaler(x, mask, torch.ones(2, 8))
    torch.testing.assert_close(f[0, 0, :6], torch.tensor([2.0, -0.5, 3.0, 0.1, 1.0, -0.5]))
    torch.testing.assert_close(f[0, 0, 8:10], torch.asinh(torch.tensor([60.0, -3.0])))
    with pytest.raises(ConfigError):
        NodeFeatureScaler(in_features=7)


def test_flattened_call_equals_per_step_calls(scene_batch, encoder):
    b = scene_batch(3, seed=1, obs_len=6)
    out = encoder(**_fields(b))
    n = b.num_nodes
    feats = encoder.scaler(b.x.double(), b.obs_mask, b.static.double())
    for t in range(b.x.shape[1]):
        sel = b.edge_time == t
        w = torch.exp(-((b.edge_attr[sel].double() / encoder.bandwidth) ** 2))
        h = torch.nn.functional.silu(encoder.conv(feats[:, t], b.edge_index[:, sel], w))
        h = h * b.obs_mask[:, t, None]
        torch.testing.assert_close(out[:, t], h)
    assert out.shape == (n, 6, 16)


def test_absent_agent_sends_and_receives_no_attention(scene, encoder):
    g = torch.Generator().manual_seed(3)
    late_node, first = 3, 4
    sample = scene(n_nodes=5, obs_len=8, late={late_node: first}, generator=g)
    b = Batch.from_data_list([sample])
    out = encoder(**_fields(b))
    assert out[late_node, :first].abs().max() == 0

    # Perturbing the absent agent's (masked) features changes nothing.
    x2 = b.x.clone()
    x2[late_node, :first] = 123.0
    torch.testing.assert_close(encoder(**{**_fields(b), "x": x2}), out, rtol=0, atol=0)

    # While it is absent, the others' outputs equal those of the scene without it.
    without = Batch.from_data_list([_drop_node(sample, late_node)])
    out_without = encoder(**_fields(without))
    others = [i for i in range(5) if i != late_node]
    torch.testing.assert_close(out[others, :first], out_without[:, :first], rtol=1e-12, atol=1e-12)
    # ...and once present it does take part in the attention.
    assert (out[others, first:] - out_without[:, first:]).abs().amax() > 1e-6


def test_scenes_in_a_batch_do_not_interact(scene, encoder):
    g = torch.Generator().manual_seed(4)
    s1 = scene(n_nodes=4, obs_len=6, late={2: 3}, generator=g)
    s2 = scene(n_nodes=3, obs_len=6, generator=g)
    both = encoder(**_fields(Batch.from_data_list([s1, s2])))
    alone = encoder(**_fields(Batch.from_data_list([s1])))
    torch.testing.assert_close(both[:4], alone, rtol=1e-12, atol=1e-12)


def test_hidden_must_divide_heads():
    with pytest.raises(ConfigError):
        GraphEncoder(in_features=9, out_features=10, heads=4)


@pytest.mark.parametrize("relative", [False, True])
def test_dense_per_step_blocks_equal_the_edge_list(relative):
    """Attention on [steps x samples, n, n] blocks (fused pair logits where the kernel builds) equals PyG's
    edge list, values and gradients, with agents absent at some steps and samples of different sizes."""
    from trajpred.data.synthetic import highway_batch
    from trajpred.models.dense_gat import DenseBlocks

    torch.manual_seed(0)
    samples = highway_batch(samples=4, nodes=6, obs_len=7, pred_len=3, dt=0.2, seed=3).to_data_list()
    samples[1] = _drop_node(_drop_node(samples[1], 5), 4)  # 4 agents beside samples of 6: padding
    batch = Batch.from_data_list(samples)
    for key in ("x", "static", "edge_attr"):
        batch[key] = batch[key].double()
    assert not batch.obs_mask.all()  # some agents enter late or leave
    blocks = DenseBlocks.from_ptr(batch.ptr)
    assert blocks.steps_pay_off(batch.obs_mask, batch.edge_index.shape[1])
    enc = GraphEncoder(in_features=9, static_features=8, out_features=8, heads=2, relative=relative).double()
    x = batch.x.clone().requires_grad_()
    fields = {**_fields(batch), "x": x}
    dense, edges = enc(**fields, blocks=blocks), enc(**fields, blocks=None)
    torch.testing.assert_close(dense, edges, rtol=1e-12, atol=1e-12)
    w = torch.randn_like(dense)
    wrt = [x, *enc.parameters()]
    for a, b in zip(torch.autograd.grad((dense * w).sum(), wrt), torch.autograd.grad((edges * w).sum(), wrt)):
        torch.testing.assert_close(a, b, rtol=1e-11, atol=1e-11)
    # one edge missing: the graphs are not complete, so the edge list runs (and gives its own value)
    assert not blocks.steps_pay_off(batch.obs_mask, batch.edge_index.shape[1] - 1)
    fewer = {**fields, "edge_index": batch.edge_index[:, 1:], "edge_time": batch.edge_time[1:],
             "edge_attr": batch.edge_attr[1:]}
    torch.testing.assert_close(enc(**fewer, blocks=blocks), enc(**fewer, blocks=None), rtol=0, atol=0)


def test_without_neighbours_an_agent_reads_its_own_track_only(scene):
    """encoder.neighbours=false (study s14): moving another agent leaves an agent's features unchanged;
    with neighbours it changes them."""
    torch.manual_seed(0)
    batch = Batch.from_data_list([scene(n_nodes=4, obs_len=6, generator=torch.Generator().manual_seed(5))])
    for key in ("x", "static", "edge_attr"):
        batch[key] = batch[key].double()
    moved = batch.x.clone()
    moved[1, :, :2] += 3.0
    for neighbours in (False, True):
        enc = GraphEncoder(in_features=9, static_features=8, out_features=8, heads=2, relative=True,
                           neighbours=neighbours).double()
        out, out_moved = enc(**_fields(batch)), enc(**{**_fields(batch), "x": moved})
        others = torch.arange(batch.num_nodes) != 1
        change = (out[others] - out_moved[others]).abs().amax()
        assert (change == 0) if not neighbours else (change > 1e-6)


@pytest.mark.parametrize("relative", [False, True])
def test_without_neighbours_equals_the_layer_on_self_loops(scene, relative):
    """The self-only shortcut (a softmax over one edge is 1) is PyG's GATv2Conv on the self loops alone, values and
    gradients, absent steps included; in training with attention dropout a node's message is dropped or scaled."""
    torch.manual_seed(0)
    batch = Batch.from_data_list([scene(n_nodes=5, obs_len=6, generator=torch.Generator().manual_seed(2))])
    for key in ("x", "static", "edge_attr"):
        batch[key] = batch[key].double()
    enc = GraphEncoder(in_features=9, static_features=8, out_features=8, heads=2, relative=relative,
                       neighbours=False).double()
    x = batch.x.clone().requires_grad_()
    fields = {**_fields(batch), "x": x}
    out = enc(**fields)
    feats = enc.scaler(relative_history(x, batch.obs_mask) if relative else x, batch.obs_mask, batch.static)
    flat = feats.transpose(0, 1).reshape(-1, feats.shape[-1])
    none = torch.zeros(2, 0, dtype=torch.long)  # no edges: the layer adds the self loops
    ref = enc.conv(flat, none, torch.zeros(0, enc.conv.lin_edge.weight.shape[1], dtype=flat.dtype))
    ref = F.silu(ref.reshape(feats.shape[1], feats.shape[0], -1).transpose(0, 1)) * batch.obs_mask[..., None]
    torch.testing.assert_close(out, ref, rtol=1e-12, atol=1e-12)
    w = torch.randn_like(out)
    wrt = [x, *(p for p in enc.parameters() if p.requires_grad)]
    got = torch.autograd.grad((out * w).sum(), wrt, allow_unused=True)
    want = torch.autograd.grad((ref * w).sum(), wrt, allow_unused=True)
    for a, b in zip(got, want):  # the attention's own weights get no gradient from one edge: None or zeros
        a = torch.zeros_like(b) if a is None and b is not None else a
        b = torch.zeros_like(a) if b is None and a is not None else b
        if a is not None:
            torch.testing.assert_close(a, b, rtol=1e-11, atol=1e-11)
    # attention dropout: each (node, step, head) message is kept at 1 / (1 - p) or dropped
    drop = GraphEncoder(in_features=9, static_features=8, out_features=8, heads=2, relative=relative,
                        neighbours=False, dropout=0.5).double()
    drop.load_state_dict(enc.state_dict())
    drop.train()
    torch.manual_seed(1)
    trained = drop(**_fields(batch))
    root = drop.conv.res(feats.detach()) + drop.conv.bias
    msg = drop.conv.lin_l(feats.detach()).unflatten(-1, (2, -1))
    present = batch.obs_mask
    h = trained.unflatten(-1, (2, -1))  # each present (node, step, head): root + 0 or 2 x its message
    cand = [F.silu(root.unflatten(-1, (2, -1)) + s * msg) for s in (0.0, 2.0)]
    close = [(h - c).abs().amax(-1) < 1e-12 for c in cand]
    assert bool(((close[0] | close[1]) | ~present[..., None]).all())
    assert bool(close[0][present].any()) and bool(close[1][present].any())
    drop.eval()
    torch.testing.assert_close(drop(**_fields(batch)), enc(**_fields(batch)), rtol=0, atol=0)


def test_read_heading_false_leaves_the_heading_out():
    """read_heading=false drops the (cos, sin) columns: the other features are unchanged and the heading no longer
    moves the output; a scaler without a heading feature refuses it."""
    g = torch.Generator().manual_seed(0)
    x, static = torch.randn(3, 4, 9, generator=g, dtype=torch.float64), torch.rand(3, 8, generator=g, dtype=torch.float64)
    mask = torch.ones(3, 4, dtype=torch.bool)
    with_heading = NodeFeatureScaler(in_features=9).double()
    without = NodeFeatureScaler(in_features=9, read_heading=False).double()
    assert (with_heading.out_features, without.out_features) == (18, 16)
    full, cut = with_heading(x, mask, static), without(x, mask, static)
    torch.testing.assert_close(cut, torch.cat([full[..., :6], full[..., 8:]], dim=-1), rtol=0, atol=0)
    turned = x.clone()
    turned[..., 6] += 1.0
    assert torch.equal(without(turned, mask, static), cut) and not torch.equal(with_heading(turned, mask, static), full)
    with pytest.raises(ConfigError, match="read_heading=false needs a heading feature"):
        NodeFeatureScaler(in_features=4, feature_scale=(1.0,) * 4, read_heading=False)


def test_without_neighbours_every_trainable_parameter_gets_a_gradient(scene):
    """DDP refuses parameters that never reach the loss: without neighbours the attention's own weights are frozen,
    and every parameter left trainable gets a gradient."""
    batch = Batch.from_data_list([scene(n_nodes=4, obs_len=5, generator=torch.Generator().manual_seed(3))])
    enc = GraphEncoder(in_features=9, static_features=8, out_features=8, heads=2, relative=True, neighbours=False)
    enc(**_fields(batch)).square().sum().backward()
    frozen = sorted(n for n, p in enc.named_parameters() if not p.requires_grad)
    assert frozen == ["conv.att", "conv.lin_edge.weight", "conv.lin_r.bias", "conv.lin_r.weight", "raw_bandwidth"]
    assert all(p.grad is not None for p in enc.parameters() if p.requires_grad)
    assert all(p.requires_grad for p in GraphEncoder(in_features=9, out_features=8, heads=2).parameters())
