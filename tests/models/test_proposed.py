import functools
import itertools

import pytest
import torch

from trajpred.models.control_decoder import GraphControlDecoder, NoGraphControlDecoder
from trajpred.models.dynamics import KoopmanDynamics, LinearSSMDynamics
from trajpred.models.encoders import MixedMambaEncoder, SingleMambaEncoder
from trajpred.models.losses import masked_gaussian_nll
from trajpred.models.proposed import ProposedModel

ENCODERS = {
    "single": functools.partial(SingleMambaEncoder, hidden=16, heads=2, n_layers=1),
    "mixed": functools.partial(MixedMambaEncoder, hidden=16, heads=2),
}
DECODERS = {
    "graph": functools.partial(GraphControlDecoder, hidden=16, heads=2),
    "nograph": functools.partial(NoGraphControlDecoder, hidden=16),
}
DYNAMICS = {
    "ssm": LinearSSMDynamics,
    "koopman": functools.partial(KoopmanDynamics, hidden=16, n_observables=8),
}
PRED_LEN = 6


def _model(enc, dec, dyn, seed=0):
    torch.manual_seed(seed)
    return ProposedModel(
        encoder=ENCODERS[enc], decoder=DECODERS[dec], dynamics=DYNAMICS[dyn], pred_len=PRED_LEN, dt=0.2, control_dim=8
    )


@pytest.mark.parametrize("enc,dec,dyn", list(itertools.product(ENCODERS, DECODERS, DYNAMICS)))
def test_all_combinations_follow_the_contract(enc, dec, dyn, scene_batch):
    batch = scene_batch(3, seed=5, obs_len=6, pred_len=PRED_LEN)
    model = _model(enc, dec, dyn)
    pred = model(batch)
    a = batch.num_nodes
    assert pred.mean.shape == (a, PRED_LEN, 2) and pred.cov.shape == (a, PRED_LEN, 2, 2)
    assert pred.extras["u"].shape == (a, PRED_LEN, 8)
    assert pred.extras["Q"].shape == (a, PRED_LEN, 4, 4) and pred.extras["state"].shape == (a, PRED_LEN, 4)
    assert torch.isfinite(pred.mean).all() and torch.isfinite(pred.cov).all()
    assert torch.equal(pred.cov, pred.cov.mT)
    assert torch.linalg.eigvalsh(pred.cov).min() > 0
    # u_0 drives the first step: extras["u"][:, 0] is the encoder output
    fields = {k: batch[k] for k in ("x", "obs_mask", "static", "edge_index", "edge_time", "edge_attr")}
    torch.testing.assert_close(pred.extras["u"][:, 0], model.encoder(**fields))
    mats = model.interpretability()
    expect = {"A", "B"} if dyn == "ssm" else {"A1", "B1", "C"}
    assert set(mats) == expect | {"A3", "B3"}
    assert all(not m.requires_grad for m in mats.values())
    loss = masked_gaussian_nll(pred, batch.y, batch.fut_mask)
    loss.backward()
    assert torch.isfinite(loss)
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)


def test_ground_truth_future_never_reaches_the_model(scene_batch):
    batch = scene_batch(2, seed=1, obs_len=6, pred_len=PRED_LEN)
    model = _model("mixed", "graph", "koopman")
    ref = model(batch)
    batch.y = torch.randn_like(batch.y) * 100
    batch.fut_mask = torch.zeros_like(batch.fut_mask)
    out = model(batch)
    torch.testing.assert_close(out.mean, ref.mean, rtol=0, atol=0)
    torch.testing.assert_close(out.cov, ref.cov, rtol=0, atol=0)


def test_zero_control_gives_constant_velocity(scene_batch):
    """With B = 0 the (init) double integrator predicts constant velocity from the last observed state."""
    batch = scene_batch(2, seed=2, obs_len=5, pred_len=PRED_LEN)
    model = _model("single", "nograph", "ssm")
    with torch.no_grad():
        model.dynamics.B.zero_()
    pred = model(batch)
    s0 = batch.x[:, -1, :4]
    k = torch.arange(1, PRED_LEN + 1, dtype=torch.float32)[None, :, None]
    torch.testing.assert_close(pred.mean, s0[:, None, :2] + k * 0.2 * s0[:, None, 2:], rtol=1e-5, atol=1e-4)


def test_missing_current_state_is_rejected(scene_batch):
    from trajpred.errors import DataError

    batch = scene_batch(1, seed=0, obs_len=5, pred_len=PRED_LEN)
    batch.obs_mask[0, -1] = False
    with pytest.raises(DataError):
        _model("single", "nograph", "ssm")(batch)


@pytest.mark.parametrize("enc,dec,dyn", [("mixed", "graph", "ssm"), ("single", "nograph", "koopman")])
def test_a_few_optimiser_steps_reduce_the_loss(enc, dec, dyn, scene_batch):
    batch = scene_batch(4, seed=3, obs_len=6, pred_len=PRED_LEN, accel=0.5)
    model = _model(enc, dec, dyn, seed=1)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(15):
        loss = masked_gaussian_nll(model(batch), batch.y, batch.fut_mask)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] - 0.5, losses


def test_lone_agent_and_single_observed_step(scene):
    from torch_geometric.data import Batch

    g = torch.Generator().manual_seed(0)
    batch = Batch.from_data_list([scene(n_nodes=1, obs_len=1, pred_len=PRED_LEN, generator=g)])
    assert batch.edge_index.shape[1] == 0
    for enc, dec in (("mixed", "graph"), ("single", "nograph")):
        pred = _model(enc, dec, "koopman")(batch)
        assert pred.mean.shape == (1, PRED_LEN, 2) and torch.isfinite(pred.cov).all()


def test_koopman_model_runs_under_inference_mode(scene_batch):
    """Lightning validates under torch.inference_mode; the jacrev Jacobian must work there too."""
    batch = scene_batch(2, seed=4, obs_len=5, pred_len=PRED_LEN)
    model = _model("mixed", "graph", "koopman").eval()
    ref = model(batch)
    with torch.inference_mode():
        out = model(batch)
    torch.testing.assert_close(out.mean, ref.mean)
    torch.testing.assert_close(out.cov, ref.cov)
