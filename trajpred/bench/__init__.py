"""Benchmarks: ``python -m trajpred.bench.data`` and ``python -m trajpred.bench.model``.

Shared helpers: the machine description printed in every header, medians of
repeated timings, resident-memory high-water marks, atomic JSON results.
"""
from __future__ import annotations

import os
import platform
import re
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from trajpred import REPO_ROOT

if TYPE_CHECKING:
    import torch

#: Repository root (``conf/`` lives here; the package is installed editable).
CONF = REPO_ROOT / "conf"


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (``platform.processor()`` elsewhere)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown CPU"
    m = re.search(r"^model name\s*:\s*(.+)$", text, re.MULTILINE)
    return m.group(1).strip() if m else (platform.processor() or "unknown CPU")


def machine_info() -> dict[str, object]:
    """What the numbers were measured on (JSON-able)."""
    import numpy
    import pandas

    info: dict[str, object] = {
        "cpu": cpu_model(),
        "logical_cpus": os.cpu_count(),
        "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "pandas": pandas.__version__,
        # Other work on the machine skews every number here; say how busy it was.
        "load_avg_1_5_15": [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None,
    }
    try:
        import torch

        info["torch"] = torch.__version__
        info["torch_threads"] = torch.get_num_threads()
        info["cuda"] = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    except ImportError:  # pragma: no cover - torch is a dependency
        pass
    return info


def machine_line(info: dict[str, object]) -> str:
    parts = [f"CPU {info['cpu']} ({info['usable_cpus']} usable of {info['logical_cpus']} logical)"]
    if "torch" in info:
        parts.append(f"torch {info['torch']}, {info['torch_threads']} threads")
        if info.get("cuda"):
            parts.append(f"CUDA {info['cuda']}")
    parts.append(f"numpy {info['numpy']}, pandas {info['pandas']}, Python {info['python']}")
    if info.get("load_avg_1_5_15"):
        parts.append("load average {} / {} / {} (1 / 5 / 15 min) at start".format(*info["load_avg_1_5_15"]))
    return "machine: " + "; ".join(parts)


def median_time(fn: Callable[[], object], *, reps: int, warmup: int = 0) -> tuple[float, list[float]]:
    """Median wall time (s) of ``fn()`` over ``reps`` calls after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(reps, 1)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def _status_kib(key: str) -> int | None:
    try:
        m = re.search(rf"^{key}:\s+(\d+)\s+kB", Path("/proc/self/status").read_text(), re.MULTILINE)
    except OSError:
        return None
    return int(m.group(1)) if m else None


class PeakRSS:
    """Peak resident memory of this process while the ``with`` body runs, above its start.

    Linux: resets the high-water mark (``echo 5 > /proc/self/clear_refs``) on
    entry and reads ``VmHWM - VmRSS(at entry)`` on exit, so the number is what
    the body added on top of what was already resident (tensors, allocator
    pools, autograd buffers), not the interpreter and libraries. ``mib`` is
    None where /proc is unavailable.
    """

    def __enter__(self) -> "PeakRSS":
        self.mib: float | None = None
        self._start = _status_kib("VmRSS")
        try:
            Path("/proc/self/clear_refs").write_text("5")
            self._reset = True
        except OSError:
            self._reset = False
        return self

    def __exit__(self, *exc) -> None:
        peak = _status_kib("VmHWM")
        if self._reset and peak is not None and self._start is not None:
            self.mib = max(peak - self._start, 0) / 1024.0


class SavedTensors:
    """Bytes autograd keeps for the backward while the ``with`` body runs.

    Counts every distinct storage packed by ``saved_tensors_hooks`` (custom
    ``autograd.Function``s included), except those of ``exclude`` (the
    parameters, which are resident anyway): the activation memory a training
    step needs, independent of the allocator.
    """

    def __init__(self, exclude=()) -> None:
        self._skip = {p.untyped_storage().data_ptr() for p in exclude}
        self._seen: dict[int, int] = {}
        import torch  # here, not at module level: the thread benchmark's parent process never needs torch

        self._hooks = torch.autograd.graph.saved_tensors_hooks(self._pack, lambda t: t)

    def _pack(self, t: torch.Tensor) -> torch.Tensor:
        st = t.untyped_storage()
        if st.data_ptr() not in self._skip:
            self._seen[st.data_ptr()] = st.nbytes()
        return t

    def __enter__(self) -> "SavedTensors":
        self._hooks.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._hooks.__exit__(*exc)

    @property
    def mib(self) -> float:
        return sum(self._seen.values()) / 2**20
