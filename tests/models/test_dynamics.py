import pytest
import torch
from torch.func import jacrev, vmap

from trajpred.models.dynamics import KoopmanDynamics, LinearSSMDynamics, double_integrator

DT = 0.2


def _states(n=6, d_u=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    s = torch.randn(n, 4, generator=g, dtype=torch.float64) * torch.tensor([30.0, 5.0, 10.0, 2.0], dtype=torch.float64)
    u = torch.randn(n, d_u, generator=g, dtype=torch.float64)
    return s, u


def test_ssm_init_is_double_integrator_and_b_drives_acceleration():
    torch.manual_seed(0)
    dyn = LinearSSMDynamics(control_dim=16)
    torch.testing.assert_close(dyn.A.detach(), double_integrator())
    b = dyn.B.detach()
    assert b[2:].abs().mean() > 5 * b[:2].abs().mean()
    assert set(dyn.matrices()) == {"A", "B"}


def test_double_integrator_zero_control_is_constant_velocity():
    dyn = LinearSSMDynamics(control_dim=3).double()
    s0 = torch.tensor([[1.5, -2.0, 12.3, 0.7], [0.0, 0.0, -3.0, 4.0]], dtype=torch.float64)
    u = torch.zeros(2, 3, dtype=torch.float64)
    s = s0
    for k in range(1, 26):
        s = dyn.step(s, u, DT)
        torch.testing.assert_close(s[:, 2:], s0[:, 2:], rtol=0, atol=0)  # velocity exactly unchanged
        torch.testing.assert_close(s[:, :2], s0[:, :2] + k * DT * s0[:, 2:], rtol=0, atol=1e-12)


def test_ssm_analytic_jacobian_equals_autograd():
    torch.manual_seed(0)
    dyn = LinearSSMDynamics(control_dim=5).double()
    with torch.no_grad():
        dyn.A.add_(torch.randn(4, 4, dtype=torch.float64) * 0.3)  # not just the init structure
    s, u = _states()
    auto = vmap(jacrev(lambda s1, u1: dyn.step(s1, u1, DT)))(s, u)
    torch.testing.assert_close(dyn.jacobian(s, u, DT), auto)
    s_next, F = dyn.step_and_jacobian(s, u, DT)
    torch.testing.assert_close(s_next, dyn.step(s, u, DT))
    torch.testing.assert_close(F, auto)


@pytest.mark.parametrize("position_invariant", [True, False])
def test_koopman_jacobian_equals_central_differences(position_invariant):
    torch.manual_seed(0)
    dyn = KoopmanDynamics(control_dim=5, n_observables=6, hidden=8, position_invariant=position_invariant).double()
    with torch.no_grad():  # make the observables matter
        dyn.A1.add_(torch.randn_like(dyn.A1) * 0.5)
    s, u = _states()
    F = dyn.jacobian(s, u, DT)
    eps = 1e-6
    fd = torch.empty_like(F)
    for j in range(4):
        e = torch.zeros(4, dtype=torch.float64)
        e[j] = eps
        fd[:, :, j] = (dyn.step(s + e, u, DT) - dyn.step(s - e, u, DT)) / (2 * eps)
    torch.testing.assert_close(F, fd, rtol=1e-7, atol=1e-8)
    assert (F - torch.eye(4, dtype=torch.float64) - DT * dyn.A1[:4, :4]).abs().amax() > 1e-4  # nonlinear part present
    s_next, F2 = dyn.step_and_jacobian(s, u, DT)
    torch.testing.assert_close(s_next, dyn.step(s, u, DT))
    torch.testing.assert_close(F2, F)


def test_koopman_jacobian_is_differentiable_in_parameters():
    torch.manual_seed(0)
    dyn = KoopmanDynamics(control_dim=5, n_observables=6, hidden=8).double()
    s, u = _states()
    dyn.jacobian(s, u, DT).pow(2).sum().backward()
    assert dyn.A1.grad is not None and dyn.A1.grad.abs().sum() > 0
    assert dyn.mlp[0].weight.grad is not None and dyn.mlp[0].weight.grad.abs().sum() > 0


def test_koopman_structure():
    torch.manual_seed(0)
    dyn = KoopmanDynamics(control_dim=5, n_observables=6, hidden=8).double()
    m = dyn.matrices()
    assert m["A1"].shape == (10, 10) and m["B1"].shape == (10, 5) and m["C"].shape == (4, 10)
    torch.testing.assert_close(m["A1"][:4, :4].detach(), double_integrator().double())
    s, u = _states()
    phi = dyn.observables(s)
    torch.testing.assert_close(phi[:, :4], s)  # C phi(s) = s: the truncation decoder
    # position-invariant observables: translating the scene translates the prediction
    shift = torch.tensor([100.0, -40.0, 0.0, 0.0], dtype=torch.float64)
    torch.testing.assert_close(dyn.step(s + shift, u, DT), dyn.step(s, u, DT) + shift)
