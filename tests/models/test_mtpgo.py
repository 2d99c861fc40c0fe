"""MTP-GO baseline: contract, no leakage, RK4 motion model and its Jacobian, EKF covariances, training."""
from __future__ import annotations

import pytest
import torch
from torch_geometric.data import Batch

from support.training import optimiser_losses
from trajpred.data.sample import make_sample
from trajpred.errors import ConfigError, DataError
from trajpred.models.baselines.mtpgo import MTPGO
from trajpred.models.baselines.mtpgo_cells import SecondOrderNeuralODE

PRED_LEN = 6
K = 3


def _model(seed: int = 0, **kw) -> MTPGO:
    torch.manual_seed(seed)
    # f at its full init, so that what the structure tests look for (a neighbour's or the input's effect) is
    # far above float32 noise; the default 0.01 is tested on its own below
    args = dict(pred_len=PRED_LEN, dt=0.2, hidden=16, n_modes=K, ode_hidden=8, ode_init_gain=1.0)
    args.update(kw)
    return MTPGO(**args)


def _resample(sample, **fields):
    """``sample`` with some fields replaced, presence edges recomputed."""
    d = {k: sample[k] for k in ("x", "obs_mask", "y", "fut_mask", "static", "origin", "flip", "meta")}
    d.update(fields)
    return make_sample(**d)


def test_contract_shapes_and_valid_mixture(scene_batch):
    batch = scene_batch(3, seed=5, obs_len=6, pred_len=PRED_LEN)  # last node of each sample enters late
    assert not bool(batch.obs_mask.all())
    model = _model()
    pred = model(batch)
    a = batch.num_nodes
    assert pred.mean.shape == (a, PRED_LEN, 2) and pred.cov.shape == (a, PRED_LEN, 2, 2)
    assert pred.mode_mean.shape == (a, K, PRED_LEN, 2) and pred.mode_cov.shape == (a, K, PRED_LEN, 2, 2)
    assert pred.mode_prob.shape == (a, K)
    assert pred.extras["u"].shape == (a, K, PRED_LEN, 2) and pred.extras["state"].shape == (a, K, PRED_LEN, 4)
    assert torch.isfinite(pred.mode_mean).all() and torch.isfinite(pred.mode_cov).all()
    torch.testing.assert_close(pred.mode_prob.sum(1), torch.ones(a))
    assert torch.equal(pred.mode_cov, pred.mode_cov.mT)
    assert torch.linalg.eigvalsh(pred.mode_cov).min() > 0
    best = pred.mode_prob.argmax(1)
    assert torch.equal(pred.mean, pred.mode_mean[torch.arange(a), best])
    assert pred.extras["u"].abs().max() <= model.motion.u_limit
    # the roll-out starts at the last observed state: the first step stays within v dt + a dt^2 / 2 of it
    step1 = pred.mode_mean[:, :, 0] - (batch.x[:, -1, None, :2] + 0.2 * batch.x[:, -1, None, 2:4])
    assert step1.norm(dim=-1).max() < 0.5 * 0.2**2 * 10 * 2**0.5 + 1e-4


def test_ground_truth_future_never_reaches_the_model(scene_batch):
    batch = scene_batch(2, seed=1, obs_len=6, pred_len=PRED_LEN)
    model = _model().eval()
    ref = model(batch)
    batch.y = torch.randn_like(batch.y) * 100
    batch.fut_mask = torch.zeros_like(batch.fut_mask)
    out = model(batch)
    for field in ("mode_mean", "mode_cov", "mode_prob"):
        torch.testing.assert_close(getattr(out, field), getattr(ref, field), rtol=0, atol=0)


def test_decoder_graph_is_the_last_observed_graph(scene_batch):
    batch = scene_batch(3, seed=2, obs_len=6, pred_len=PRED_LEN)
    model = _model().eval()
    seen = []
    cell_forward = model.decoder_cell.forward
    model.decoder_cell.forward = lambda x, ei, h, dist=None: seen.append(ei.clone()) or cell_forward(x, ei, h, dist)
    model(batch)
    batch.y, batch.fut_mask = batch.y.flip(0), ~batch.fut_mask
    model(batch)
    expect = batch.edge_index[:, batch.edge_time == 5]
    assert len(seen) == 2 * PRED_LEN and expect.shape[1] > 0
    assert all(torch.equal(ei, expect) for ei in seen)


def test_unobserved_steps_do_not_change_the_output(scene_batch):
    batch = scene_batch(3, seed=3, obs_len=6, pred_len=PRED_LEN)
    model = _model().eval()
    ref = model(batch)
    hidden = ~batch.obs_mask
    assert hidden.any()
    batch.x[hidden] = torch.randn(int(hidden.sum()), batch.x.shape[-1]) * 1e3
    out = model(batch)
    for field in ("mode_mean", "mode_cov", "mode_prob"):
        torch.testing.assert_close(getattr(out, field), getattr(ref, field), rtol=0, atol=0)


def test_agents_interact_within_a_sample_only(scene):
    g = torch.Generator().manual_seed(4)
    s0, s1 = (scene(n_nodes=4, obs_len=6, pred_len=PRED_LEN, generator=g) for _ in range(2))
    model = _model().eval()
    ref = model(Batch.from_data_list([s0, s1]))
    # move and re-steer sample 1's agents: sample 0 (nodes 0..3) must not notice
    x1 = s1.x.clone()
    x1[..., :2] += torch.tensor([3.0, -2.0])
    x1[..., 2:4] *= 1.5
    out = model(Batch.from_data_list([s0, _resample(s1, x=x1)]))
    torch.testing.assert_close(out.mode_mean[:4], ref.mode_mean[:4], rtol=0, atol=1e-6)
    torch.testing.assert_close(out.mode_prob[:4], ref.mode_prob[:4], rtol=0, atol=1e-6)
    assert (out.mode_mean[4:] - ref.mode_mean[4:]).abs().max() > 1e-2
    # moving a neighbour of sample 0 does change its target's prediction (the graph is used)
    x0 = s0.x.clone()
    x0[1, :, 1] += 3.0
    out = model(Batch.from_data_list([_resample(s0, x=x0), s1]))
    assert (out.mode_mean[0] - ref.mode_mean[0]).abs().max() > 1e-5


def _ode(n_layers: int, seed: int = 0) -> SecondOrderNeuralODE:
    torch.manual_seed(seed)
    return SecondOrderNeuralODE(hidden=8, n_layers=n_layers).double()


def test_rk4_with_zero_network_output_is_constant_velocity():
    ode = _ode(1)
    with torch.no_grad():
        ode.weights[-1].zero_()
        ode.biases[-1].zero_()
    s = torch.tensor([[1.0, 2.0, 3.0, -1.0], [-5.0, 0.5, 30.0, 0.2]], dtype=torch.float64)
    u = torch.tensor([[4.0, -2.0], [0.0, 9.0]], dtype=torch.float64)
    s_next, jac = ode.step_and_jacobian(s, u, 0.2)
    expect = torch.cat([s[:, :2] + 0.2 * s[:, 2:], s[:, 2:]], dim=-1)
    torch.testing.assert_close(s_next, expect, rtol=0, atol=1e-15)
    f_cv = torch.eye(4, dtype=torch.float64)
    f_cv[0, 2] = f_cv[1, 3] = 0.2
    torch.testing.assert_close(jac, f_cv.expand(2, 4, 4), rtol=0, atol=1e-15)


def test_rk4_hand_integrated_linear_cases():
    """f linear (no hidden layer): RK4 is the 4th-order Taylor polynomial of exp(h A)."""
    h, k, a = 0.2, 0.7, (1.5, -0.5)
    ode = _ode(0)
    with torch.no_grad():
        ode.weights[0].zero_()
        ode.biases[0].copy_(torch.tensor(a, dtype=torch.float64)[:, None])
    s = torch.tensor([[1.0, 2.0, 3.0, -1.0]], dtype=torch.float64)
    u = torch.zeros(1, 2, dtype=torch.float64)
    # constant acceleration: exact
    s_next = ode.step(s, u, h)
    acc = torch.tensor(a, dtype=torch.float64)
    torch.testing.assert_close(s_next[0, :2], s[0, :2] + h * s[0, 2:] + 0.5 * h**2 * acc, rtol=0, atol=1e-14)
    torch.testing.assert_close(s_next[0, 2:], s[0, 2:] + h * acc, rtol=0, atol=1e-14)
    # damping v' = -k v: p += v (h - k h^2/2 + k^2 h^3/6 - k^3 h^4/24), v *= T4(-k h)
    with torch.no_grad():
        ode.biases[0].zero_()
        ode.weights[0][0, 0, 0] = -k * ode.vel_scale
        ode.weights[0][1, 1, 0] = -k * ode.vel_scale
    s_next, jac = ode.step_and_jacobian(s, u, h)
    pos_gain = h - k * h**2 / 2 + k**2 * h**3 / 6 - k**3 * h**4 / 24
    vel_gain = 1 - k * h + (k * h) ** 2 / 2 - (k * h) ** 3 / 6 + (k * h) ** 4 / 24
    torch.testing.assert_close(s_next[0, :2], s[0, :2] + pos_gain * s[0, 2:], rtol=0, atol=1e-14)
    torch.testing.assert_close(s_next[0, 2:], vel_gain * s[0, 2:], rtol=0, atol=1e-14)
    f_hand = torch.eye(4, dtype=torch.float64)
    f_hand[0, 2] = f_hand[1, 3] = pos_gain
    f_hand[2, 2] = f_hand[3, 3] = vel_gain
    torch.testing.assert_close(jac[0], f_hand, rtol=0, atol=1e-14)


@pytest.mark.parametrize("n_layers", [1, 2])
def test_rk4_jacobian_matches_autograd_and_finite_differences(n_layers):
    ode = _ode(n_layers, seed=n_layers)
    g = torch.Generator().manual_seed(0)
    s = torch.randn(6, 4, generator=g, dtype=torch.float64) * torch.tensor([20.0, 20.0, 10.0, 3.0], dtype=torch.float64)
    u = torch.randn(6, 2, generator=g, dtype=torch.float64) * 3
    s_next, jac = ode.step_and_jacobian(s, u, 0.2)
    torch.testing.assert_close(s_next, ode.step(s, u, 0.2), rtol=0, atol=0)
    full = torch.autograd.functional.jacobian(lambda z: ode.step(z, u, 0.2), s)  # [6, 4, 6, 4]
    auto = torch.stack([full[i, :, i] for i in range(6)])
    torch.testing.assert_close(jac, auto, rtol=0, atol=1e-12)
    eps = 1e-6
    basis = torch.eye(4, dtype=s.dtype)
    fd = torch.stack([(ode.step(s + eps * e, u, 0.2) - ode.step(s - eps * e, u, 0.2)) / (2 * eps) for e in basis], -1)
    torch.testing.assert_close(jac, fd, rtol=0, atol=1e-7)
    assert (jac[:, 2:, 2:] - torch.eye(2, dtype=s.dtype)).abs().max() > 1e-4  # the network's term is really there


def test_covariance_is_spd_over_25_steps(scene_batch):
    batch = scene_batch(3, seed=6, obs_len=6, pred_len=25, accel=1.0)
    model = _model(pred_len=25, n_modes=8).eval()
    pred = model(batch)
    cov = pred.mode_cov
    assert cov.shape[2] == 25 and torch.equal(cov, cov.mT)
    eig = torch.linalg.eigvalsh(cov.double())
    assert eig.min() > 0
    # uncertainty grows over the horizon
    assert (eig[:, :, -1].sum(-1) > eig[:, :, 0].sum(-1)).all()
    with torch.inference_mode():  # Lightning validates under inference mode
        out = model(batch)
    torch.testing.assert_close(out.mode_cov, cov)


def test_a_few_optimiser_steps_reduce_the_loss(scene_batch):
    batch = scene_batch(4, seed=3, obs_len=6, pred_len=PRED_LEN, accel=1.5)
    model = _model(seed=1, dropout=0.0)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    # winner-takes-all warm-up, then the mixture NLL
    losses = {warmup: optimiser_losses(model, batch, opt, warmup=warmup) for warmup in (True, False)}
    wta, nll = losses[True], losses[False]
    assert wta[-1] < 0.7 * wta[0], wta
    assert nll[-1] < nll[0] - 1.0, nll
    bandwidth = model.encoder_cell.wx.layers[0].bandwidth
    assert bandwidth is not None and bandwidth.item() != 20.0  # the edge bandwidth is learnt


def test_lone_agent_and_single_observed_step(scene):
    g = torch.Generator().manual_seed(0)
    batch = Batch.from_data_list([scene(n_nodes=1, obs_len=1, pred_len=PRED_LEN, generator=g)])
    assert batch.edge_index.shape[1] == 0
    pred = _model()(batch)
    assert pred.mode_mean.shape == (1, K, PRED_LEN, 2) and torch.isfinite(pred.mode_cov).all()


def test_bad_settings_and_data_are_rejected(scene_batch):
    bad = ({"n_modes": 0}, {"dt": 0.0}, {"hidden": 0}, {"dropout": 1.0}, {"edge_bandwidth": -1.0}, {"u_limit": 0.0})
    for kw in bad:
        with pytest.raises(ConfigError):
            _model(**kw)
    batch = scene_batch(1, seed=0, obs_len=5, pred_len=PRED_LEN)
    batch.obs_mask[0, -1] = False
    with pytest.raises(DataError):
        _model()(batch)
    assert _model().encoder_cell.wx.layers[0].bandwidth.item() == pytest.approx(20.0)


def test_an_untrained_model_starts_near_constant_velocity(scene_batch):
    """At highway speed the reference code's init of ``f`` put the untrained roll-out metres off constant
    velocity; ``ode_init_gain`` (default 0.01) starts MTP-GO where the other learned rows start."""
    batch = scene_batch(2, seed=3, obs_len=6, pred_len=PRED_LEN)
    batch.x[..., 2] += 37.0  # every agent at highway speed along x
    cv = batch.x[:, -1, None, None, :2] + 0.2 * torch.arange(1, PRED_LEN + 1)[None, None, :, None] * batch.x[:, -1, None, None, 2:4]
    off = {gain: (_model(seed=4, ode_init_gain=gain).eval()(batch).mode_mean - cv).norm(dim=-1).amax().item()
           for gain in (0.01, 1.0)}
    assert off[0.01] < 0.02 < 0.2 < off[1.0]
    with pytest.raises(ConfigError, match="ode_init_gain=0"):
        _model(ode_init_gain=0.0)
