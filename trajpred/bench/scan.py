"""Selective-scan cost: the fused C kernel, the torch-ops scan and the plain loop under autograd, same inputs.

Part of ``python -m trajpred.bench.model`` (its last table): forward and
forward+backward time, the bytes autograd saves for the backward and the
peak resident memory of the first forward+backward (a fresh process per
implementation), at the encoder's size; the two must agree numerically.
"""
from __future__ import annotations

import argparse
import gc
import json
import subprocess
import sys
from types import SimpleNamespace
from typing import Protocol

import torch

from trajpred.bench import PeakRSS, SavedTensors, median_time
from trajpred.text_table import Column, render

#: The benchmark sizes a scan run reads (fields of :class:`trajpred.bench.model.Sizes`).
SCAN_SIZE_FIELDS = ("scan_batch", "scan_d_inner", "scan_len", "scan_d_state", "scan_reps", "isolate")


class ScanSizes(Protocol):
    scan_batch: int
    scan_d_inner: int
    scan_len: int
    scan_d_state: int
    scan_reps: int
    isolate: bool


def scan_inputs(*, batch: int, d_inner: int, length: int, d_state: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Inputs as :class:`~trajpred.models.mamba.MambaBlock` passes them (softplus Δ, S4D-real A;
    ``[b, d, L]`` views of channel-last tensors)."""
    g = torch.Generator().manual_seed(seed)

    def channel_last(rows: int) -> torch.Tensor:
        return torch.randn(batch, length, rows, generator=g).transpose(1, 2)

    return {
        "u": channel_last(d_inner),
        "delta": torch.nn.functional.softplus(channel_last(d_inner) - 2.0),
        "A": -torch.arange(1, d_state + 1, dtype=torch.float32).repeat(d_inner, 1),
        "B": channel_last(d_state),
        "C": channel_last(d_state),
        "D": torch.ones(d_inner),
    }


#: ``selective_scan`` is what the model runs (the fused kernel where it builds), ``selective_scan_ops`` its
#: torch-ops fallback, ``selective_scan_reference`` the plain loop.
SCAN_IMPLS = ("selective_scan", "selective_scan_ops", "selective_scan_reference")


def _scan_fn(name: str):
    from trajpred.models import mamba

    return getattr(mamba, name)


def _scan_case(sizes: ScanSizes) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    base = scan_inputs(batch=sizes.scan_batch, d_inner=sizes.scan_d_inner, length=sizes.scan_len,
                       d_state=sizes.scan_d_state)
    gy = torch.randn(sizes.scan_batch, sizes.scan_d_inner, sizes.scan_len, generator=torch.Generator().manual_seed(1))
    return base, gy


def _scan_fwd_bwd(name: str, base: dict[str, torch.Tensor], gy: torch.Tensor, saved: SavedTensors | None = None):
    leaves = {k: v.clone().requires_grad_(True) for k, v in base.items()}
    if saved is None:
        y = _scan_fn(name)(**leaves)
    else:
        with saved:
            y = _scan_fn(name)(**leaves)
    y.backward(gy)
    return y.detach(), [leaves[k].grad for k in base]


def scan_peak(name: str, sizes: ScanSizes) -> float | None:
    """Peak RSS (MiB) of the first forward + backward of one scan in this process."""
    base, gy = _scan_case(sizes)
    gc.collect()
    with PeakRSS() as peak:
        _scan_fwd_bwd(name, base, gy)
    return peak.mib


def _scan_peak_isolated(name: str, sizes: ScanSizes) -> float | None:
    payload = json.dumps({"scan": name, "sizes": {k: getattr(sizes, k) for k in SCAN_SIZE_FIELDS}})
    proc = subprocess.run([sys.executable, "-m", "trajpred.bench.scan", "--worker", payload],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"scan memory worker for {name} failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])["fwd_bwd_peak_mib"]


def bench_scan(sizes: ScanSizes) -> list[dict]:
    """Forward and forward+backward time and memory of the scans on the same inputs.

    Memory: bytes autograd saves for the backward (:class:`SavedTensors`), and
    the RSS high-water mark of the first forward + backward (a fresh process
    per implementation unless ``sizes.isolate`` is off).
    """
    base, gy = _scan_case(sizes)
    outputs: dict[str, tuple[torch.Tensor, list[torch.Tensor]]] = {}
    rows = []
    for name in SCAN_IMPLS:
        fn = _scan_fn(name)
        peak = _scan_peak_isolated(name, sizes) if sizes.isolate else scan_peak(name, sizes)

        def forward() -> None:
            with torch.no_grad():
                fn(**base)

        fwd_s, _ = median_time(forward, reps=sizes.scan_reps, warmup=1)
        fb_s, _ = median_time(lambda: outputs.__setitem__(name, _scan_fwd_bwd(name, base, gy)),
                              reps=sizes.scan_reps, warmup=1)
        saved = SavedTensors(exclude=list(base.values()))
        _scan_fwd_bwd(name, base, gy, saved)
        rows.append({"impl": name, "forward_ms": 1e3 * fwd_s, "fwd_bwd_ms": 1e3 * fb_s,
                     "saved_for_backward_mib": saved.mib, "fwd_bwd_peak_mib": peak})
    y1, g1 = outputs["selective_scan_reference"]
    scale = float(y1.abs().max())
    max_dy = max_dg = 0.0
    for name in SCAN_IMPLS[:-1]:
        y0, g0 = outputs[name]
        dy = float((y0 - y1).abs().max())
        dg = max(float((a - b).abs().max() / b.abs().max().clamp(min=1e-30)) for a, b in zip(g0, g1))
        if not (dy <= 1e-4 * max(scale, 1.0) and dg <= 1e-3):
            raise AssertionError(f"{name} disagrees with the reference: max |dy| {dy:g}, max relative |dgrad| {dg:g}")
        max_dy, max_dg = max(max_dy, dy), max(max_dg, dg)
    ours, ops, ref = rows

    def ratio(slow: dict, key: str) -> float | None:
        return slow[key] / ours[key] if ours.get(key) and slow.get(key) else None

    for r in rows:
        r.update(max_abs_dy=max_dy, max_rel_dgrad=max_dg)
    keys = ("forward_ms", "fwd_bwd_ms", "saved_for_backward_mib", "fwd_bwd_peak_mib")
    return [*rows, *({"impl": f"ratio {label} / ours", **{k: ratio(slow, k) for k in keys}}
                     for label, slow in (("torch ops", ops), ("reference", ref)))]


SCAN_COLUMNS = (
    Column("impl", "scan"),
    Column("forward_ms", "forward ms", ",.2f"),
    Column("fwd_bwd_ms", "fwd+bwd ms", ",.2f"),
    Column("saved_for_backward_mib", "saved for bwd MiB", ",.1f"),
    Column("fwd_bwd_peak_mib", "fwd+bwd peak MiB", ",.1f"),
)


def report_scan(rows: list[dict], sizes: dict) -> str:
    """The scan table of :func:`bench_scan`'s rows; ``sizes``: the run's sizes (a dict)."""
    s = sizes
    return render(
        rows, SCAN_COLUMNS,
        title=(f"Selective scan on CPU, batch {s['scan_batch']} x d_inner {s['scan_d_inner']} x T {s['scan_len']} x "
               f"d_state {s['scan_d_state']} (median of {s['scan_reps']}); same inputs"),
        notes=(f"outputs agree: max |dy| {rows[0]['max_abs_dy']:.2e}, max relative |dgrad| "
               f"{rows[0]['max_rel_dgrad']:.2e}; peak = VmHWM - VmRSS over the first fwd+bwd"
               + (" in a fresh process per implementation." if s["isolate"] else " (in-process)."),),
    )


def main(argv: list[str] | None = None) -> None:
    """The memory worker: ``--worker '{"scan": name, "sizes": {...}}'`` prints the peak as JSON."""
    parser = argparse.ArgumentParser(prog="python -m trajpred.bench.scan", description=__doc__.split("\n\n")[0])
    parser.add_argument("--worker", required=True, help=argparse.SUPPRESS)
    job = json.loads(parser.parse_args(argv).worker)
    print(json.dumps({"fwd_bwd_peak_mib": scan_peak(job["scan"], SimpleNamespace(**job["sizes"]))}), flush=True)


if __name__ == "__main__":
    main()
