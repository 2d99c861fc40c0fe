"""Fused CPU kernels (``cpu_kernels.c``): build on first use, load, call.

Mamba: two sequential parts of :class:`~trajpred.models.mamba.MambaBlock` dominate
its CPU time as torch ops: the selective scan makes one pass over the
``[b, N, d]`` state per torch op and step, and the causal depthwise conv (K
shifted multiply-adds) allocates and zero-fills a padded copy per tap in its
backward. The C kernels keep one batch row in cache and make one pass per
step (the scan's backward recomputes the states, so nothing of size
``[b, L, N, d]`` is kept between forward and backward), with ``exp``
vectorised by glibc's vector math. The decoder's dense GATv2
(:func:`~trajpred.models.dense_gat.pair_logits`): the attention logits of
every pair, ``sum_c att_c leaky_relu(a_ic + b_jc + w_ij e_c)``, as one pass
over the pairs instead of five torch ops on ``[S, n, n, heads, channels]``
tensors and their backward. They compute the same functions: tests hold them
to float64 element-by-element references.

Building: the system C compiler (``$CC``, else ``cc``) compiles the shipped
source once per machine into ``$TRAJPRED_KERNEL_CACHE`` (default
``~/.cache/trajpred/kernels``), named by a hash of the source, the flags, the
compiler's version and the CPU's instruction-set flags (the build is
``-march=native``), written to a temporary name and renamed, so concurrent
sweep jobs never load a half-written library. No compiler, a failed build or
``TRAJPRED_CPU_KERNELS=0``: :func:`kernel` returns None and the torch ops are
used (a warning says why, once).

Threads: ctypes releases the GIL during the call, so a batch is split into
``torch.get_num_threads()`` row ranges run on a thread pool (no second OpenMP
runtime beside torch's).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from pathlib import Path

import torch
from torch import Tensor

SOURCE = Path(__file__).with_name("cpu_kernels.c")
FLAGS = ("-O3", "-ffast-math", "-fopenmp-simd", "-march=native", "-fPIC", "-shared")
#: Set to 0 to use the torch ops even where the kernels build.
ENV_SWITCH = "TRAJPRED_CPU_KERNELS"
ENV_CACHE = "TRAJPRED_KERNEL_CACHE"
#: Rows per thread below which splitting a batch costs more than it saves.
MIN_ROWS_PER_THREAD = 16

_SUFFIX = {torch.float32: "f32", torch.float64: "f64"}
#: The kernels of cpu_kernels.c: how many integer arguments each takes (row range, sizes, flags), then arrays.
_SIGNATURES = {"scan_forward": (6, 9), "scan_backward": (6, 16), "conv_silu_forward": (5, 4),
               "conv_silu_backward": (5, 7), "pair_logits_forward": (5, 8), "pair_logits_backward": (5, 13),
               "covariance_forward": (4, 4), "covariance_backward": (4, 6)}


def _cpu_flags() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("flags", "Features")):
                return line
    except OSError:
        pass
    return platform.processor()


def _cache_dir() -> Path:
    return Path(os.environ.get(ENV_CACHE) or Path.home() / ".cache" / "trajpred" / "kernels")


def _build(compiler: str) -> Path:
    version = subprocess.run([compiler, "--version"], capture_output=True, text=True, check=True).stdout
    key = hashlib.sha256("\0".join([SOURCE.read_text(), *FLAGS, version, _cpu_flags()]).encode()).hexdigest()[:16]
    target = _cache_dir() / f"cpu_kernels-{key}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so.tmp")
    os.close(fd)
    try:
        subprocess.run([compiler, *FLAGS, str(SOURCE), "-o", tmp, "-lm"], capture_output=True, text=True, check=True)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def compiler() -> str | None:
    """The C compiler the kernels are built with: ``$CC``, else ``cc`` or ``gcc`` on the PATH."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


@lru_cache(maxsize=1)
def kernel() -> ctypes.CDLL | None:
    """The loaded kernel library, or None (torch ops) with a warning naming the reason."""
    if os.environ.get(ENV_SWITCH, "1") == "0":
        return None
    cc = compiler()
    if cc is None:
        warnings.warn("no C compiler (cc, gcc or $CC) found: the fused ops run as torch ops (slower)", stacklevel=2)
        return None
    try:
        lib = ctypes.CDLL(str(_build(cc)))
    except (OSError, subprocess.CalledProcessError) as err:
        detail = getattr(err, "stderr", "") or str(err)
        warnings.warn(f"building {SOURCE.name} with {cc} failed ({detail.strip()[:300]}): "
                      "the fused ops run as torch ops (slower)", stacklevel=2)
        return None
    for name, (integers, pointers) in _SIGNATURES.items():
        for suffix in _SUFFIX.values():
            fn = getattr(lib, f"{name}_{suffix}")
            fn.argtypes = [ctypes.c_long] * integers + [ctypes.c_void_p] * pointers
            fn.restype = ctypes.c_int
    return lib


def supports(*tensors: Tensor) -> bool:
    """Whether the kernel can take these tensors: CPU, float32 or float64, one dtype, and it loads; never
    while ``torch.compile`` traces (a ctypes call would break its graph, and inductor fuses the torch ops)."""
    first = tensors[0]
    return (not torch.compiler.is_compiling() and first.device.type == "cpu" and first.dtype in _SUFFIX
            and all(t.device == first.device and t.dtype == first.dtype for t in tensors)
            and kernel() is not None)


@lru_cache(maxsize=4)
def _pool(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="trajpred-kernels")


# A forked child inherits the pool's objects but not its threads: it must start its own.
os.register_at_fork(after_in_child=_pool.cache_clear)


def _ranges(rows: int) -> list[tuple[int, int]]:
    parts = max(1, min(torch.get_num_threads(), rows // MIN_ROWS_PER_THREAD))
    bounds = [rows * k // parts for k in range(parts + 1)]
    return list(zip(bounds[:-1], bounds[1:]))


def _run(fn, ranges: list[tuple[int, int]], args_of) -> None:
    if len(ranges) == 1:
        codes = [fn(*ranges[0], *args_of(0))]
    else:
        futures = [_pool(len(ranges)).submit(fn, lo, hi, *args_of(k)) for k, (lo, hi) in enumerate(ranges)]
        codes = [f.result() for f in futures]
    if any(codes):
        raise MemoryError(f"{fn.__name__}: could not allocate its work buffer")


def _p(t: Tensor | None) -> int | None:
    return None if t is None else t.data_ptr()


def check_shapes(where: str, *, contiguous: bool = False, **tensors: tuple[Tensor | None, tuple[int, ...]]) -> None:
    """``ValueError`` naming ``where`` and the tensor unless each given tensor (None: absent, allowed) has its
    ``shape`` (and is contiguous, if asked)."""
    for name, (t, shape) in tensors.items():
        if t is not None and (tuple(t.shape) != tuple(shape) or (contiguous and not t.is_contiguous())):
            layout = "a contiguous tensor" if contiguous else "a tensor"
            raise ValueError(f"{where}: {name} must be {layout} of shape {list(shape)}, got {list(t.shape)}"
                             f"{' (not contiguous)' if contiguous and not t.is_contiguous() else ''}")


def _expect(kernel_name: str, **tensors: tuple[Tensor | None, tuple[int, ...]]) -> None:
    # The C code trusts the shapes: a wrong one would read or write past a buffer instead of raising.
    check_shapes(kernel_name, contiguous=True, **tensors)


def scan_forward(u: Tensor, delta: Tensor, At: Tensor, B: Tensor, C: Tensor, D: Tensor | None, *,
                 z: Tensor | None = None, mask: Tensor | None = None, softplus: bool = False) -> Tensor:
    """``y`` [b, L, d] of the scan, ``delta`` raw (``softplus``, then times ``mask``, in the kernel), gated by
    ``silu(z)``. Shapes (contiguous): u, delta, z [b, L, d]; mask [b, L]; At [N, d]; B, C [b, L, N]; D [d]."""
    b, length, d = u.shape
    n = At.shape[0]
    _expect("scan_forward", u=(u, (b, length, d)), delta=(delta, (b, length, d)), z=(z, (b, length, d)),
            mask=(mask, (b, length)), At=(At, (n, d)), B=(B, (b, length, n)), C=(C, (b, length, n)), D=(D, (d,)))
    y = torch.empty_like(u)
    fn = getattr(kernel(), f"scan_forward_{_SUFFIX[u.dtype]}")
    common = (length, d, At.shape[0], int(softplus), _p(u), _p(delta), _p(mask), _p(At), _p(B), _p(C), _p(D),
              _p(z), _p(y))
    _run(fn, _ranges(b), lambda k: common)
    return y


def scan_backward(u: Tensor, delta: Tensor, At: Tensor, B: Tensor, C: Tensor, D: Tensor | None, gy: Tensor, *,
                  z: Tensor | None = None, mask: Tensor | None = None, softplus: bool = False) -> tuple[Tensor, ...]:
    """Gradients ``(gu, gdelta, gA [d, N], gB, gC, gD or None, gz or None)`` of :func:`scan_forward` (``gdelta``
    with respect to the raw ``delta``) for output gradient ``gy`` [b, L, d]."""
    b, length, d = u.shape
    n = At.shape[0]
    _expect("scan_backward", u=(u, (b, length, d)), delta=(delta, (b, length, d)), z=(z, (b, length, d)),
            mask=(mask, (b, length)), At=(At, (n, d)), B=(B, (b, length, n)), C=(C, (b, length, n)), D=(D, (d,)),
            gy=(gy, (b, length, d)))
    ranges = _ranges(b)
    gu, gdelta = torch.empty_like(u), torch.empty_like(delta)
    gB, gC = torch.empty_like(B), torch.empty_like(C)
    gz = None if z is None else torch.empty_like(z)
    gAt = torch.zeros(len(ranges), *At.shape, dtype=At.dtype)  # one accumulator per range: no races
    gD = None if D is None else torch.zeros(len(ranges), d, dtype=D.dtype)
    fn = getattr(kernel(), f"scan_backward_{_SUFFIX[u.dtype]}")
    common = (length, d, At.shape[0], int(softplus), _p(u), _p(delta), _p(mask), _p(At), _p(B), _p(C), _p(D),
              _p(z), _p(gy), _p(gu), _p(gdelta))
    _run(fn, ranges, lambda k: (*common, _p(gAt[k]), _p(gB), _p(gC), None if gD is None else _p(gD[k]), _p(gz)))
    return gu, gdelta, gAt.sum(0).T, gB, gC, None if gD is None else gD.sum(0), gz


def conv_silu_forward(x: Tensor, wT: Tensor, bias: Tensor) -> Tensor:
    """``silu(causal depthwise conv(x))`` [b, L, d]. Shapes (contiguous): x [b, L, d]; wT [K, d]; bias [d]."""
    b, length, d = x.shape
    _expect("conv_silu_forward", x=(x, (b, length, d)), wT=(wT, (wT.shape[0], d)), bias=(bias, (d,)))
    out = torch.empty_like(x)
    fn = getattr(kernel(), f"conv_silu_forward_{_SUFFIX[x.dtype]}")
    common = (length, d, wT.shape[0], _p(x), _p(wT), _p(bias), _p(out))
    _run(fn, _ranges(b), lambda k: common)
    return out


def conv_silu_backward(x: Tensor, wT: Tensor, bias: Tensor, go: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Gradients ``(gx [b, L, d], gwT [K, d], gbias [d])`` for output gradient ``go`` [b, L, d]."""
    b, length, d = x.shape
    _expect("conv_silu_backward", x=(x, (b, length, d)), wT=(wT, (wT.shape[0], d)), bias=(bias, (d,)),
            go=(go, (b, length, d)))
    ranges = _ranges(b)
    gx = torch.empty_like(x)
    gwT = torch.zeros(len(ranges), *wT.shape, dtype=wT.dtype)
    gbias = torch.zeros(len(ranges), d, dtype=bias.dtype)
    fn = getattr(kernel(), f"conv_silu_backward_{_SUFFIX[x.dtype]}")
    common = (length, d, wT.shape[0], _p(x), _p(wT), _p(bias), _p(go), _p(gx))
    _run(fn, ranges, lambda k: (*common, _p(gwT[k]), _p(gbias[k])))
    return gx, gwT.sum(0), gbias.sum(0)


def pair_logits_forward(a: Tensor, b: Tensor, w: Tensor, e: Tensor, att: Tensor, valid: Tensor, *,
                        heads: int, slope: float) -> Tensor:
    """``sum_c att_c leaky_relu(a_ic + b_jc + w_ij e_c)`` per head [S, n, n, heads] on valid pairs, 0 elsewhere.

    Shapes (contiguous): a, b [S, n, K] (K = heads x channels, head-major); w [S, n, n]; e, att [K];
    valid [S, n] (0/1 in the dtype of ``a``).
    """
    s, n, k = a.shape
    if k % heads:
        raise ValueError(f"pair_logits_forward: {k} channels do not split into {heads} heads")
    _expect("pair_logits_forward", a=(a, (s, n, k)), b=(b, (s, n, k)), w=(w, (s, n, n)), e=(e, (k,)),
            att=(att, (k,)), valid=(valid, (s, n)))
    out = a.new_empty(s, n, n, heads)
    slope_t = torch.tensor([slope], dtype=a.dtype)
    fn = getattr(kernel(), f"pair_logits_forward_{_SUFFIX[a.dtype]}")
    common = (n, heads, k // heads, _p(a), _p(b), _p(w), _p(e), _p(att), _p(valid), _p(slope_t), _p(out))
    _run(fn, _ranges(s), lambda i: common)
    return out


def pair_logits_backward(a: Tensor, b: Tensor, w: Tensor, e: Tensor, att: Tensor, valid: Tensor, g: Tensor, *,
                         heads: int, slope: float) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """Gradients ``(ga, gb, gw, ge, gatt)`` of :func:`pair_logits_forward` for the logits' gradient ``g``."""
    s, n, k = a.shape
    _expect("pair_logits_backward", a=(a, (s, n, k)), b=(b, (s, n, k)), w=(w, (s, n, n)), e=(e, (k,)),
            att=(att, (k,)), valid=(valid, (s, n)), g=(g, (s, n, n, heads)))
    ranges = _ranges(s)
    ga, gb, gw = torch.empty_like(a), torch.empty_like(b), torch.empty_like(w)
    ge = torch.zeros(len(ranges), k, dtype=a.dtype)  # one accumulator per range: no races
    gatt = torch.zeros(len(ranges), k, dtype=a.dtype)
    slope_t = torch.tensor([slope], dtype=a.dtype)
    fn = getattr(kernel(), f"pair_logits_backward_{_SUFFIX[a.dtype]}")
    common = (n, heads, k // heads, _p(a), _p(b), _p(w), _p(e), _p(att), _p(valid), _p(slope_t), _p(g), _p(ga),
              _p(gb), _p(gw))
    _run(fn, ranges, lambda i: (*common, _p(ge[i]), _p(gatt[i])))
    return ga, gb, gw, ge.sum(0), gatt.sum(0)


def covariance_forward(F: Tensor, Q: Tensor, p0: float) -> Tensor:
    """``P`` [A, T, n, n]: ``P_{k+1} = sym(F_k P_k F_k^T + Q_k)`` from ``p0 I``. Shapes (contiguous): F, Q [A, T, n, n]."""
    agents, steps, n, _ = F.shape
    _expect("covariance_forward", F=(F, (agents, steps, n, n)), Q=(Q, (agents, steps, n, n)))
    P = torch.empty_like(F)
    p0_t = torch.tensor([p0], dtype=F.dtype)
    fn = getattr(kernel(), f"covariance_forward_{_SUFFIX[F.dtype]}")
    common = (steps, n, _p(F), _p(Q), _p(p0_t), _p(P))
    _run(fn, _ranges(agents), lambda i: common)
    return P


def covariance_backward(F: Tensor, P: Tensor, p0: float, G: Tensor) -> tuple[Tensor, Tensor]:
    """Gradients ``(gF, gQ)`` of :func:`covariance_forward` (its output ``P``) for ``G = dLoss/dP``."""
    agents, steps, n, _ = F.shape
    _expect("covariance_backward", F=(F, (agents, steps, n, n)), P=(P, (agents, steps, n, n)),
            G=(G, (agents, steps, n, n)))
    gF, gQ = torch.empty_like(F), torch.empty_like(F)
    p0_t = torch.tensor([p0], dtype=F.dtype)
    fn = getattr(kernel(), f"covariance_backward_{_SUFFIX[F.dtype]}")
    common = (steps, n, _p(F), _p(P), _p(p0_t), _p(G), _p(gF), _p(gQ))
    _run(fn, _ranges(agents), lambda i: common)
    return gF, gQ
