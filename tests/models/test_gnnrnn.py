import pytest
import torch
import torch.nn.functional as F
from torch_geometric.data import Batch

from support.training import optimiser_losses
from trajpred.data.sample import make_sample
from trajpred.errors import ConfigError
from trajpred.models.baselines.gnnrnn import GNNRNN

PRED_LEN = 6
SMALL = dict(input_embedding=8, encoder_hidden=16, dyn_embedding=8, heads=2, decoder_hidden=16)


def _model(seed=0, **kw):
    torch.manual_seed(seed)
    return GNNRNN(pred_len=PRED_LEN, dt=0.2, **{**SMALL, **kw}).eval()


def test_contract_shapes_point_predictor(scene_batch):
    batch = scene_batch(3, seed=5, obs_len=6, pred_len=PRED_LEN)
    assert not bool(batch.obs_mask.all())  # late entries present
    a = batch.num_nodes
    for model in (_model(), _model(decoder_layers=1), GNNRNN(pred_len=PRED_LEN, dt=0.2).eval()):
        pred = model(batch)
        assert pred.mean.shape == (a, PRED_LEN, 2) and torch.isfinite(pred.mean).all()
        assert pred.cov is None and pred.mode_mean is None and pred.samples is None and model.loss(pred, batch) is None


def test_paper_code_default_sizes():
    model = GNNRNN(pred_len=25, dt=0.2)
    assert model.ip_emb.out_features == 16 and model.encoder.hidden_size == 32 and model.dyn_emb.out_features == 32
    assert model.gat1.heads == 3 and model.gat1.concat and model.gat2.in_channels == 96
    assert model.decoder_in.input_size == 64 and model.decoder_in.hidden_size == 64 and model.decoder_rest.num_layers == 1


def test_ground_truth_future_never_reaches_the_model(scene_batch):
    batch = scene_batch(3, seed=1, obs_len=6, pred_len=PRED_LEN)
    model = _model()
    ref = model(batch)
    batch.y = torch.randn_like(batch.y) * 100
    batch.fut_mask = torch.zeros_like(batch.fut_mask)
    assert torch.equal(model(batch).mean, ref.mean)


def test_unobserved_steps_do_not_matter(scene_batch):
    batch = scene_batch(3, seed=2, obs_len=6, pred_len=PRED_LEN)
    model = _model()
    ref = model(batch)
    hidden = ~batch.obs_mask
    assert hidden.sum() >= 3
    batch.x[hidden] = torch.randn(int(hidden.sum()), batch.x.shape[-1]) * 1e3
    assert torch.equal(model(batch).mean, ref.mean)


def test_samples_do_not_influence_each_other(scene_batch):
    batch = scene_batch(3, seed=4, obs_len=6, pred_len=PRED_LEN)
    model = _model()
    ref = model(batch)
    first = batch.batch == 0
    batch.x[first, :, 0:2] += torch.tensor([30.0, -4.0])
    batch.x[first.nonzero()[1], :, 2] += 5.0  # a neighbour of sample 0 changes its speed
    out = model(batch)
    torch.testing.assert_close(out.mean[~first], ref.mean[~first], rtol=0, atol=0)
    assert not torch.allclose(out.mean[first], ref.mean[first])


def test_without_edges_the_gat_is_its_self_loop(scene_batch):
    """With only GATConv's self loop the attention weight is 1: GAT(e) = W e + b per layer."""
    batch = scene_batch(2, seed=6, obs_len=6, pred_len=PRED_LEN)
    model = _model()
    enc = model.encode(batch.x, batch.obs_mask, batch.static)
    g1 = model.gat1.lin(enc) + model.gat1.bias
    g2 = model.gat2.lin(g1) + model.gat2.bias
    expect = F.leaky_relu(model.nbrs_fc(g2), 0.1)
    got = model.interact(enc, torch.empty(2, 0, dtype=torch.long))
    torch.testing.assert_close(got, expect, rtol=1e-5, atol=1e-6)
    # and with the edges the neighbours change the encoding
    last = batch.edge_index[:, batch.edge_time == batch.x.shape[1] - 1]
    assert not torch.allclose(model.interact(enc, last), expect)


def test_neighbour_order_does_not_matter(scene):
    """Permuting the neighbours of a sample permutes their predictions; the target's is unchanged."""
    g = torch.Generator().manual_seed(7)
    s = scene(n_nodes=4, obs_len=6, pred_len=PRED_LEN, late={3: 2}, generator=g)
    model = _model()
    ref = model(Batch.from_data_list([s]))
    perm = torch.tensor([0, 3, 1, 2])
    fields = {k: s[k][perm] for k in ("x", "obs_mask", "y", "fut_mask", "static")}
    p = make_sample(**fields, origin=s.origin, flip=s.flip, meta=s.meta)
    out = model(Batch.from_data_list([p]))
    torch.testing.assert_close(out.mean, ref.mean[perm], rtol=1e-5, atol=1e-5)


def test_a_few_optimiser_steps_reduce_the_loss(scene_batch):
    batch = scene_batch(4, seed=3, obs_len=6, pred_len=PRED_LEN, accel=0.5)
    model = _model(seed=1).train()
    # a point predictor keeps the squared error after the warm-up too
    losses = optimiser_losses(model, batch, torch.optim.Adam(model.parameters(), lr=3e-3))
    assert losses[-1] < 0.7 * losses[0], losses


@pytest.mark.parametrize(
    "kw", [dict(pred_len=0), dict(dt=-1.0), dict(heads=0), dict(decoder_layers=0), dict(pos_scale=0.0), dict(node_features=2)]
)
def test_bad_settings_are_config_errors(kw):
    with pytest.raises(ConfigError):
        GNNRNN(**{"pred_len": PRED_LEN, "dt": 0.2, **kw})
