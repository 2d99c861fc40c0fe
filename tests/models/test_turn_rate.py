"""The kinematic dynamics' turn-rate term (``dynamics.max_turn_rate``): hand-computed turns, Jacobian, stability."""
import math

import pytest
import torch
from torch.func import jacrev, vmap

from trajpred.errors import ConfigError
from trajpred.models.dynamics import LinearSSMDynamics

DT = 0.2


def _dyn(d_u=3, max_turn_rate=2.0, damping=None, seed=0):
    torch.manual_seed(seed)
    dyn = LinearSSMDynamics(control_dim=d_u, structure="kinematic", max_turn_rate=max_turn_rate,
                            damping_init=damping).double()
    return dyn


def _states(n=7, d_u=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    s = torch.randn(n, 4, generator=g, dtype=torch.float64) * torch.tensor([30.0, 5.0, 10.0, 2.0], dtype=torch.float64)
    return s, torch.randn(n, d_u, generator=g, dtype=torch.float64)


def test_without_a_turn_it_is_the_kinematic_step():
    turning, plain = _dyn(damping=0.7), _dyn(max_turn_rate=None, damping=0.7)
    plain.load_state_dict({k: v for k, v in turning.state_dict().items() if k != "turn"})
    s, u = _states()
    torch.testing.assert_close(turning.step(s, u, DT), plain.step(s, u, DT), rtol=0, atol=1e-13)
    torch.testing.assert_close(turning.jacobian(s, u, DT), plain.jacobian(s, u, DT), rtol=0, atol=1e-15)


def test_a_constant_control_drives_a_circle_at_constant_speed():
    dyn = _dyn(d_u=2)
    with torch.no_grad():
        dyn.B.zero_()
        dyn.raw_damping.fill_(-60.0)  # softplus: 1e-26 1/s, no damping
        dyn.turn.copy_(torch.tensor([2 * math.atanh(0.25), 0.0], dtype=torch.float64))  # 2 tanh(x / 2) = 0.5 rad/s
    s = torch.tensor([[0.0, 0.0, 10.0, 0.0]], dtype=torch.float64)
    u = torch.tensor([[1.0, -3.0]], dtype=torch.float64)
    theta = 0.5 * DT
    px = py = 0.0
    for k in range(1, 31):
        # by hand: v_j = 10 (cos j theta, sin j theta); p_k = dt sum_{j<k} v_j
        px += DT * 10.0 * math.cos((k - 1) * theta)
        py += DT * 10.0 * math.sin((k - 1) * theta)
        s = dyn.step(s, u, DT)
        expected = [px, py, 10.0 * math.cos(k * theta), 10.0 * math.sin(k * theta)]
        torch.testing.assert_close(s[0], torch.tensor(expected, dtype=torch.float64), rtol=0, atol=1e-10)
    assert abs(float(s[0, 2:].detach().norm()) - 10.0) < 1e-10


def test_jacobian_equals_autograd_of_the_step():
    dyn = _dyn(damping=1.3)
    with torch.no_grad():
        dyn.turn.copy_(torch.tensor([0.8, -1.5, 0.4], dtype=torch.float64))
    s, u = _states()
    auto = vmap(jacrev(lambda s1, u1: dyn.step(s1[None], u1[None], DT)[0]))(s, u)
    s_next, F = dyn.step_and_jacobian(s, u, DT)
    torch.testing.assert_close(F, auto, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(s_next, dyn.step(s, u, DT))
    # the turn angle is bounded: at most max_turn_rate * dt whatever the readout
    assert float(dyn.turn_angle(u * 1e6, DT).detach().abs().max()) <= 2.0 * DT + 1e-12


def test_the_turn_never_adds_speed():
    """With B = 0 and any turn weights the speed cannot grow: |eigenvalues| = |1 - d dt| <= 1."""
    dyn = _dyn(damping=0.4)
    with torch.no_grad():
        dyn.B.zero_()
        dyn.turn.normal_(0.0, 50.0)
    s, u = _states(n=50)
    for _ in range(200):
        s_next = dyn.step(s, u * 10, DT)
        assert bool((s_next[:, 2:].norm(dim=-1) <= s[:, 2:].norm(dim=-1) + 1e-12).all())
        s = s_next


@pytest.mark.parametrize("kwargs", [
    {"structure": "free", "max_turn_rate": 1.0},
    {"structure": "kinematic", "integrator": "heun", "max_turn_rate": 1.0},
    {"structure": "kinematic", "max_turn_rate": 0.0},
])
def test_bad_settings_are_config_errors(kwargs):
    with pytest.raises(ConfigError, match="dynamics.max_turn_rate"):
        LinearSSMDynamics(control_dim=3, **kwargs)


def test_needs_a_fixed_frame_velocity():
    from functools import partial

    from trajpred.models.control_decoder import NoGraphControlDecoder
    from trajpred.models.encoders import SingleMambaEncoder
    from trajpred.models.proposed import ProposedModel

    with pytest.raises(ConfigError, match="max_turn_rate needs model.comoving=false"):
        ProposedModel(encoder=partial(SingleMambaEncoder, hidden=8), decoder=NoGraphControlDecoder,
                      dynamics=partial(LinearSSMDynamics, structure="kinematic", max_turn_rate=1.0),
                      pred_len=3, dt=DT, relative_state=True, comoving=True)
