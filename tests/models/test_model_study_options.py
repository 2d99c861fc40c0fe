"""The model-study options of the proposed model: translation invariance, stability by
construction, the kinematic state matrix and the NLL + point loss."""
from __future__ import annotations

import functools
import math
import itertools

import pytest
import torch

from support.batches import translated
from support.training import optimiser_losses
from trajpred.models.control_decoder import GraphControlDecoder, NoGraphControlDecoder
from trajpred.models.dynamics import KoopmanDynamics, LinearSSMDynamics
from trajpred.models.encoders import MixedMambaEncoder, SingleMambaEncoder
from trajpred.models.losses import masked_gaussian_nll, masked_mse, prediction_loss
from trajpred.contract import Prediction
from trajpred.models.proposed import ProposedModel

ENCODERS = {"single": SingleMambaEncoder, "mixed": MixedMambaEncoder}
DECODERS = {"graph": GraphControlDecoder, "nograph": NoGraphControlDecoder}


def invariant_model(enc: str, dec: str, dyn: str, *, pred_len: int = 6, seed: int = 0, stable: bool = True,
                    structure: str = "kinematic") -> ProposedModel:
    torch.manual_seed(seed)
    enc_kw = dict(hidden=16, heads=2, relative=True) | ({"n_layers": 1} if enc == "single" else {})
    dec_kw = dict(hidden=16, stable=stable) | ({"heads": 2} if dec == "graph" else {})
    dynamics = (functools.partial(LinearSSMDynamics, structure=structure) if dyn == "ssm"
                else functools.partial(KoopmanDynamics, hidden=16, n_observables=8))
    return ProposedModel(encoder=functools.partial(ENCODERS[enc], **enc_kw),
                         decoder=functools.partial(DECODERS[dec], **dec_kw), dynamics=dynamics,
                         pred_len=pred_len, dt=0.2, control_dim=8, relative_state=True)


@pytest.mark.parametrize("enc,dec,dyn", list(itertools.product(ENCODERS, DECODERS, ("ssm", "koopman"))))
def test_invariant_options_make_predictions_follow_a_translated_scene(enc, dec, dyn, scene_batch):
    model = invariant_model(enc, dec, dyn).eval()
    batch = scene_batch(3, seed=1)
    shift = torch.tensor([137.0, -58.5])
    with torch.no_grad():
        base, moved = model(batch), model(translated(batch, shift))
    torch.testing.assert_close(moved.mean - shift, base.mean, atol=1e-4, rtol=0)
    torch.testing.assert_close(moved.cov, base.cov, atol=1e-5, rtol=1e-4)


def test_paper_literal_model_is_not_translation_invariant(scene_batch):
    """The check above can fail: the paper's sample-frame states and inputs move the prediction."""
    torch.manual_seed(0)
    model = ProposedModel(encoder=functools.partial(SingleMambaEncoder, hidden=16, heads=2, n_layers=1),
                          decoder=functools.partial(NoGraphControlDecoder, hidden=16),
                          dynamics=LinearSSMDynamics, pred_len=6, dt=0.2, control_dim=8).eval()
    with torch.no_grad():
        model.dynamics.A.add_(torch.randn(4, 4) * 0.05)  # a trained A reads positions
    batch = scene_batch(3, seed=1)
    shift = torch.tensor([137.0, -58.5])
    with torch.no_grad():
        gap = (model(translated(batch, shift)).mean - shift - model(batch).mean).abs().max()
    assert gap > 1e-2


def test_kinematic_state_matrix_is_stable_and_never_reads_positions():
    dyn = LinearSSMDynamics(control_dim=4, structure="kinematic")
    dt = 0.4
    torch.testing.assert_close(dyn.system_matrix(dt)[:, :2], torch.zeros(4, 2))
    torch.testing.assert_close(dyn.system_matrix(dt)[:2, 2:], torch.eye(2))
    for raw in (-20.0, 0.0, 3.0, 50.0):  # damping from ~0 to far past the cap 2/dt
        with torch.no_grad():
            dyn.raw_damping.fill_(raw)
        eig = torch.linalg.eigvals(torch.eye(4) + dyn.system_matrix(dt) * dt)
        assert eig.abs().max() <= 1.0 + 1e-6
    with torch.no_grad():
        dyn.raw_damping.copy_(torch.tensor([0.0, 1.0]))
    d = torch.nn.functional.softplus(torch.tensor([0.0, 1.0]))
    s, u = torch.tensor([[1.0, 2.0, 3.0, -4.0]]), torch.zeros(1, 4)
    expected = torch.tensor([[1.0 + 3.0 * dt, 2.0 - 4.0 * dt, 3.0 * (1 - d[0] * dt), -4.0 * (1 - d[1] * dt)]])
    torch.testing.assert_close(dyn.step(s, u, dt), expected)
    with pytest.raises(Exception, match="dynamics.structure='wrong'"):
        LinearSSMDynamics(control_dim=4, structure="wrong")


@pytest.mark.parametrize("dec", list(DECODERS))
def test_stable_control_transition_has_spectral_radius_at_most_one(dec):
    kw = {"heads": 2} if dec == "graph" else {}
    decoder = DECODERS[dec](control_dim=6, hidden=8, stable=True, **kw)
    with torch.no_grad():
        decoder.A3.copy_(torch.randn(6, 6) * 3.0)
    assert torch.linalg.eigvals(decoder.transition()).abs().max() <= 1.0 + 1e-5
    assert torch.linalg.matrix_norm(decoder.transition(), ord=2) <= 1.0 + 1e-5
    with torch.no_grad():  # inside the unit ball the matrix is used as it is
        decoder.A3.copy_(torch.eye(6) * 0.5)
    torch.testing.assert_close(decoder.transition(), torch.eye(6) * 0.5)
    free = DECODERS[dec](control_dim=6, hidden=8, **kw)
    assert free.transition() is free.A3


@pytest.mark.parametrize("dec", list(DECODERS))
def test_trained_stable_model_rolls_out_200_steps_finite_and_spd(dec, scene_batch):
    batch = scene_batch(4, seed=2)
    model = invariant_model("single", dec, "ssm")
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)
    losses = optimiser_losses(model, batch, opt, steps=20, clip=5.0)
    assert losses[-1] < losses[0]
    with torch.no_grad():  # the worst a training run could do to the control evolution
        model.decoder.A3.mul_(4.0)
        model.decoder.B3.mul_(4.0)
    long = invariant_model("single", dec, "ssm", pred_len=200)
    long.load_state_dict(model.state_dict())
    with torch.no_grad():
        pred = long.eval()(batch)
    assert torch.isfinite(pred.mean).all() and torch.isfinite(pred.cov).all()
    assert torch.linalg.eigvalsh(pred.extras["P"]).min() > 0
    u = pred.extras["u"].norm(dim=-1)
    # |u_t| <= |u_0| + t * ||B3|| * sqrt(g_dim): at most linear growth.
    bound = u[:, :1] + torch.arange(200) * torch.linalg.matrix_norm(long.decoder.B3, ord=2) * long.decoder.B3.shape[1] ** 0.5
    assert (u <= bound + 1e-3).all()


def test_point_weight_adds_the_point_loss_to_the_nll():
    torch.manual_seed(0)
    mean = torch.randn(3, 4, 2)
    cov = torch.eye(2).expand(3, 4, 2, 2) * 0.5
    pred = Prediction(mean=mean, cov=cov)
    target = torch.randn(3, 4, 6)
    mask = torch.ones(3, 4, dtype=torch.bool)
    mask[0, 2:] = False
    err = (mean - target[..., :2])[mask].double()
    nll = (torch.log(torch.tensor(2 * torch.pi * 0.5, dtype=torch.float64)) + err.pow(2).sum(-1) / (2 * 0.5)).mean()
    torch.testing.assert_close(masked_gaussian_nll(pred, target, mask).double(), nll, rtol=1e-5, atol=1e-6)
    both = prediction_loss(pred, target, mask, warmup=False, point_weight=2.5)
    torch.testing.assert_close(both, masked_gaussian_nll(pred, target, mask) + 2.5 * masked_mse(pred, target, mask))
    assert prediction_loss(pred, target, mask, warmup=False) == masked_gaussian_nll(pred, target, mask)


# ---------------------------------------------------------------- integrators


def _taylor_exp(m: torch.Tensor, order: int) -> torch.Tensor:
    out, term = torch.eye(m.shape[0], dtype=m.dtype), torch.eye(m.shape[0], dtype=m.dtype)
    for k in range(1, order + 1):
        term = term @ m / k
        out = out + term
    return out


@pytest.mark.parametrize("method,order", [("euler", 1), ("heun", 2), ("rk4", 4)])
def test_linear_integrators_match_float64_references(method: str, order: int):
    """A damped oscillator s' = A s + b: each step equals the Taylor polynomial of the exact flow,
    its Jacobian the one of exp(hA), and the global error over 1 s falls with the method's order."""
    dyn = LinearSSMDynamics(control_dim=2, integrator=method).double()
    a = torch.tensor([[0, 0, 1, 0], [0, 0, 0, 1], [-4.0, 0, -0.3, 0], [0, -1.0, 0, -0.2]], dtype=torch.float64)
    with torch.no_grad():
        dyn.A.copy_(a)
        dyn.B.copy_(torch.tensor([[0, 0], [0, 0], [1.0, 0], [0, 1.0]], dtype=torch.float64))
    s0 = torch.tensor([[1.0, -0.5, 0.2, 0.7]], dtype=torch.float64)
    u = torch.tensor([[0.3, -0.1]], dtype=torch.float64)
    b = u @ dyn.B.T
    h = 0.1
    # s(h) = exp(hA) s0 + (sum_k h^k A^(k-1)/k!) b; the integrator truncates both at its order.
    series = sum(torch.linalg.matrix_power(a, k - 1) * h**k / math.factorial(k) for k in range(1, order + 1))
    expected = s0 @ _taylor_exp(a * h, order).T + b @ series.T
    torch.testing.assert_close(dyn.step(s0, u, h), expected, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(dyn.jacobian(s0, u, h)[0], _taylor_exp(a * h, order), rtol=1e-12, atol=1e-12)
    jac = torch.autograd.functional.jacobian(lambda x: dyn.step(x, u, h), s0)[0, :, 0]
    torch.testing.assert_close(dyn.jacobian(s0, u, h)[0], jac, rtol=1e-10, atol=1e-12)

    def global_error(steps: int) -> float:
        s = s0
        for _ in range(steps):
            s = dyn.step(s, u, 1.0 / steps)
        exact = s0 @ torch.linalg.matrix_exp(a).T + b @ (torch.linalg.solve(a, torch.linalg.matrix_exp(a) - torch.eye(4, dtype=a.dtype))).T
        return float((s - exact).abs().max().detach())

    ratio = global_error(10) / global_error(20)
    assert ratio == pytest.approx(2.0**order, rel=0.15)


@pytest.mark.parametrize("method", ["euler", "heun", "rk4"])
def test_koopman_integrators_and_their_jacobians(method: str):
    torch.manual_seed(0)
    dyn = KoopmanDynamics(control_dim=3, hidden=8, n_observables=4, integrator=method).double()
    s = torch.randn(5, 4, dtype=torch.float64)
    u = torch.randn(5, 3, dtype=torch.float64)
    h = 0.2
    f = dyn.derivative
    k1 = f(s, u)
    if method == "euler":
        expected = s + h * k1
    elif method == "heun":
        expected = s + h / 2 * (k1 + f(s + h * k1, u))
    else:
        k2 = f(s + h / 2 * k1, u)
        k3 = f(s + h / 2 * k2, u)
        expected = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(s + h * k3, u))
    s_next, jac = dyn.step_and_jacobian(s, u, h)
    torch.testing.assert_close(s_next, expected, rtol=1e-12, atol=1e-12)
    for i in range(5):
        ref = torch.autograd.functional.jacobian(lambda x: dyn.step(x, u[i], h), s[i])
        torch.testing.assert_close(jac[i], ref, rtol=1e-10, atol=1e-12)
    with pytest.raises(Exception, match="dynamics.integrator='leapfrog'"):
        KoopmanDynamics(control_dim=3, integrator="leapfrog")


def _comoving_pair(scene_batch, *, damping_init=None):
    """The same weights in the relative frame and in the co-moving frame, float64."""
    models = []
    for comoving in (False, True):
        torch.manual_seed(3)
        m = ProposedModel(
            encoder=functools.partial(MixedMambaEncoder, hidden=16, heads=2, relative=True),
            decoder=functools.partial(GraphControlDecoder, hidden=16, heads=2, stable=True),
            dynamics=functools.partial(LinearSSMDynamics, structure="kinematic", damping_init=damping_init),
            pred_len=8, dt=0.2, control_dim=8, relative_state=True, comoving=comoving,
        ).double()
        models.append(m)
    batch = scene_batch(2, seed=5)
    for key in ("x", "y", "static", "edge_attr"):
        batch[key] = batch[key].double()
    return models, batch


def test_comoving_frame_without_damping_is_the_same_model(scene_batch):
    # The double integrator is Galilean invariant: shifting the frame by p0 + v0 t changes nothing.
    (rel, com), batch = _comoving_pair(scene_batch)
    for m in (rel, com):
        m.dynamics.raw_damping.data.fill_(-80.0)  # damping ~ 0
    a, b = rel(batch), com(batch)
    assert torch.allclose(a.mean, b.mean, atol=1e-10, rtol=0)
    assert torch.allclose(a.cov, b.cov, atol=1e-12, rtol=0)


def test_comoving_damping_relaxes_towards_constant_velocity_not_rest(scene_batch):
    # With B = 0 the control does nothing: the co-moving model is exactly CV, while the same damping in the
    # relative frame decays the velocity to rest, v_k = (1 - d dt)^k v_0 (Euler), hand-computed below.
    (rel, com), batch = _comoving_pair(scene_batch, damping_init=2.0)
    for m in (rel, com):
        m.dynamics.B.data.zero_()
    p0, v0 = batch.x[:, -1, :2], batch.x[:, -1, 2:4]
    steps = torch.arange(1, 9, dtype=torch.float64)[None, :, None]
    cv = p0[:, None] + steps * 0.2 * v0[:, None]
    assert torch.allclose(com(batch).mean, cv, atol=1e-10, rtol=0)
    d = com.dynamics.damping
    assert d.tolist() == pytest.approx([2.0, 2.0], abs=1e-6)  # initialised in float32, then cast
    decay = 1.0 - d * 0.2  # velocity factor per step, per axis
    # p_k = p0 + dt v0 (1 + r + ... + r^(k-1)) = p0 + dt v0 (1 - r^k) / (1 - r)
    damped = p0[:, None] + 0.2 * v0[:, None] * (1 - decay**steps) / (1 - decay)
    assert torch.allclose(rel(batch).mean, damped, atol=1e-10, rtol=0)


def test_comoving_needs_relative_state_and_damping_init_needs_kinematic():
    from trajpred.errors import ConfigError

    with pytest.raises(ConfigError, match="model.comoving=true needs model.relative_state=true"):
        ProposedModel(encoder=functools.partial(SingleMambaEncoder, hidden=8, heads=1),
                      decoder=functools.partial(NoGraphControlDecoder, hidden=8),
                      dynamics=LinearSSMDynamics, pred_len=2, dt=0.2, control_dim=4, comoving=True)
    for kwargs in (dict(structure="free", damping_init=1.0), dict(structure="kinematic", damping_init=0.0),
                   dict(structure="kinematic", damping_init=float("nan"))):
        with pytest.raises(ConfigError, match="dynamics.damping_init"):
            LinearSSMDynamics(control_dim=4, **kwargs)


def test_velocity_command_step_by_hand():
    # v' = Bv u replaces the velocity, p' = p + dt v'; the step matrix keeps the position only.
    dyn = LinearSSMDynamics(control_dim=2, structure="velocity").double()
    dyn.B.data = torch.tensor([[1.0, 2.0], [0.0, -1.0]], dtype=torch.float64)
    s = torch.tensor([[1.0, 2.0, 3.0, 4.0]], dtype=torch.float64)
    u = torch.tensor([[0.5, -1.0]], dtype=torch.float64)
    s_next, jac = dyn.step_and_jacobian(s, u, 0.25)
    # v' = (0.5 - 2, 1) = (-1.5, 1); p' = (1 - 0.375, 2 + 0.25)
    torch.testing.assert_close(s_next, torch.tensor([[0.625, 2.25, -1.5, 1.0]], dtype=torch.float64), rtol=0, atol=1e-15)
    ref = torch.autograd.functional.jacobian(lambda x: dyn.step(x[None], u, 0.25)[0], s[0])
    torch.testing.assert_close(jac[0], ref, rtol=0, atol=0)
    assert jac[0].diagonal().tolist() == [1.0, 1.0, 0.0, 0.0]
    assert set(dyn.matrices()) == {"Bv"}


def test_velocity_command_model_is_seq2seq_parameterisation(scene_batch):
    # In the co-moving frame: p_k = p0 + dt sum_{j<=k} (v0 + Bv u_{j-1}), with u the control driving each step.
    torch.manual_seed(4)
    model = ProposedModel(
        encoder=functools.partial(MixedMambaEncoder, hidden=16, heads=2, relative=True),
        decoder=functools.partial(GraphControlDecoder, hidden=16, heads=2, stable=True),
        dynamics=functools.partial(LinearSSMDynamics, structure="velocity"),
        pred_len=7, dt=0.2, control_dim=8, relative_state=True, comoving=True,
    ).double()
    batch = scene_batch(2, seed=6)
    for key in ("x", "y", "static", "edge_attr"):
        batch[key] = batch[key].double()
    pred = model(batch)
    p0, v0 = batch.x[:, -1, :2], batch.x[:, -1, 2:4]
    vel = v0[:, None] + pred.extras["u"] @ model.dynamics.B.T  # [A, T, 2]
    expected = p0[:, None] + 0.2 * vel.cumsum(dim=1)
    torch.testing.assert_close(pred.mean, expected, rtol=0, atol=1e-12)
    torch.testing.assert_close(pred.extras["state"][..., 2:], vel, rtol=0, atol=1e-12)
    # the position covariance is a sum of the process noises' position blocks (the velocity is commanded)
    q_pos = pred.extras["Q"][..., :2, :2].cumsum(dim=1)
    torch.testing.assert_close(pred.cov, q_pos + model.p0 * torch.eye(2, dtype=torch.float64), rtol=1e-10, atol=1e-14)


def test_velocity_command_needs_comoving_frame_and_euler():
    from trajpred.errors import ConfigError

    with pytest.raises(ConfigError, match="dynamics.structure=velocity needs model.comoving=true"):
        ProposedModel(encoder=functools.partial(SingleMambaEncoder, hidden=8, heads=1),
                      decoder=functools.partial(NoGraphControlDecoder, hidden=8),
                      dynamics=functools.partial(LinearSSMDynamics, structure="velocity"),
                      pred_len=2, dt=0.2, control_dim=4, relative_state=True)
    with pytest.raises(ConfigError, match="dynamics.integrator='heun' with dynamics.structure=velocity"):
        LinearSSMDynamics(control_dim=4, structure="velocity", integrator="heun")
    with pytest.raises(ConfigError, match="dynamics.damping_init"):
        LinearSSMDynamics(control_dim=4, structure="velocity", damping_init=1.0)


def _context_model(context_dim: int, dec: str = "graph") -> ProposedModel:
    torch.manual_seed(3)
    dec_kw = dict(hidden=16, stable=True) | ({"heads": 2} if dec == "graph" else {})
    return ProposedModel(encoder=functools.partial(MixedMambaEncoder, hidden=16, heads=2, relative=True),
                         decoder=functools.partial(DECODERS[dec], **dec_kw),
                         dynamics=functools.partial(LinearSSMDynamics, structure="kinematic"),
                         pred_len=6, dt=0.2, control_dim=8, relative_state=True, context_dim=context_dim).double()


def _double(batch):
    for key in ("x", "y", "static", "edge_attr"):
        batch[key] = batch[key].double()
    return batch


@pytest.mark.parametrize("dec", list(DECODERS))
def test_a_context_the_decoder_ignores_is_the_paper_decoder(dec, scene_batch):
    """With the context's head rows and MLP(u) columns zero, the model is the context-free one, to 1e-12."""
    plain, ctx = _context_model(0, dec), _context_model(5, dec)
    state = plain.state_dict()
    with torch.no_grad():
        for name, p in ctx.named_parameters():
            src = state[name]
            p.zero_()
            p[tuple(slice(0, n) for n in src.shape)] = src  # head rows 8.. and MLP(u) columns 8.. stay 0
    batch = _double(scene_batch(3, seed=4))
    a, b = plain(batch), ctx(batch)
    torch.testing.assert_close(b.mean, a.mean, rtol=0, atol=1e-12)
    torch.testing.assert_close(b.cov, a.cov, rtol=0, atol=1e-12)


@pytest.mark.parametrize("dec", list(DECODERS))
def test_the_context_moves_the_rollout_from_the_second_step(dec, scene_batch):
    """u_1 is the first control the context reaches; under Euler (B has position rows) it moves p_2, not p_1."""
    model = _context_model(5, dec)
    batch = _double(scene_batch(3, seed=5))
    base = model(batch)
    with torch.no_grad():
        model.decoder.mlp_u[0].weight[:, 8:] += 0.5  # only what the context feeds
    moved = model(batch)
    torch.testing.assert_close(moved.mean[:, :1], base.mean[:, :1], rtol=0, atol=1e-12)
    assert (moved.mean[:, 1:] - base.mean[:, 1:]).abs().amax(dim=(1, 2)).min() > 1e-9


def test_context_model_is_translation_invariant(scene_batch):
    model = _context_model(5).float().eval()
    batch = scene_batch(3, seed=1)
    shift = torch.tensor([137.0, -58.5])
    with torch.no_grad():
        base, moved = model(batch), model(translated(batch, shift))
    torch.testing.assert_close(moved.mean - shift, base.mean, atol=1e-4, rtol=0)


def test_context_dim_errors():
    from trajpred.errors import ConfigError

    with pytest.raises(ConfigError, match="model.context_dim=-1: expected a number >= 0"):
        _context_model(-1)
    decoder = NoGraphControlDecoder(control_dim=4, hidden=8, context_dim=3)
    s, u = torch.zeros(2, 4), torch.zeros(2, 4)
    with pytest.raises(ValueError, match="context_dim=3 got context None"):
        decoder(s, u, s_ref=s, edge_index=torch.zeros(2, 0, dtype=torch.long))
    assert decoder(s, u, s_ref=s, edge_index=torch.zeros(2, 0, dtype=torch.long), context=torch.ones(2, 3)).shape == (2, 4)
