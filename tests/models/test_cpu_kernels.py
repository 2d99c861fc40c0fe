"""Building, loading and threading of the fused CPU kernels (their values: test_mamba.py, test_dense_gat.py)."""
import pytest
import torch
import torch.nn.functional as F

from trajpred.models import cpu_kernels
from trajpred.models.mamba import selective_scan, selective_scan_reference

needs_compiler = pytest.mark.skipif(cpu_kernels.compiler() is None, reason="no C compiler here")


@pytest.fixture
def fresh_kernel(monkeypatch, tmp_path):
    """An empty kernel cache and an unloaded kernel; the loaded one comes back afterwards."""
    monkeypatch.setenv(cpu_kernels.ENV_CACHE, str(tmp_path / "kernels"))
    cpu_kernels.kernel.cache_clear()
    yield tmp_path / "kernels"
    cpu_kernels.kernel.cache_clear()


def _inputs(b, seed=0, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    d, L, n = 6, 5, 3
    return [
        torch.randn(b, d, L, generator=g, dtype=dtype),
        F.softplus(torch.randn(b, d, L, generator=g, dtype=dtype)),
        -torch.rand(d, n, generator=g, dtype=dtype) - 0.1,
        torch.randn(b, n, L, generator=g, dtype=dtype),
        torch.randn(b, n, L, generator=g, dtype=dtype),
        torch.randn(d, generator=g, dtype=dtype),
    ]


@needs_compiler
def test_rows_split_over_threads_give_the_same_values():
    b = 5 * cpu_kernels.MIN_ROWS_PER_THREAD
    args = [a.requires_grad_() for a in _inputs(b=b)]
    z = torch.randn_like(args[0]).requires_grad_()  # the fused gate, softplus and mask too
    mask = torch.rand(b, args[0].shape[2], generator=torch.Generator().manual_seed(1)) > 0.2
    before = torch.get_num_threads()
    results = []
    try:
        for threads in (1, 3):
            torch.set_num_threads(threads)
            assert len(cpu_kernels._ranges(args[0].shape[0])) == threads
            y = selective_scan(*args)
            results.append((y, *torch.autograd.grad((y * y).sum(), args)))
            y = selective_scan(*args, z=z, delta_softplus=True, delta_mask=mask)
            results.append((y, *torch.autograd.grad((y * y).sum(), [*args, z])))
    finally:
        torch.set_num_threads(before)
    for one, three in [*zip(results[0], results[2]), *zip(results[1], results[3])]:
        torch.testing.assert_close(one, three, rtol=1e-12, atol=1e-12)  # gA: partial sums, another order


@needs_compiler
def test_builds_once_into_the_cache(fresh_kernel):
    assert cpu_kernels.kernel() is not None
    built = sorted(p.name for p in fresh_kernel.iterdir())
    assert len(built) == 1 and built[0].startswith("cpu_kernels-") and built[0].endswith(".so")  # no temporaries left
    mtime = (fresh_kernel / built[0]).stat().st_mtime_ns
    cpu_kernels.kernel.cache_clear()
    assert cpu_kernels.kernel() is not None
    assert (fresh_kernel / built[0]).stat().st_mtime_ns == mtime  # loaded, not rebuilt


def test_a_failed_build_warns_and_falls_back_to_torch(fresh_kernel, monkeypatch):
    monkeypatch.setenv("CC", "false")  # a "compiler" that fails
    with pytest.warns(UserWarning, match="cpu_kernels.c with false failed.*torch ops"):
        assert cpu_kernels.kernel() is None
    assert not fresh_kernel.exists() or not any(fresh_kernel.iterdir())  # nothing half-written
    args = _inputs(b=2)
    torch.testing.assert_close(selective_scan(*args), selective_scan_reference(*args), rtol=1e-12, atol=1e-12)


def test_switched_off_by_the_environment(fresh_kernel, monkeypatch):
    monkeypatch.setenv(cpu_kernels.ENV_SWITCH, "0")
    assert cpu_kernels.kernel() is None
    assert not cpu_kernels.supports(torch.zeros(1))


def test_only_cpu_float32_and_float64_of_one_dtype():
    assert not cpu_kernels.supports(torch.zeros(1, dtype=torch.bfloat16))
    assert not cpu_kernels.supports(torch.zeros(1), torch.zeros(1, dtype=torch.float64))
    args = _inputs(b=2, dtype=torch.float64)
    half = selective_scan(*(a.to(torch.bfloat16) for a in args))  # the torch ops take what the kernel cannot
    assert half.dtype == torch.bfloat16 and half.shape == args[0].shape


@needs_compiler
def test_an_empty_batch_and_a_forked_child():
    import multiprocessing

    empty = [a.requires_grad_() for a in _inputs(b=0)]
    y = selective_scan(*empty)
    assert y.shape == (0, 6, 5)
    y.sum().backward()
    assert empty[2].grad is not None and float(empty[2].grad.abs().sum()) == 0.0
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        args = _inputs(b=4 * cpu_kernels.MIN_ROWS_PER_THREAD)
        expected = selective_scan(*args)  # starts the thread pool in this process
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(1) as pool:  # the child must not wait on the parent's (absent) pool threads
            got = pool.apply_async(_scan_in_child, (args,)).get(timeout=60)
    finally:
        torch.set_num_threads(before)
    torch.testing.assert_close(got, expected, rtol=0, atol=0)


def _scan_in_child(args):
    torch.set_num_threads(2)
    return selective_scan(*args)


def test_torch_compile_traces_the_torch_ops_without_graph_breaks():
    """Under torch.compile the kernels step aside (a ctypes call would break the graph): one graph, same values."""
    from trajpred.models.dense_gat import pair_logits

    args = _inputs(b=2)
    compiled = torch.compile(selective_scan, backend="eager", fullgraph=True)
    torch.testing.assert_close(compiled(*args), selective_scan_reference(*args), rtol=1e-12, atol=1e-12)
    g = torch.Generator().manual_seed(2)
    a, b = torch.randn(2, 3, 4, generator=g), torch.randn(2, 3, 4, generator=g)
    w, e, att = torch.rand(2, 3, 3, generator=g), torch.randn(4, generator=g), torch.randn(4, generator=g)
    valid = torch.ones(2, 3, dtype=torch.bool)
    eager = pair_logits(a, b, w, e, att, valid, heads=2, slope=0.2)
    traced = torch.compile(pair_logits, backend="eager", fullgraph=True)(a, b, w, e, att, valid, heads=2, slope=0.2)
    torch.testing.assert_close(traced, eager, rtol=1e-6, atol=1e-6)


@needs_compiler
def test_wrong_shapes_raise_instead_of_reaching_the_kernel():
    u, delta, A, B, C, D = _inputs(b=3)
    with pytest.raises(ValueError, match=r"selective_scan: B must be a tensor of shape \[3, 3, 5\], got \[3, 5, 3\]$"):
        selective_scan(u, delta, A, B.transpose(1, 2), C, D)
    with pytest.raises(ValueError, match=r"selective_scan: delta_mask must be a tensor of shape \[3, 5\], got \[3, 4\]"):
        selective_scan(u, delta, A, B, C, D, delta_mask=torch.ones(3, 4, dtype=torch.bool))
    # the kernels' own wrappers also refuse non-contiguous tensors (the C code indexes them densely)
    ut = u.transpose(1, 2)
    with pytest.raises(ValueError, match=r"scan_forward: delta must be a contiguous tensor of shape"):
        cpu_kernels.scan_forward(ut.contiguous(), delta, A.T.contiguous(), B.transpose(1, 2).contiguous(),
                                 C.transpose(1, 2).contiguous(), D)
    F = torch.eye(4, dtype=torch.float64).expand(2, 3, 4, 4).contiguous()
    with pytest.raises(ValueError, match=r"covariance_forward: Q must be a contiguous tensor of shape \[2, 3, 4, 4\]"):
        cpu_kernels.covariance_forward(F, F[:, :2].contiguous(), 1.0)
    with pytest.raises(ValueError, match="do not split into 3 heads"):
        a = torch.zeros(1, 2, 8, dtype=torch.float64)
        cpu_kernels.pair_logits_forward(a, a, torch.zeros(1, 2, 2, dtype=torch.float64), a[0, 0], a[0, 0],
                                        torch.ones(1, 2, dtype=torch.float64), heads=3, slope=0.2)
