import math

import pytest
import torch
from torch.func import jacrev
from torch_geometric.data import Batch

from support.training import optimiser_losses
from trajpred.errors import ConfigError, DataError
from trajpred.models.baselines.trajectron import Trajectron
from trajpred.models.baselines.trajectron_parts import (
    categorical_kl,
    mutual_information,
    single_integrator_step,
    unicycle_step,
)
from trajpred.models.losses import model_loss

PRED_LEN = 6
K = 25


def _model(seed=0, perturb=True, **kw):
    torch.manual_seed(seed)
    model = Trajectron(pred_len=PRED_LEN, dt=0.2, **kw)
    if perturb:  # the control head starts at 0 (constant velocity, identical modes): make the modes differ
        with torch.no_grad():
            model.to_control.weight.normal_(std=0.3)
            model.to_control.bias.normal_(std=0.3)
    return model


def _run(model, batch, seed=0):
    torch.manual_seed(seed)
    return model(batch)


def _fields(pred):
    return {k: getattr(pred, k) for k in ("mean", "cov", "mode_mean", "mode_cov", "mode_prob", "samples")}


def test_eval_output_follows_the_contract(scene_batch):
    batch = scene_batch(3, seed=5, obs_len=6, pred_len=PRED_LEN)
    assert not bool(batch.obs_mask.all())  # late entries present
    model = _model(num_samples=7).eval()
    pred = _run(model, batch)
    a = batch.num_nodes
    assert pred.mean.shape == (a, PRED_LEN, 2) and pred.cov.shape == (a, PRED_LEN, 2, 2)
    assert pred.mode_mean.shape == (a, K, PRED_LEN, 2) and pred.mode_cov.shape == (a, K, PRED_LEN, 2, 2)
    assert pred.mode_prob.shape == (a, K) and pred.samples.shape == (a, 7, PRED_LEN, 2)
    assert model.loss(pred, batch) is None  # no posterior in eval mode: the house objective scores validation
    for v in _fields(pred).values():
        assert torch.isfinite(v).all()
    torch.testing.assert_close(pred.mode_prob.sum(1), torch.ones(a))
    assert torch.equal(pred.mode_cov, pred.mode_cov.mT)
    assert torch.linalg.eigvalsh(pred.mode_cov).min() > 0
    best = pred.mode_prob.argmax(1)
    assert torch.equal(pred.mean, pred.mode_mean[torch.arange(a), best])


@pytest.mark.parametrize("latent", ["exact", "gumbel"])
def test_training_mode_loss_is_finite_and_differentiable(latent, scene_batch):
    batch = scene_batch(3, seed=6, obs_len=6, pred_len=PRED_LEN)
    batch.fut_mask[0, 3:] = False  # an agent that leaves early
    batch.y[0, 3:] = float("nan")  # its missing future must not be read
    model = _model(train_latent=latent).train()
    pred = _run(model, batch)
    loss = model.loss(pred, batch)
    assert loss.dim() == 0 and torch.isfinite(loss)
    assert pred.mean.shape == (batch.num_nodes, PRED_LEN, 2) and pred.samples is None
    assert (pred.mode_mean is not None) == (latent == "exact")
    torch.testing.assert_close(pred.extras["q"].sum(1), torch.ones(batch.num_nodes))
    assert model_loss(model, pred, batch, warmup=True) is not None
    torch.testing.assert_close(model_loss(model, pred, batch, warmup=True), loss, rtol=0, atol=0)
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert model.q_z.weight.grad.abs().sum() > 0  # the posterior is trained
    assert int(model.train_steps) == 1


def test_eval_never_reads_the_future(scene_batch):
    batch = scene_batch(3, seed=1, obs_len=6, pred_len=PRED_LEN)
    model = _model().eval()
    ref = _run(model, batch, seed=3)
    batch.y = torch.full_like(batch.y, float("nan"))
    batch.fut_mask = torch.rand(batch.fut_mask.shape) > 0.5
    out = _run(model, batch, seed=3)
    for name, value in _fields(ref).items():
        torch.testing.assert_close(_fields(out)[name], value, rtol=0, atol=0, msg=name)


def test_unobserved_steps_do_not_change_the_output(scene_batch):
    batch = scene_batch(3, seed=2, obs_len=6, pred_len=PRED_LEN)
    model = _model().eval()
    ref = _run(model, batch)
    x = batch.x.clone()
    x[~batch.obs_mask] = float("nan")
    batch.x = x
    out = _run(model, batch)
    for name, value in _fields(ref).items():
        torch.testing.assert_close(_fields(out)[name], value, rtol=0, atol=0, msg=name)


def test_samples_of_a_batch_are_independent_and_neighbours_matter(scene_batch):
    batch = scene_batch(2, seed=4, n_nodes=3, obs_len=6, pred_len=PRED_LEN)
    model = _model().eval()
    ref = _run(model, batch)
    first = batch.batch == 0
    moved = batch.clone()
    x = moved.x.clone()
    obs1 = (~first)[:, None] & moved.obs_mask
    x[..., 0][obs1] += 7.0  # shift and speed up sample 1's agents
    x[..., 2][obs1] += 3.0
    moved.x = x
    out = _run(model, moved)
    for name in ("mean", "cov", "mode_mean", "mode_prob", "samples"):
        torch.testing.assert_close(getattr(out, name)[first], getattr(ref, name)[first], rtol=0, atol=1e-6, msg=name)
    assert not torch.allclose(out.mode_prob[~first], ref.mode_prob[~first])
    # within sample 0, a neighbour's history changes the target's prediction
    near = batch.clone()
    x = near.x.clone()
    x[1, :, 1] += 2.0
    near.x = x
    assert not torch.allclose(_run(model, near).mode_prob[0], ref.mode_prob[0])


def test_zero_control_is_constant_velocity_with_hand_covariance(scene_batch):
    """At init the control head outputs 0: unicycle (omega = a = 0 along the velocity) and
    single integrator (u = v_last) both predict constant velocity; a pedestrian's position
    covariance is p0 I + k dt^2 velocity_scale^2 I after k steps."""
    batch = scene_batch(2, seed=7, obs_len=5, pred_len=PRED_LEN)
    batch.static[1, :6] = torch.tensor([0, 0, 0, 0, 0, 1.0])  # node 1 is a pedestrian
    model = _model(perturb=False, num_samples=0).eval()
    pred = _run(model, batch)
    last = batch.x[:, -1]
    k = torch.arange(1, PRED_LEN + 1, dtype=torch.float32)
    cv = last[:, None, :2] + 0.2 * k[None, :, None] * last[:, None, 2:4]
    torch.testing.assert_close(pred.mode_mean, cv[:, None].expand_as(pred.mode_mean), rtol=1e-5, atol=1e-4)
    var = 1e-4 + k * 0.2**2 * 2.0**2
    torch.testing.assert_close(pred.mode_cov[1, 0], var[:, None, None] * torch.eye(2), rtol=1e-5, atol=1e-6)
    assert pred.samples is None


def test_dynamics_jacobians_match_autograd():
    s = torch.tensor([1.0, -2.0, 0.7, 12.0])
    u = torch.tensor([0.3, -1.5])
    for step in (unicycle_step, single_integrator_step):
        _, f_s, f_u = step(s, u, 0.2)
        torch.testing.assert_close(f_s, jacrev(lambda q: step(q, u, 0.2)[0])(s))
        torch.testing.assert_close(f_u, jacrev(lambda c: step(s, c, 0.2)[0])(u))
    # straight line: no turn, speed 12 m/s, accel -1.5 over 0.2 s -> 12 * 0.2 - 0.75 * 0.04
    nxt, _, _ = unicycle_step(torch.tensor([0.0, 0.0, 0.0, 12.0]), torch.tensor([0.0, -1.5]), 0.2)
    torch.testing.assert_close(nxt, torch.tensor([2.4 - 0.03, 0.0, 0.0, 11.7]))


def test_latent_terms():
    logits = torch.randn(4, K)
    log_p = torch.log_softmax(logits, -1)
    torch.testing.assert_close(categorical_kl(log_p, log_p), torch.zeros(4), rtol=0, atol=1e-6)
    log_q = torch.log(torch.tensor([[0.5, 0.5]]))
    log_r = torch.log(torch.tensor([[0.9, 0.1]]))
    expected = 0.5 * math.log(0.5 / 0.9) + 0.5 * math.log(0.5 / 0.1)
    torch.testing.assert_close(categorical_kl(log_q, log_r), torch.tensor([expected]))
    # identical rows carry no information about x; distinct one-hot-like rows carry log K
    torch.testing.assert_close(mutual_information(log_p[:1].expand(5, -1)), torch.tensor(0.0), atol=1e-6, rtol=0)
    sharp = torch.log_softmax(torch.eye(3) * 50.0, -1)
    torch.testing.assert_close(mutual_information(sharp), torch.tensor(math.log(3.0)), atol=1e-5, rtol=0)
    model = _model(perturb=False)
    assert model.kl_weight() == pytest.approx(100.0 / (1.0 + math.exp(4.0)))
    model.train_steps.fill_(400)
    assert model.kl_weight() == pytest.approx(50.0)
    assert model.logit_clip() == pytest.approx(0.05 + 4.95 / (1.0 + math.exp(-100.0 / 60.0)))


def test_the_logit_clip_applies_in_training_only():
    # Trajectron++ clips the latent's mean-zero logits while training only; at step 0 the clip is 0.05
    model = _model(perturb=False)
    raw = torch.linspace(-3.0, 3.0, K)[None] + 7.0  # mean 7, so centring matters too
    centred = torch.linspace(-3.0, 3.0, K)[None]
    c = model.logit_clip()
    assert c == pytest.approx(0.05 + 4.95 / (1.0 + math.exp(5.0)))
    model.train()
    torch.testing.assert_close(model._log_probs(raw), torch.log_softmax(centred.clamp(-c, c), -1))
    model.eval()
    torch.testing.assert_close(model._log_probs(raw), torch.log_softmax(centred, -1))


def test_samples_match_the_mixture_moments(scene):
    g = torch.Generator().manual_seed(0)
    batch = Batch.from_data_list([scene(n_nodes=2, obs_len=5, pred_len=PRED_LEN, generator=g)])
    model = _model(num_samples=20000).eval()
    model.train_steps.fill_(1000)  # sharper prior than at init
    with torch.no_grad():
        pred = _run(model, batch)
    pi, mu, cov = pred.mode_prob, pred.mode_mean, pred.mode_cov
    mix_mean = torch.einsum("ak,aktd->atd", pi, mu)
    second = torch.einsum("ak,aktde->atde", pi, cov + mu[..., :, None] * mu[..., None, :])
    mix_cov = second - mix_mean[..., :, None] * mix_mean[..., None, :]
    s = pred.samples.double()
    emp_mean = s.mean(1)
    std = mix_cov.diagonal(dim1=-2, dim2=-1).sqrt().double()
    assert ((emp_mean - mix_mean.double()).abs() < 5 * std / math.sqrt(s.shape[1])).all()
    dev = s - emp_mean[:, None]
    emp_cov = torch.einsum("astd,aste->atde", dev, dev) / (s.shape[1] - 1)
    torch.testing.assert_close(emp_cov.float(), mix_cov, rtol=0.1, atol=1e-3)


@pytest.mark.parametrize("latent", ["exact", "gumbel"])
def test_a_few_optimiser_steps_reduce_the_loss(latent, scene_batch):
    batch = scene_batch(4, seed=3, obs_len=6, pred_len=PRED_LEN, accel=0.5)
    model = _model(seed=1, perturb=False, train_latent=latent, rnn_dropout=0.0, mlp_dropout=0.0).train()
    # noise-free toy motion: the predicted variance shrinks to the p0 floor, so keep the steps small
    losses = optimiser_losses(model, batch, torch.optim.Adam(model.parameters(), lr=1e-3), clip=1.0)
    assert all(math.isfinite(v) for v in losses)
    assert losses[-1] < losses[0] - 1.0 and sum(losses[-5:]) < sum(losses[:5]) - 5.0, losses


def test_lone_agent_single_step_and_inference_mode(scene):
    g = torch.Generator().manual_seed(0)
    batch = Batch.from_data_list([scene(n_nodes=1, obs_len=1, pred_len=PRED_LEN, generator=g)])
    assert batch.edge_index.shape[1] == 0
    model = _model(num_samples=5).eval()
    ref = _run(model, batch)
    with torch.inference_mode():
        out = _run(model, batch)
    assert out.mean.shape == (1, PRED_LEN, 2) and torch.isfinite(out.cov).all()
    torch.testing.assert_close(out.samples, ref.samples)


def test_bad_input_and_config_are_rejected(scene_batch):
    batch = scene_batch(1, seed=0, obs_len=5, pred_len=PRED_LEN)
    batch.obs_mask[0, -1] = False
    with pytest.raises(DataError):
        _model()(batch)
    for kw, name in (
        ({"latent_values": 0}, "latent_values"),
        ({"train_latent": "iwae"}, "train_latent"),
        ({"rnn_dropout": 1.0}, "rnn_dropout"),
        ({"single_integrator_classes": ("horse",)}, "single_integrator_classes"),
        ({"dt": 0.0}, "dt"),
    ):
        with pytest.raises(ConfigError, match=name):
            Trajectron(pred_len=PRED_LEN, dt=kw.pop("dt", 0.2), **kw)
