import pytest
import torch

from trajpred.models.control_decoder import GraphControlDecoder, NoGraphControlDecoder
from trajpred.models.dynamics import KoopmanDynamics, LinearSSMDynamics
from trajpred.models import cpu_kernels
from trajpred.models.ekf import covariance_rollout, ekf_predict, initial_covariance, position_covariance


def test_ekf_uses_f_p_ft():
    F = torch.tensor([[[1.0, 0.5], [0.0, 1.0]]], dtype=torch.float64)
    P = torch.tensor([[[2.0, 0.3], [0.3, 1.0]]], dtype=torch.float64)
    Q = torch.eye(2, dtype=torch.float64)[None] * 0.1
    torch.testing.assert_close(ekf_predict(P, F, Q), F @ P @ F.mT + Q)
    assert (ekf_predict(P, F, Q) - (F.mT @ P @ F + Q)).abs().amax() > 0.1  # not the paper's typo
    P0 = initial_covariance(3, p0=1e-5, dtype=torch.float64)
    torch.testing.assert_close(P0, 1e-5 * torch.eye(4, dtype=torch.float64).expand(3, 4, 4))
    assert position_covariance(P0).shape == (3, 2, 2)


@pytest.mark.parametrize("dyn_cls", [LinearSSMDynamics, KoopmanDynamics])
@pytest.mark.parametrize("dec_cls", [GraphControlDecoder, NoGraphControlDecoder])
def test_covariance_stays_spd_over_25_steps(dyn_cls, dec_cls):
    torch.manual_seed(0)
    n, d_u = 7, 6
    dec = dec_cls(control_dim=d_u, hidden=8, **({"heads": 2} if dec_cls is GraphControlDecoder else {}))
    dyn = dyn_cls(control_dim=d_u)
    with torch.no_grad():  # random, non-trivial dynamics
        for p in dyn.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    s = torch.randn(n, 4) * torch.tensor([20.0, 3.0, 10.0, 1.0])
    s_ref = s.clone()
    u = torch.randn(n, d_u) * 3.0
    edges = torch.tensor([[0, 1, 1, 2, 3, 4], [1, 0, 2, 1, 4, 3]])
    P = initial_covariance(n)
    for _ in range(25):
        Q = dec.process_noise(u)
        assert torch.equal(Q, Q.mT)
        assert torch.linalg.eigvalsh(Q).min() >= dec.q_floor * 0.999
        s_next, F = dyn.step_and_jacobian(s, u, 0.2)
        P = ekf_predict(P, F, Q)
        assert torch.equal(P, P.mT)  # exactly symmetric
        assert torch.linalg.eigvalsh(P.double()).min() > 0
        assert torch.linalg.cholesky_ex(position_covariance(P)).info.eq(0).all()
        u = dec(s, u, s_ref=s_ref, edge_index=edges)
        assert u.shape == (n, d_u) and torch.isfinite(u).all()
        s = s_next


def test_decoder_init_and_matrices():
    torch.manual_seed(0)
    dec = NoGraphControlDecoder(control_dim=5, hidden=8, noise_init_std=0.1)
    m = dec.matrices()
    torch.testing.assert_close(m["A3"].detach(), torch.eye(5))
    assert m["B3"].shape == (5, 8) and m["B3"].abs().max() < 0.5
    Q = dec.process_noise(torch.zeros(2, 5))
    torch.testing.assert_close(Q, (0.01 + dec.q_floor) * torch.eye(4).expand(2, 4, 4), rtol=1e-5, atol=1e-7)
    assert GraphControlDecoder(control_dim=5, hidden=8, heads=2).matrices()["B3"].shape == (5, 16)


def test_process_noise_is_the_lower_triangular_factor_of_the_noise_head():
    """Q = L L^T + q I with L's 10 entries from the noise head, row by row, softplus on the diagonal."""
    torch.manual_seed(0)
    dec = NoGraphControlDecoder(control_dim=3, hidden=8).double()
    with torch.no_grad():
        dec.noise.weight.normal_()
    u = torch.randn(7, 3, dtype=torch.float64)
    raw = dec.noise(u)
    L = torch.zeros(7, 4, 4, dtype=torch.float64)
    k = 0
    for i in range(4):
        for j in range(i + 1):
            L[:, i, j] = torch.nn.functional.softplus(raw[:, k]) if i == j else raw[:, k]
            k += 1
    expected = L @ L.mT + dec.q_floor * torch.eye(4, dtype=torch.float64)
    # (the softplus of a strided column may differ from the vectorised one in the last bit)
    torch.testing.assert_close(dec.process_noise(u), expected, rtol=1e-14, atol=1e-15)


def test_graph_decoder_uses_only_given_edges():
    """Agents of separate graph components do not influence each other; the nograph decoder is per agent."""
    torch.manual_seed(0)
    dec = GraphControlDecoder(control_dim=4, hidden=8, heads=2).double()
    s = torch.randn(5, 4, dtype=torch.float64) * 5
    u = torch.randn(5, 4, dtype=torch.float64)
    edges = torch.tensor([[0, 1, 3, 4], [1, 0, 4, 3]])  # {0, 1, 2 alone} and {3, 4}
    out = dec(s, u, s_ref=s, edge_index=edges)
    s2 = s.clone()
    s2[3:] += 7.0
    out2 = dec(s2, u, s_ref=s, edge_index=edges)
    torch.testing.assert_close(out2[:3], out[:3], rtol=0, atol=0)
    assert (out2[3:] - out[3:]).abs().amax() > 1e-8
    # the neighbour matters through the edge
    s3 = s.clone()
    s3[1] += 3.0
    assert (dec(s3, u, s_ref=s, edge_index=edges)[0] - out[0]).abs().amax() > 1e-8
    nog = NoGraphControlDecoder(control_dim=4, hidden=8).double()
    torch.testing.assert_close(nog(s3, u, s_ref=s, edge_index=edges)[0], nog(s, u, s_ref=s, edge_index=edges)[0])


@pytest.mark.parametrize("kernels", [True, False])
def test_covariance_rollout_equals_the_step_loop(kernels, monkeypatch):
    """All steps at once (the fused kernel on the CPU, its adjoint backward) equal ekf_predict step by step from
    P_0 = p0 I: values and gradients, per-agent and shared (expanded) Jacobians, float64."""
    if kernels and cpu_kernels.kernel() is None:
        pytest.skip("the CPU kernels do not build here")
    if not kernels:
        monkeypatch.setattr(cpu_kernels, "supports", lambda *tensors: False)
    g = torch.Generator().manual_seed(0)
    A, T = 5, 6
    F = (torch.eye(4, dtype=torch.float64) + 0.3 * torch.randn(A, T, 4, 4, generator=g, dtype=torch.float64))
    L = torch.randn(A, T, 4, 4, generator=g, dtype=torch.float64).tril()
    Q = L @ L.mT + 1e-3 * torch.eye(4, dtype=torch.float64)
    F.requires_grad_(), Q.requires_grad_()
    P = covariance_rollout(F, Q, p0=1e-5)
    ref, step = [], initial_covariance(A, p0=1e-5, dtype=torch.float64)
    for k in range(T):
        step = ekf_predict(step, F[:, k], Q[:, k])
        ref.append(step)
    ref = torch.stack(ref, dim=1)
    torch.testing.assert_close(P, ref, rtol=1e-12, atol=1e-12)
    w = torch.randn(A, T, 4, 4, generator=g, dtype=torch.float64)
    for a, b in zip(torch.autograd.grad((P * w).sum(), [F, Q]), torch.autograd.grad((ref * w).sum(), [F, Q])):
        torch.testing.assert_close(a, b, rtol=1e-11, atol=1e-11)
    assert torch.autograd.gradcheck(lambda f, q: covariance_rollout(f, q, p0=1e-2), (F[:2, :3], Q[:2, :3]))
    # one Jacobian shared by all agents and steps (the linear SSM's, an expanded view): its gradient sums
    F0 = F[0, 0].detach().clone().requires_grad_()
    shared = covariance_rollout(F0.expand(A, T, 4, 4), Q, p0=1e-5)
    loop, step = [], initial_covariance(A, p0=1e-5, dtype=torch.float64)
    for k in range(T):
        step = ekf_predict(step, F0.expand(A, 4, 4), Q[:, k])
        loop.append(step)
    torch.testing.assert_close(torch.autograd.grad((shared * w).sum(), F0)[0],
                               torch.autograd.grad((torch.stack(loop, 1) * w).sum(), F0)[0], rtol=1e-11, atol=1e-11)
