"""Model cost: parameters, training throughput, per-scene latency, peak memory.

``python -m trajpred.bench.model [--quick] [--data sim_round] [--threads N] [--compile] [--out results.json]``

For each of the 8 encoder x decoder x dynamics combinations of the proposed
model and H8's options in :data:`VARIANTS` (composed from ``conf/`` with
Hydra, exactly as ``run.py`` would), on a
synthetic batch of 128 samples x 11 agents built with
:func:`trajpred.data.synthetic.highway_batch`:

- parameters (trainable);
- training samples/s: forward + masked Gaussian NLL + backward + gradient
  clipping (5, as ``conf/trainer``) + Adam step, median step time of 3 steps
  after one warm-up step (the memory step);
- inference latency of one scene (one sample of 11 agents, eval mode,
  ``torch.no_grad``), median ms; and the inference cost per scene when 64
  scenes are predicted in one batch (the median batch time / 64), the
  serving cost of a test split or of many scenes at once;
- memory of a training step, two ways: (a) *saved for backward*: the distinct
  tensor storages autograd keeps between forward and backward (counted with
  ``torch.autograd.graph.saved_tensors_hooks``; parameters and inputs
  excluded), i.e. the activation memory, independent of the allocator; not
  available for Koopman dynamics, whose ``torch.func.jacrev`` refuses the
  hooks; (b) *train peak*: the resident-set high-water mark of the first
  training step above the resident set just before it (``VmHWM - VmRSS``,
  the mark reset via ``/proc/self/clear_refs``), in a fresh subprocess per
  combination so no earlier model's freed memory is reused: activations,
  autograd temporaries, gradients, Adam state and allocator overhead, not the
  interpreter, libraries, weights or batch (on CUDA:
  ``torch.cuda.max_memory_allocated`` above the allocation before the step);

plus every Table-1 baseline with its default config (the same measurements
with its own training loss; CV/CA latency only: nothing is trained) and the Mamba
selective scan (:func:`~trajpred.models.mamba.selective_scan`: the fused C kernel
where it builds), its torch-ops fallback (:func:`~trajpred.models.mamba.selective_scan_ops`,
vectorised with a manual backward) and the plain sequential loop under autograd
(:func:`~trajpred.models.mamba.selective_scan_reference`) on the same inputs,
at the encoder's size: 1408 agents (128 x 11) x d_inner 256 x T 15 x d_state 10
(time, saved-for-backward bytes and peak RSS, a fresh process per implementation).

``--compile`` adds the inference latency of the proposed H8 (mixed/graph/ssm)
and Seq2Seq after ``torch.compile`` (inductor, static shapes), beside the
eager latency of the same process, and the seconds the first compiled call
took.

``--threads N`` sets torch's intra-op threads (default: torch's, one per core).
On a machine shared with other jobs, oversubscribed OpenMP threads can make
small ops orders of magnitude slower; the header prints the load average.

``--quick`` (smoke test) runs everything in-process, 1 thread, with 4 samples
x 3 agents, short horizons, small models and one timed repetition.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import gc
import itertools
import json
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from trajpred.atomic import write_json_atomic
from trajpred.data.synthetic import highway_batch
from trajpred.bench import CONF, PeakRSS, SavedTensors, machine_info, machine_line, median_time
from trajpred.bench.scan import bench_scan, report_scan
from trajpred.text_table import Column, render
from trajpred.report.paper import TABLE1_ROWS

ENCODERS = ("mixed", "single")
DECODERS = ("graph", "nograph")
DYNAMICS = ("ssm", "koopman")
COMBOS: tuple[tuple[str, str, str], ...] = tuple(itertools.product(ENCODERS, DECODERS, DYNAMICS))
#: Options of H8 (graph decoder, ssm dynamics) beyond its defaults, each benchmarked as its own row:
#: label -> (encoder option, overrides).
VARIANTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "mixed/graph/ssm, agent frame (s20)": ("mixed", ("model.agent_frame=true",)),
    "gru/graph/ssm (s27: a GRU in place of Mamba)": ("gru", ()),
}
#: Every Table-1 baseline (paper order), each benchmarked with its default config.
BASELINES: tuple[str, ...] = tuple(key for key in TABLE1_ROWS if key != "proposed")


@dataclass(frozen=True)
class Sizes:
    """Benchmark sizes (full run or ``--quick``)."""

    batch_samples: int = 128
    nodes: int = 11
    train_warmup: int = 1
    train_steps: int = 3
    #: Stop timing training steps once this much time was spent (after at least 3).
    train_budget_s: float = 15.0
    latency_warmup: int = 3
    latency_reps: int = 15
    #: Scenes in one batch for the batched inference cost per scene.
    inference_batch: int = 64
    inference_reps: int = 5
    scan_batch: int = 1408
    scan_d_inner: int = 256
    scan_len: int = 15
    scan_d_state: int = 10
    scan_reps: int = 5
    isolate: bool = True  # one subprocess per combination (honest peak memory)
    #: Hydra overrides applied to every model (``--quick`` shrinks the models and horizons).
    overrides: tuple[str, ...] = ()
    #: torch intra-op threads (None: torch's default, one per core).
    threads: int | None = None
    #: Also time compiled inference (``--compile``) of :data:`COMPILED`.
    compile: bool = False


#: The models ``--compile`` times compiled: the paper's model and the baseline it is compared with most.
COMPILED: tuple[dict, ...] = ({"model": "proposed", "encoder": "mixed", "decoder": "graph", "dynamics": "ssm"},
                              {"model": "seq2seq", "encoder": None, "decoder": None, "dynamics": None})


FULL = Sizes()
QUICK = Sizes(batch_samples=4, nodes=3, train_warmup=1, train_steps=1, latency_warmup=1, latency_reps=2,
              inference_batch=3, inference_reps=1,
              scan_batch=64, scan_d_inner=32, scan_reps=1, isolate=False,
              overrides=("data.obs_len=4", "data.pred_len=3", "encoder.hidden=16", "model.control_dim=8"), threads=1)


# --------------------------------------------------------------------------- inputs


def compose_model_config(*, data: str, model: str = "proposed", encoder: str = "mixed", decoder: str = "graph",
                         dynamics: str = "ssm", overrides: tuple[str, ...] = ()):
    """The composed ``train`` config for one combination (as ``run.py`` composes it)."""
    from hydra import compose, initialize_config_dir

    import trajpred.config  # noqa: F401  (registers the ${tp.*} resolvers)

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("train", overrides=[f"data={data}", f"model={model}", f"encoder={encoder}",
                                           f"decoder={decoder}", f"dynamics={dynamics}", *overrides])


def build_model(cfg) -> torch.nn.Module:
    from hydra.utils import instantiate

    return instantiate(cfg.model)


def _hooks_supported(net: torch.nn.Module, batch) -> bool:
    """Whether a forward of ``net`` runs under saved-tensor hooks (``torch.func`` transforms do not)."""
    from torch_geometric.data import Batch

    one = Batch.from_data_list([batch.get_example(0)])
    try:
        with torch.autograd.graph.saved_tensors_hooks(lambda t: t, lambda t: t):
            net(one)
    except RuntimeError as err:
        if "saved tensor hooks" in str(err):
            return False
        raise
    return True


def _loss(net, pred, batch) -> torch.Tensor:
    """The training loss of :class:`~trajpred.lit.system.PredictionSystem` after its warm-up epochs."""
    from trajpred.models.losses import model_loss

    return model_loss(net, pred, batch, warmup=False)


def model_overrides(sizes: Sizes, model: str) -> tuple[str, ...]:
    """The size overrides that apply to ``model``: ``model.*`` keys size the proposed model only."""
    return tuple(o for o in sizes.overrides if model == "proposed" or not o.startswith("model."))


def make_train_step(net: torch.nn.Module, batch, params: list, *, name: str, sync=lambda: None):
    """One training step as the benchmarks time it: Adam, the training loss, backward, clip 5, step.

    Raises ``RuntimeError`` naming ``name`` on a non-finite loss.
    """
    opt = torch.optim.Adam(params, lr=1e-3)
    net.train()

    def train_step() -> None:
        opt.zero_grad(set_to_none=True)
        loss = _loss(net, net(batch), batch)
        if not torch.isfinite(loss):
            raise RuntimeError(f"{name}: non-finite loss {loss.item()} on the synthetic batch")
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 5.0)
        opt.step()
        sync()

    return train_step


# --------------------------------------------------------------------------- one model


def _label(model: str, encoder: str | None, decoder: str | None, dynamics: str | None,
           variant: str | None = None) -> str:
    """A benchmark row's name: the baseline's, the proposed model's parts, or one of :data:`VARIANTS`."""
    if variant is not None:
        return variant
    return model if model != "proposed" else f"{encoder}/{decoder}/{dynamics}"


def _bench_model(*, data: str, model: str, encoder: str | None, decoder: str | None, dynamics: str | None,
                 sizes: Sizes, variant: str | None = None) -> tuple[torch.nn.Module, int, int, float]:
    """The model as ``run.py`` composes it (seed 0) and the data's ``obs_len``, ``pred_len`` and step (s)."""
    torch.manual_seed(0)
    extra = VARIANTS[variant][1] if variant is not None else ()
    cfg = compose_model_config(data=data, model=model, encoder=encoder or "mixed", decoder=decoder or "graph",
                               dynamics=dynamics or "ssm", overrides=(*model_overrides(sizes, model), *extra))
    return build_model(cfg), int(cfg.data.obs_len), int(cfg.data.pred_len), 1.0 / float(cfg.data.sample_rate)


def bench_one(*, data: str, model: str, encoder: str | None, decoder: str | None, dynamics: str | None,
              sizes: Sizes, variant: str | None = None) -> dict:
    """All measurements of one model, in this process (at the current torch thread count)."""
    net, obs_len, pred_len, dt = _bench_model(data=data, model=model, encoder=encoder, decoder=decoder,
                                              dynamics=dynamics, sizes=sizes, variant=variant)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    net.to(device)
    params = [p for p in net.parameters() if p.requires_grad]
    row: dict[str, object] = {
        "model": _label(model, encoder, decoder, dynamics, variant),
        "kind": model, "encoder": encoder, "decoder": decoder, "dynamics": dynamics,
        "params": sum(p.numel() for p in params),
        "batch_samples": sizes.batch_samples, "nodes": sizes.nodes, "obs_len": obs_len, "pred_len": pred_len,
        "device": str(device),
    }

    def sync() -> None:
        if device.type == "cuda":
            torch.cuda.synchronize()

    if params:
        batch = highway_batch(samples=sizes.batch_samples, nodes=sizes.nodes, obs_len=obs_len,
                                pred_len=pred_len, dt=dt, seed=1).to(device)
        train_step = make_train_step(net, batch, params, name=str(row["model"]), sync=sync)

        # The first step (fresh process: nothing cached by the allocator yet) gives the memory.
        saved = SavedTensors(exclude=[*params, *(v for _, v in batch if torch.is_tensor(v))])
        if not _hooks_supported(net, batch):
            saved = contextlib.nullcontext()  # torch.func (Koopman Jacobian) refuses saved-tensor hooks
        if device.type == "cuda":
            torch.cuda.reset_peak_memory_stats()
            before = torch.cuda.memory_allocated()
            with saved:
                train_step()
            row["train_peak_mib"] = (torch.cuda.max_memory_allocated() - before) / 2**20
            row["memory_method"] = "cuda max_memory_allocated - allocated before the first step"
        else:
            with PeakRSS() as peak, saved:
                train_step()
            row["train_peak_mib"] = peak.mib
            row["memory_method"] = "VmHWM - VmRSS over the first training step (clear_refs reset)"
        row["saved_for_backward_mib"] = saved.mib if isinstance(saved, SavedTensors) else None
        for _ in range(sizes.train_warmup - 1):
            train_step()
        t0 = time.perf_counter()
        train_step()
        steps = [time.perf_counter() - t0]
        while len(steps) < sizes.train_steps and (len(steps) < 3 or sum(steps) < sizes.train_budget_s):
            t0 = time.perf_counter()
            train_step()
            steps.append(time.perf_counter() - t0)
        step_s = statistics.median(steps)
        row["train_step_s"] = step_s
        row["train_samples_per_s"] = sizes.batch_samples / step_s
        row["train_step_times_s"] = steps
        row["train_spread"] = max(steps) / min(steps)
        del train_step, batch
        gc.collect()

    scene = highway_batch(samples=1, nodes=sizes.nodes, obs_len=obs_len, pred_len=pred_len, dt=dt,
                            seed=2).to(device)
    net.eval()

    def infer(inputs) -> None:
        with torch.no_grad():
            pred = net(inputs)
        if not torch.isfinite(pred.mean).all():
            raise RuntimeError(f"{row['model']}: non-finite prediction on the synthetic scene")
        sync()

    lat_s, lats = median_time(lambda: infer(scene), reps=sizes.latency_reps, warmup=sizes.latency_warmup)
    row["latency_ms"] = 1e3 * lat_s
    row["latency_p90_ms"] = 1e3 * statistics.quantiles(lats, n=10)[-1] if len(lats) >= 2 else 1e3 * lat_s
    scenes = highway_batch(samples=sizes.inference_batch, nodes=sizes.nodes, obs_len=obs_len, pred_len=pred_len,
                           dt=dt, seed=3).to(device)
    batch_s, _ = median_time(lambda: infer(scenes), reps=sizes.inference_reps, warmup=1)
    row["inference_batch"] = sizes.inference_batch
    row["batched_ms_per_scene"] = 1e3 * batch_s / sizes.inference_batch
    row["torch_threads"] = torch.get_num_threads()
    return row


def bench_compiled(*, data: str, model: str, encoder: str | None, decoder: str | None, dynamics: str | None,
                   sizes: Sizes) -> dict:
    """Eager and ``torch.compile``d inference latency of one model on the same scene, in this process."""
    net, obs_len, pred_len, dt = _bench_model(data=data, model=model, encoder=encoder, decoder=decoder,
                                              dynamics=dynamics, sizes=sizes)
    net.eval()
    scene = highway_batch(samples=1, nodes=sizes.nodes, obs_len=obs_len, pred_len=pred_len, dt=dt, seed=2)
    with torch.no_grad():
        eager_mean = net(scene).mean
        eager_s, _ = median_time(lambda: net(scene), reps=sizes.latency_reps, warmup=sizes.latency_warmup)
        net.compile(dynamic=False)
        t0 = time.perf_counter()
        compiled_mean = net(scene).mean
        compile_s = time.perf_counter() - t0
        compiled_s, _ = median_time(lambda: net(scene), reps=sizes.latency_reps, warmup=sizes.latency_warmup)
    return {"model": _label(model, encoder, decoder, dynamics),
            "eager_ms": 1e3 * eager_s, "compiled_ms": 1e3 * compiled_s, "speedup": eager_s / compiled_s,
            "compile_s": compile_s, "max_abs_diff_m": float((compiled_mean - eager_mean).abs().max())}


COMPILED_COLUMNS = (
    Column("model", "model"),
    Column("eager_ms", "eager ms/scene", ".2f"),
    Column("compiled_ms", "compiled ms/scene", ".2f"),
    Column("speedup", "speed-up", ".2f"),
    Column("compile_s", "first call s", ".0f"),
    Column("max_abs_diff_m", "max |diff| m", ".1e"),
)


def _bench_isolated(spec: dict, sizes: Sizes) -> dict:
    """:func:`bench_one` in a fresh interpreter (so peak memory is not shared across models)."""
    payload = json.dumps({"spec": spec, "sizes": sizes.__dict__})
    proc = subprocess.run([sys.executable, "-m", "trajpred.bench.model", "--worker", payload],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark worker for {spec} failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}")
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"benchmark worker for {spec} printed no result:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")


# --------------------------------------------------------------------------- driver


MODEL_COLUMNS = (
    Column("model", "model (encoder/decoder/dynamics)"),
    Column("params", "params", ",d"),
    Column("train_samples_per_s", "train samples/s", ",.1f"),
    Column("train_step_s", "train step s", ".3f"),
    Column("train_spread", "max/min", ".2f"),
    Column("latency_ms", "latency ms/scene", ".2f"),
    Column("latency_p90_ms", "p90 ms", ".2f"),
    Column("batched_ms_per_scene", "batched ms/scene", ".2f"),
    Column("saved_for_backward_mib", "saved for bwd MiB", ",.0f"),
    Column("train_peak_mib", "train peak MiB", ",.0f"),
)
def run(*, quick: bool = False, data: str = "sim_round", combos=COMBOS, baselines=BASELINES,
        sizes: Sizes | None = None, threads: int | None = None, compile: bool = False, log=print) -> dict:
    """Run the model benchmark; returns ``{"machine", "sizes", "models", "scan", "compiled"}``."""
    sizes = sizes or (QUICK if quick else FULL)
    if threads is not None:
        sizes = dataclasses.replace(sizes, threads=threads)
    if compile:
        sizes = dataclasses.replace(sizes, compile=True)
    previous_threads = torch.get_num_threads()
    if sizes.threads:
        torch.set_num_threads(sizes.threads)
    try:
        return _run(data=data, combos=combos, baselines=baselines, sizes=sizes, log=log)
    finally:
        torch.set_num_threads(previous_threads)


def _run(*, data: str, combos, baselines, sizes: Sizes, log) -> dict:
    info = machine_info()
    log(machine_line(info))
    t0 = time.perf_counter()
    specs = [{"model": "proposed", "encoder": e, "decoder": d, "dynamics": y} for e, d, y in combos]
    specs += [{"model": "proposed", "encoder": enc, "decoder": "graph", "dynamics": "ssm", "variant": v}
              for v, (enc, _) in VARIANTS.items()]
    specs += [{"model": b, "encoder": None, "decoder": None, "dynamics": None} for b in baselines]
    rows = []
    for spec in specs:
        row = _bench_isolated({**spec, "data": data}, sizes) if sizes.isolate else bench_one(data=data, sizes=sizes, **spec)
        rows.append(row)
        train = f"{row['train_samples_per_s']:.1f} train samples/s, " if "train_samples_per_s" in row else ""
        log(f"  {row['model']}: {train}{row['latency_ms']:.2f} ms/scene, "
            f"{row['batched_ms_per_scene']:.2f} ms/scene batched")
    scan = bench_scan(sizes)
    compiled = []
    for spec in COMPILED if sizes.compile else ():
        row = (_bench_isolated({**spec, "data": data, "compiled": True}, sizes) if sizes.isolate
               else bench_compiled(data=data, sizes=sizes, **spec))
        compiled.append(row)
        log(f"  {row['model']} compiled: {row['compiled_ms']:.2f} ms/scene (eager {row['eager_ms']:.2f})")
    return {"machine": info, "data": data, "sizes": sizes.__dict__, "models": rows, "scan": scan,
            "compiled": compiled, "wall_s": time.perf_counter() - t0}


def report(result: dict) -> str:
    s = result["sizes"]
    counts = sorted({len(r["train_step_times_s"]) for r in result["models"] if "train_step_times_s" in r})
    n_steps = "-".join(str(c) for c in (counts[0], counts[-1]) if c) if counts else "0"
    if counts and counts[0] == counts[-1]:
        n_steps = str(counts[0])
    models = render(
        result["models"], MODEL_COLUMNS,
        title=(f"Model cost, data={result['data']} shapes (T_obs {result['models'][0]['obs_len']}, T_pred "
               f"{result['models'][0]['pred_len']}); training batch {s['batch_samples']} samples x {s['nodes']} "
               f"agents; latency: one scene of {s['nodes']} agents; batched: {s['inference_batch']} scenes in one "
               "batch"),
        notes=("train: forward + the model's loss after warm-up (Gaussian NLL; mixture NLL for MTP-GO, "
               "winner-takes-all for mmTransformer, the ELBO for Trajectron++, MSE for point predictors) "
               "+ backward + clip 5 + Adam, median of "
               f"{n_steps} steps after {s['train_warmup']} warm-up; latency: eval, no_grad, median of "
               f"{s['latency_reps']}; batched: median batch time of {s['inference_reps']} over the scenes; max/min: "
               "slowest over fastest timed step (far above 1: the machine was busy); CV/CA train nothing.",
               "saved for bwd: distinct tensor storages autograd keeps for the backward (saved_tensors_hooks; "
               "parameters and inputs excluded) = activation memory, allocator-independent; '-' for Koopman "
               "(torch.func.jacrev refuses the hooks).",
               "train peak: resident-set high-water mark of the first training step above the resident set before it "
               "(VmHWM - VmRSS, /proc/self/clear_refs reset"
               + (", fresh process per model" if s["isolate"] else ", in-process") + "): activations, autograd "
               "temporaries, gradients, Adam state, allocator overhead."),
    )
    out = f"{models}\n\n{report_scan(result['scan'], s)}"
    if result.get("compiled"):
        out += "\n\n" + render(result["compiled"], COMPILED_COLUMNS,
                               title="Inference after torch.compile (inductor, static shapes), same scene, same process",
                               notes=("first call s: the compiling call; max |diff|: compiled against eager "
                                      "predicted positions.",))
    return out


def main(argv: list[str] | None = None) -> dict | None:
    parser = argparse.ArgumentParser(prog="python -m trajpred.bench.model", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes, in-process (smoke test)")
    parser.add_argument("--data", default="sim_round", choices=("sim_round", "sim_highway"),
                        help="dataset config whose shapes (obs_len, pred_len, dt) the models get")
    parser.add_argument("--threads", type=int, help="torch intra-op threads (default: torch's, one per core; "
                        "quick: 1)")
    parser.add_argument("--compile", action="store_true", help="also time torch.compile'd inference of H8 and "
                        "Seq2Seq (minutes of compiling)")
    parser.add_argument("--out", type=Path, help="also write the results as JSON (atomically)")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        job = json.loads(args.worker)
        sizes = Sizes(**{**job["sizes"], "overrides": tuple(job["sizes"]["overrides"])})
        if sizes.threads:
            torch.set_num_threads(sizes.threads)
        spec = dict(job["spec"])
        data = spec.pop("data")
        bench = bench_compiled if spec.pop("compiled", False) else bench_one
        print(json.dumps(bench(data=data, sizes=sizes, **spec)), flush=True)
        return None
    result = run(quick=args.quick, data=args.data, threads=args.threads, compile=args.compile)
    print()
    print(report(result), flush=True)
    print(f"\n(total {result['wall_s']:.0f} s)")
    if args.out:
        write_json_atomic(args.out, result)
        print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
