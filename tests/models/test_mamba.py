import numpy as np
import pytest
import torch
import torch.nn.functional as F

from trajpred.models import cpu_kernels
from trajpred.models.mamba import MambaBlock, MambaStack, selective_scan, selective_scan_reference


@pytest.fixture(params=["kernel", "torch"])
def impl(request, monkeypatch):
    """Run a test on the fused C kernels (where a compiler is) and on the torch ops they replace."""
    if request.param == "torch":
        monkeypatch.setattr(cpu_kernels, "supports", lambda *tensors: False)
    elif not cpu_kernels.compiler():
        pytest.skip("no C compiler: the kernels cannot be built here")
    else:
        assert cpu_kernels.kernel() is not None, "a compiler is here but the Mamba kernels did not build"
    return request.param


def _random_scan_inputs(b=3, d=5, L=7, n=4, dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    u = torch.randn(b, d, L, generator=g, dtype=dtype)
    delta = F.softplus(torch.randn(b, d, L, generator=g, dtype=dtype))
    A = -torch.rand(d, n, generator=g, dtype=dtype) * 3.0 - 0.1
    B = torch.randn(b, n, L, generator=g, dtype=dtype)
    C = torch.randn(b, n, L, generator=g, dtype=dtype)
    D = torch.randn(d, generator=g, dtype=dtype)
    return u, delta, A, B, C, D


def _naive(u, delta, A, B, C, D):
    """Element-by-element float64 recurrence, written independently of the module."""
    u, delta, A, B, C, D = (t.detach().double().numpy() for t in (u, delta, A, B, C, D))
    b, d, L = u.shape
    n = A.shape[1]
    y = np.zeros((b, d, L))
    for i in range(b):
        for c in range(d):
            h = np.zeros(n)
            for t in range(L):
                for k in range(n):
                    h[k] = np.exp(delta[i, c, t] * A[c, k]) * h[k] + delta[i, c, t] * B[i, k, t] * u[i, c, t]
                y[i, c, t] = sum(C[i, k, t] * h[k] for k in range(n)) + D[c] * u[i, c, t]
    return torch.from_numpy(y)


def test_scan_equals_naive_float64_recurrence(impl):
    args = _random_scan_inputs()
    torch.testing.assert_close(selective_scan(*args), _naive(*args), rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(selective_scan(*args[:5]), _naive(*args[:5], torch.zeros(5, dtype=torch.float64)),
                               rtol=1e-12, atol=1e-12)


def test_reference_scan_equals_naive_float64_recurrence():
    args = _random_scan_inputs()
    torch.testing.assert_close(selective_scan_reference(*args), _naive(*args), rtol=1e-12, atol=1e-12)


def test_scan_float32_close_to_float64(impl):
    args = _random_scan_inputs(dtype=torch.float64, seed=1)
    y32 = selective_scan(*(a.float() for a in args))
    torch.testing.assert_close(y32.double(), _naive(*args), rtol=1e-4, atol=1e-4)


def test_scan_manual_backward_matches_autograd_of_reference(impl):
    args = [a.requires_grad_() for a in _random_scan_inputs(seed=2)]
    assert torch.autograd.gradcheck(selective_scan, args)
    w = torch.randn(3, 5, 7, dtype=torch.float64)
    g_fast = torch.autograd.grad((selective_scan(*args) * w).sum(), args)
    g_ref = torch.autograd.grad((selective_scan_reference(*args) * w).sum(), args)
    for a, b in zip(g_fast, g_ref):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-10)
    # without the D skip
    assert torch.autograd.gradcheck(lambda *a: selective_scan(*a, None), args[:5])


def _naive_fused(u, raw, A, B, C, D, z, mask):
    """:func:`_naive` with Mamba's fused options, by hand: Δ = log(1 + e^raw) (raw itself above 20, torch's
    threshold) times the 0/1 step mask; the output times z / (1 + e^-z)."""
    r = raw.detach().double().numpy()
    delta = np.where(r > 20, r, np.log1p(np.exp(np.minimum(r, 20)))) * mask.double().numpy()[:, None, :]
    y = _naive(u, torch.from_numpy(delta), A, B, C, D).numpy()
    zz = z.detach().double().numpy()
    return torch.from_numpy(y * zz / (1 + np.exp(-zz)))


def test_scan_fused_softplus_mask_gate_equal_naive(impl):
    """Δ's softplus and mask and the silu(z) gate (fused in the kernel) equal the hand-written recurrence,
    values and gradients; a masked step carries the state untouched (its Δ is 0)."""
    u, _, A, B, C, D = _random_scan_inputs(b=4, seed=3)
    g = torch.Generator().manual_seed(4)
    raw = torch.randn(4, 5, 7, generator=g, dtype=torch.float64) * 2
    raw[0, 0, 0], raw[1, 2, 3] = 25.0, -30.0  # either side of softplus's linear and exp-tail regimes
    z = torch.randn(4, 5, 7, generator=g, dtype=torch.float64)
    mask = torch.ones(4, 7, dtype=torch.bool)
    mask[1, :3] = False  # a late entry
    mask[2, 4] = False  # a gap
    kw = dict(z=z, delta_softplus=True, delta_mask=mask)
    y = selective_scan(u, raw, A, B, C, D, **kw)
    torch.testing.assert_close(y, _naive_fused(u, raw, A, B, C, D, z, mask), rtol=1e-12, atol=1e-12)
    # each option alone is the same function as applying it outside the scan
    torch.testing.assert_close(selective_scan(u, raw, A, B, C, D, delta_softplus=True),
                               _naive(u, F.softplus(raw), A, B, C, D), rtol=1e-12, atol=1e-12)
    delta = F.softplus(raw)
    torch.testing.assert_close(selective_scan(u, delta, A, B, C, D, z=z), _naive(u, delta, A, B, C, D) * F.silu(z),
                               rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(selective_scan(u, delta, A, B, C, D, delta_mask=mask),
                               _naive(u, delta * mask[:, None], A, B, C, D), rtol=1e-12, atol=1e-12)
    # gradients: against autograd through the reference loop, then numerically
    args = [t.clone().requires_grad_() for t in (u, raw, A, B, C, D, z)]
    w = torch.randn(4, 5, 7, generator=g, dtype=torch.float64)
    fused = torch.autograd.grad((selective_scan(*args[:6], z=args[6], delta_softplus=True, delta_mask=mask) * w)
                                .sum(), args)
    ref = torch.autograd.grad((selective_scan_reference(*args[:6], z=args[6], delta_softplus=True, delta_mask=mask)
                               * w).sum(), args)
    for name, a, b in zip(("u", "raw", "A", "B", "C", "D", "z"), fused, ref):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-10, msg=f"d/d{name}")
    assert fused[1][1, :, :3].abs().amax() == 0  # masked steps' Δ gets no gradient
    small = [t[:2, :3, :5].detach().clone().requires_grad_() for t in (u, raw, z)]
    assert torch.autograd.gradcheck(
        lambda uu, rr, zz: selective_scan(uu, rr, A[:3], B[:2, :, :5], C[:2, :, :5], D[:3], z=zz,
                                          delta_softplus=True, delta_mask=mask[:2, :5]), small)


def test_causal_conv_equals_conv1d(impl):
    torch.manual_seed(0)
    block = MambaBlock(d_model=8).double()
    xi = torch.randn(2, 9, block.d_inner, dtype=torch.float64, requires_grad=True)
    ref = F.silu(block.conv1d(xi.transpose(1, 2))[..., :9].transpose(1, 2))
    torch.testing.assert_close(F.silu(block._causal_conv(xi)), ref)
    out = block._conv_silu(xi)
    torch.testing.assert_close(out, ref, rtol=1e-12, atol=1e-12)
    w = torch.randn_like(ref)
    wrt = [xi, block.conv1d.weight, block.conv1d.bias]
    for a, b in zip(torch.autograd.grad((out * w).sum(), wrt), torch.autograd.grad((ref * w).sum(), wrt)):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12)
    assert torch.autograd.gradcheck(block._conv_silu, [xi[:, :5].detach().requires_grad_()])


def test_block_init_and_causality(impl):
    torch.manual_seed(0)
    block = MambaBlock(d_model=8, d_state=10, d_conv=4, expand=4).double()
    assert block.d_inner == 32 and block.dt_rank == 1
    # S4D-real: A_n = -(n + 1) in every channel
    torch.testing.assert_close(block.A, -torch.arange(1, 11, dtype=torch.float64).expand(32, 10))
    x = torch.randn(2, 9, 8, dtype=torch.float64)
    y = block(x)
    x2 = x.clone()
    x2[:, 5] += torch.randn(2, 8, dtype=torch.float64)
    y2 = block(x2)
    torch.testing.assert_close(y[:, :5], y2[:, :5], rtol=0, atol=0)  # the past does not see the future
    assert (y[:, 5:] - y2[:, 5:]).abs().amax() > 1e-6


def test_leading_masked_steps_equal_trimmed_sequence(impl):
    """A late-entering agent: zeros + mask at the leading steps give the outputs of the trimmed sequence."""
    torch.manual_seed(0)
    stack = MambaStack(d_model=8, n_layers=2).double()
    L, first = 10, 4
    x = torch.randn(1, L, 8, dtype=torch.float64)
    mask = torch.ones(1, L, dtype=torch.bool)
    mask[:, :first] = False
    x_masked = x.clone()
    x_masked[:, :first] = 0.0
    out = stack(x_masked, mask)
    assert out[:, :first].abs().amax() == 0
    trimmed = stack(x[:, first:], mask[:, first:])
    torch.testing.assert_close(out[:, first:], trimmed, rtol=1e-12, atol=1e-12)
    # garbage at masked steps is ignored as well
    x_garbage = x.clone()
    x_garbage[:, :first] = 1e3
    torch.testing.assert_close(stack(x_garbage, mask)[:, first:], trimmed, rtol=1e-12, atol=1e-12)


def test_block_on_the_kernels_equals_the_torch_ops(monkeypatch):
    """MambaBlock with Δ's softplus, mask and gate inside the kernel: the same values and gradients as torch ops."""
    if cpu_kernels.kernel() is None:
        pytest.skip("the Mamba kernels do not build here")
    torch.manual_seed(0)
    block = MambaBlock(d_model=8).double()
    x = torch.randn(3, 9, 8, dtype=torch.float64, requires_grad=True)
    mask = torch.ones(3, 9, dtype=torch.bool)
    mask[1, :4] = False
    results = []
    for kernels in (True, False):
        if not kernels:
            monkeypatch.setattr(cpu_kernels, "supports", lambda *tensors: False)
        y = block(x * mask[..., None], mask)
        results.append((y, *torch.autograd.grad((y * y.detach().cos()).sum(), [x, *block.parameters()])))
    for a, b in zip(*results):
        torch.testing.assert_close(a, b, rtol=1e-11, atol=1e-11)


def test_narrow_linear_equals_linear_values_and_gradients():
    """Δ's projection with the wide-orientation backward: nn.Linear's function and gradients."""
    from trajpred.models.mamba import _NarrowLinear

    torch.manual_seed(0)
    lin = torch.nn.Linear(2, 7).double()
    x = torch.randn(3, 5, 2, dtype=torch.float64, requires_grad=True)
    out = _NarrowLinear.apply(x, lin.weight, lin.bias)
    torch.testing.assert_close(out, lin(x), rtol=1e-14, atol=1e-14)
    w = torch.randn_like(out)
    wrt = [x, lin.weight, lin.bias]
    for a, b in zip(torch.autograd.grad((out * w).sum(), wrt), torch.autograd.grad((lin(x) * w).sum(), wrt)):
        torch.testing.assert_close(a, b, rtol=1e-13, atol=1e-13)
    assert torch.autograd.gradcheck(_NarrowLinear.apply, (x, lin.weight, lin.bias))
