"""mcstn benchmark suite: measures speed on the current machine and writes
``benchmarks/results/latest.json`` plus a table. Run: ``make bench`` or
``python benchmarks/run.py [--device cuda] [--threads N] [--quick]``.

Nothing here is a unit test; numbers depend on the machine, which the report names.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from mcstn.config import ExperimentConfig
from mcstn.data.tracklets import Tracklet
from mcstn.hardware import cpu_info, resolve_precision
from mcstn.model import MCSTN, MCSTNLoss, count_flops, encode_targets
from mcstn.model.flops import example_inputs, flop_counter
from mcstn.runtime import retain_freed_memory
from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep

RESULTS = Path(__file__).resolve().parent / "results"


def machine_info(device: torch.device) -> dict:
    """The machine every figure was measured on: CPU model, its speed-relevant flags (AVX2,
    AVX-512, AMX, ...), torch's CPU dispatch level, native bf16 or not (mcstn.hardware)."""
    info = {
        **cpu_info().as_dict(),
        "logical_cores": os.cpu_count(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "device": str(device),
        "threads": torch.get_num_threads(),
        "retain_freed_memory": retain_freed_memory(),  # mcstn.runtime, as the CLI sets it
    }
    if device.type == "cuda":
        info["gpu"] = torch.cuda.get_device_name(device)
    return info


def prepare_process(parser: argparse.ArgumentParser, args: argparse.Namespace) -> torch.device:
    """What each benchmark script does first: the runtime the ``mcstn`` command sets up (freed
    memory retained, ``mcstn.runtime``), ``--threads`` torch threads if given, and the
    ``--device`` (an argument error where CUDA is asked for and missing)."""
    retain_freed_memory()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: no CUDA device is available")
    return device


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed(fn, runs: int, warmup: int, device: torch.device) -> list[float]:
    """Seconds per call of ``fn`` over ``runs`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    sync(device)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        sync(device)
        times.append(time.perf_counter() - start)
    return times


def best_block_medians(
    variants: dict, blocks: int, calls: int, warmup: int = 1, device="cpu"
) -> dict:
    """Per variant: the best (min) over ``blocks`` of the median of ``calls`` timed calls
    (``timed``, which syncs on CUDA), in seconds. Blocks alternate between the variants, so a
    slow moment of the machine hits all of them alike."""
    device = torch.device(device)
    medians: dict[str, list[float]] = {name: [] for name in variants}
    for fn in variants.values():
        timed(fn, 0, warmup, device)
    for _ in range(blocks):
        for name, fn in variants.items():
            medians[name].append(statistics.median(timed(fn, calls, 0, device)))
    return {name: min(values) for name, values in medians.items()}


def matmul_rate(
    device: torch.device, sizes=(256, 512, 1024, 2048), runs: int = 10, repeats: int = 3
) -> dict:
    """Best measured float32 matrix-multiply rate (FLOP/s) over several sizes: for each size the
    fastest of ``repeats`` blocks of ``runs`` calls (min per call), then the best size."""
    per_size = {}
    for size in sizes:
        a = torch.randn(size, size, device=device)
        b = torch.randn(size, size, device=device)
        out = torch.empty(size, size, device=device)
        best = min(
            min(timed(lambda a=a, b=b, out=out: torch.mm(a, b, out=out), runs, 2, device))
            for _ in range(repeats)
        )
        per_size[size] = 2 * size**3 / best
    size = max(per_size, key=per_size.get)
    return {"rate": per_size[size], "size": size, "per_size": per_size}


def conv_rate(device: torch.device, cfg, batches=(1, 32), runs: int = 10, repeats: int = 3):
    """Best measured rate (FLOP/s) of the model's dominant layer: Conv3x3 C→C on the G×G BEV
    canvas (128→128, 32×32 by default), channels-last and NCHW, for each batch size."""
    c, g = cfg.feature_dim, cfg.grid_size
    conv = torch.nn.Conv2d(c, c, 3, padding=1, bias=False).to(device).eval()
    result = {}
    with torch.inference_mode():
        for batch in batches:
            x = torch.randn(batch, c, g, g, device=device)
            flops = 2 * batch * c * c * 9 * g * g
            for layout, inp in (
                ("channels_last", x.contiguous(memory_format=torch.channels_last)),
                ("nchw", x),
            ):
                best = min(
                    min(timed(lambda inp=inp: conv(inp), runs, 2, device)) for _ in range(repeats)
                )
                result[f"b{batch}_{layout}"] = flops / best
    key = max(result, key=result.get)
    return {"rate": max(result.values()), "best": key, "per_case": result}


def measure_rates(cfg, device, results, quick: bool) -> float:
    """Fill the rate fields and return the floor rate (FLOP/s): the best achievable rate seen,
    over matmuls of several sizes and the model's own BEV convolution."""
    mm = matmul_rate(device, sizes=(256, 512, 1024) if quick else (256, 512, 1024, 2048))
    conv = conv_rate(device, cfg.model, batches=(1,) if quick else (1, 32))
    results["matmul_gflops"] = mm["rate"] / 1e9
    results["matmul_best_size"] = mm["size"]
    results["matmul_gflops_per_size"] = {str(k): v / 1e9 for k, v in mm["per_size"].items()}
    results["conv_gflops"] = conv["rate"] / 1e9
    results["conv_best_case"] = conv["best"]
    results["conv_gflops_per_case"] = {k: v / 1e9 for k, v in conv["per_case"].items()}
    rate = max(mm["rate"], conv["rate"])
    results["floor_rate_gflops"] = rate / 1e9
    results["floor_rate_source"] = "matmul" if mm["rate"] >= conv["rate"] else "conv3x3"
    return rate


def rate_probe(cfg, device, results, calls: int = 5):
    """A quick re-measurement of the floor rate (FLOP/s): the case that set it (matmul at its
    best size, or the BEV conv at its best batch and layout), fastest of ``calls`` calls."""
    if results["floor_rate_source"] == "matmul":
        size = results["matmul_best_size"]
        a, b = torch.randn(size, size, device=device), torch.randn(size, size, device=device)
        out = torch.empty(size, size, device=device)
        flops = 2 * size**3

        def call():
            torch.mm(a, b, out=out)

    else:
        c, g = cfg.model.feature_dim, cfg.model.grid_size
        batch, layout = results["conv_best_case"][1:].split("_", 1)
        conv = torch.nn.Conv2d(c, c, 3, padding=1, bias=False).to(device).eval()
        x = torch.randn(int(batch), c, g, g, device=device)
        if layout == "channels_last":
            x = x.contiguous(memory_format=torch.channels_last)
        flops = 2 * int(batch) * c * c * 9 * g * g

        def call():
            with torch.inference_mode():
                conv(x)

    return lambda: flops / min(timed(call, calls, 1, device))


def paired_with_rate(fn, flops: float, probe, blocks: int, per_block: int, device):
    """Time ``fn`` in ``blocks`` blocks, each right after a ``probe`` of the floor rate.
    → (all call times, per block: block median / (flops / rate just measured)). The ratio of
    two figures measured within the same second does not move with the machine's drift, as
    a median over minutes against the best rate of another minute does."""
    times, ratios = [], []
    for _ in range(blocks):
        rate = probe()
        block = timed(fn, per_block, 0, device)
        times += block
        ratios.append(statistics.median(block) / (flops / rate))
    return times, ratios


def paired_runs(fn, flops: float, probe, runs: int, device):
    """``paired_with_rate`` over ``runs`` calls in 8 blocks (1 block below 8 runs)."""
    blocks = 8 if runs >= 8 else 1
    return paired_with_rate(fn, flops, probe, blocks, runs // blocks, device)


def realistic_scan(rng: np.random.Generator, object_box: np.ndarray, n: int = 120_000):
    """About ``n`` points like a KITTI scan: ground rings falling off with range, walls and
    an object's surface (sensor frame, metres)."""
    ranges = rng.gamma(2.0, 9.0, size=int(n * 0.8)) + 2.0
    angles = rng.uniform(-np.pi, np.pi, size=len(ranges))
    ground = np.column_stack(
        [ranges * np.cos(angles), ranges * np.sin(angles), rng.normal(-1.73, 0.03, len(ranges))]
    )
    walls = np.column_stack(
        [
            rng.uniform(-40, 60, n // 10),
            rng.choice([-12.0, 12.0], n // 10),
            rng.uniform(-1.7, 3, n // 10),
        ]
    )
    local = rng.uniform(-0.5, 0.5, size=(n - len(ground) - len(walls), 3))
    local *= object_box[[4, 3, 5]]
    c, s = np.cos(object_box[6]), np.sin(object_box[6])
    obj = (
        np.column_stack(
            [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]]
        )
        + object_box[:3]
    )
    xyz = np.concatenate([ground, walls, obj])
    return np.column_stack([xyz, rng.uniform(0, 1, len(xyz))]).astype(np.float32)


class InMemoryDataset:
    """Tracklets over scans already in memory (for throughput without disk I/O)."""

    name = "memory"

    def __init__(self, scans: list[np.ndarray], boxes: np.ndarray, tracklets: int) -> None:
        self.scans = scans
        self.tracklets = [
            Tracklet("memory", k, k, "Car", list(range(len(scans))), boxes)
            for k in range(tracklets)
        ]

    def load_points(self, tracklet, index):
        return self.scans[index]


def bench_model(cfg, device, runs, results, rate: float) -> MCSTN:
    torch.manual_seed(0)
    model = MCSTN(cfg.model).to(device).eval()
    template, search = example_inputs(cfg.model, 1, device)
    flops, _ = count_flops(model, (template, search))
    with torch.inference_mode():
        timed(lambda: model(template, search), 0, 20, device)  # warm-up
        times, ratios = paired_runs(
            lambda: model(template, search), flops, results["_probe"], runs, device
        )
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(20):
            model(template, search)
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    results["forward_flops"] = flops
    results["model_vs_floor"] = statistics.median(ratios)  # paired with the rate, per block
    results["model_page_faults"] = faults / 20  # minor faults per forward (mcstn.runtime)
    results["model_latency_ms"] = 1000 * statistics.median(times)
    results["model_latency_min_ms"] = 1000 * min(times)
    results["model_latency_p90_ms"] = 1000 * float(np.percentile(times, 90))
    return model


def bench_end_to_end(cfg, model, device, frames, results) -> None:
    rng = np.random.default_rng(0)
    box = np.array([12.0, 2.0, -0.98, 1.6, 3.9, 1.5, 0.3])
    scans, boxes = [], []
    for i in range(10):
        current = box.copy()
        current[0] += 0.5 * i
        scans.append(realistic_scan(rng, current))
        boxes.append(current)
    tracker = Tracker(model, cfg, device)
    tracker.init(scans[0], boxes[0])
    index = iter(range(10**9))
    times = timed(lambda: tracker.track(scans[next(index) % 10]), frames, 10, device)
    results["scan_points"] = int(np.mean([len(s) for s in scans]))
    results["end_to_end_ms"] = 1000 * statistics.median(times)
    results["end_to_end_fps"] = 1.0 / statistics.median(times)
    results["_scans"] = (scans, np.array(boxes))
    bench_tracking_forward(cfg, model, device, frames, results, scans, boxes)


def tracking_inputs(cfg, scans, boxes, device) -> tuple[torch.Tensor, torch.Tensor]:
    """The (template, search) points a Tracker feeds its network on the second scan."""
    from mcstn.tracking.state import check_points, crop_settings, start_state, step_inputs

    settings = crop_settings(cfg.tracker, cfg.model)
    state = start_state(scans[0], boxes[0], settings, np.random.default_rng(0))
    step = step_inputs(state, check_points(scans[1]), settings, cfg.model, cfg.tracker.min_points)
    template = torch.from_numpy(step.template[None]).to(device)
    search = torch.from_numpy(step.search[None]).to(device)
    return template, search


def bench_tracking_forward(cfg, model, device, runs, results, scans, boxes) -> None:
    """The network call of one tracking step (``forward_peak`` on a real search region, as
    the Tracker makes it), its FLOPs and what the rest of a frame costs."""
    template, search = tracking_inputs(cfg, scans, boxes, device)
    with torch.inference_mode(), flop_counter() as counter:
        model.forward_peak(template, search)
    flops = counter.get_total_flops()
    with torch.inference_mode():
        timed(lambda: model.forward_peak(template, search), 0, 20, device)  # warm-up
        times, ratios = paired_runs(
            lambda: model.forward_peak(template, search), flops, results["_probe"], runs, device
        )
    results["tracking_forward_flops"] = flops
    results["tracking_forward_ms"] = 1000 * statistics.median(times)
    results["tracking_floor_ms"] = 1000 * flops / results["_rate"]
    results["tracking_vs_floor"] = statistics.median(ratios)
    # what is not the network: finite check, crops, sampling, tensor conversion, decoding
    results["end_to_end_overhead_ms"] = results["end_to_end_ms"] - results["tracking_forward_ms"]


def bench_onnx(cfg, model, device, runs, results) -> None:
    """Latency of the exported graph under onnxruntime (pillar pre-step included, B = 1) and
    end-to-end FPS of a Tracker running it. Skipped without onnxruntime or off the CPU."""
    from mcstn.export.onnx import OnnxNetwork, export_onnx, max_abs_difference, onnx_available

    if not onnx_available() or device.type != "cpu":
        results["onnx"] = (
            "skipped (onnxruntime not installed)"
            if device.type == "cpu"
            else ("skipped (CPU only)")
        )
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = export_onnx(model, Path(tmp) / "model.onnx")
        net = OnnxNetwork(path, cfg.model, threads=torch.get_num_threads())
    template, search = example_inputs(cfg.model, 1, "cpu")
    times = timed(lambda: net(template, search), runs, 20, device)
    with torch.inference_mode():
        results["onnx_max_abs_diff"] = max_abs_difference(
            model(template, search)[-1], net(template, search)[-1]
        )
    results["onnx_latency_ms"] = 1000 * statistics.median(times)
    scans, _ = results["_scans"]
    box = np.array([12.0, 2.0, -0.98, 1.6, 3.9, 1.5, 0.3])
    tracker = Tracker(net, cfg, "cpu")
    tracker.init(scans[0], box)
    index = iter(range(10**9))
    times = timed(lambda: tracker.track(scans[next(index) % 10]), runs, 10, device)
    results["onnx_fps"] = 1.0 / statistics.median(times)


def bench_batched(
    cfg, model, device, tracklets, results, key="batched_eval_fps", repeats: int = 3
) -> None:
    """``track_lockstep`` over ``tracklets`` tracklets, ``repeats`` whole runs: the median
    frames/s goes under ``key``, every run's under ``key + "_runs"`` (one run lasts seconds,
    so a slow phase of the machine can cover it). For float32, one more, untimed run counts
    the FLOPs the network executes per frame on those batches (their real search regions,
    padded to each batch's largest pillar count): ``batched_eval_flops_per_frame``."""
    scans, boxes = results["_scans"]
    dataset = InMemoryDataset(scans, boxes, tracklets)
    track_lockstep(model, cfg, dataset, dataset.tracklets[:4], device, progress=False)  # warm-up
    runs = [
        track_lockstep(model, cfg, dataset, dataset.tracklets, device, progress=False).fps
        for _ in range(repeats)
    ]
    results[key] = statistics.median(runs)
    results[key + "_runs"] = runs
    results["batched_eval_tracklets"] = tracklets
    results["batched_eval_batch_size"] = cfg.eval.batch_size
    if cfg.tracker.precision == "fp32":
        with flop_counter() as counter:
            outcome = track_lockstep(model, cfg, dataset, dataset.tracklets, device, progress=False)
        # frame 0 of each tracklet is the given box: no network call
        network_frames = outcome.frames - len(outcome.runs)
        results["batched_eval_flops_per_frame"] = counter.get_total_flops() / network_frames


def bench_bf16(cfg, model, device, runs, tracklets, results, repeats: int = 3) -> None:
    """bfloat16 autocast end to end and batched, whatever the hardware (``bf16-force``; plain
    ``tracker.precision=bf16`` runs float32 where bf16 is not native: ``bf16_native``)."""
    bf16 = copy.deepcopy(cfg)
    bf16.tracker.precision = "bf16-force"
    results["bf16_native"] = resolve_precision("bf16", device) == "bf16"
    scans, boxes = results["_scans"]
    tracker = Tracker(model, bf16, device)
    tracker.init(scans[0], boxes[0])
    index = iter(range(10**9))
    times = timed(lambda: tracker.track(scans[next(index) % 10]), runs, 10, device)
    results["end_to_end_bf16_fps"] = 1.0 / statistics.median(times)
    bench_batched(bf16, model, device, tracklets, results, "batched_eval_bf16_fps", repeats)


def bench_compiled(cfg, model, device, runs, results) -> None:
    """The opt-in ``tracker.compile=true`` path (TorchInductor): compile time of the first
    frame, then end-to-end FPS and the dense forward's latency."""
    from mcstn.model.compiled import compile_network

    compiled_cfg = copy.deepcopy(cfg)
    compiled_cfg.tracker.compile = True
    scans, boxes = results["_scans"]
    tracker = Tracker(model, compiled_cfg, device)
    tracker.init(scans[0], boxes[0])
    start = time.perf_counter()
    tracker.track(scans[1])
    results["compile_s"] = time.perf_counter() - start
    if tracker.model.failed is not None:
        results["compiled"] = f"skipped ({tracker.model.failed})"
        return
    index = iter(range(10**9))
    times = timed(lambda: tracker.track(scans[next(index) % 10]), runs, 10, device)
    results["end_to_end_compiled_fps"] = 1.0 / statistics.median(times)
    network = compile_network(model)
    template, search = example_inputs(cfg.model, 1, device)
    with torch.inference_mode():
        timed(lambda: network(template, search), 0, 3, device)  # warm-up (compiles)
        times, ratios = paired_runs(
            lambda: network(template, search),
            results["forward_flops"],
            results["_probe"],
            runs,
            device,
        )
    results["model_latency_compiled_ms"] = 1000 * statistics.median(times)
    results["model_compiled_vs_floor"] = statistics.median(ratios)


def bench_training(cfg, device, steps, results, rate: float, probe) -> None:
    torch.manual_seed(0)
    model = MCSTN(cfg.model).to(device).train()
    loss_fn = MCSTNLoss(cfg.model)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.train.lr)
    batch = cfg.train.batch_size
    template, search = example_inputs(cfg.model, batch, device)
    gt = torch.zeros(batch, 4, device=device)
    gt[:, 0] = 0.4
    size = torch.tensor([[1.6, 3.9, 1.5]], device=device).repeat(batch, 1)
    targets = encode_targets(gt, size, cfg.model)

    def step():
        predictions = model(template, search)
        loss, _ = loss_fn(predictions, targets)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    with torch.no_grad(), flop_counter() as counter:
        model(template, search)  # training-mode forward: every supervised stage
    train_flops = counter.get_total_flops()
    timed(step, 0, 2, device)  # warm-up
    # forward + backward = 3x the forward FLOPs; each step paired with a rate probe
    times, ratios = paired_with_rate(step, 3 * train_flops, probe, steps, 1, device)
    results["train_forward_flops_per_sample"] = train_flops / batch
    results["train_samples_per_s"] = batch / statistics.median(times)
    results["train_floor_samples_per_s"] = rate / (3 * train_flops / batch)
    results["train_vs_floor"] = 1.0 / statistics.median(ratios)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--no-onnx", action="store_true", help="skip the onnxruntime numbers")
    parser.add_argument(
        "--compile",
        action="store_true",
        help="also measure the opt-in torch.compile path (compiles for a few minutes first)",
    )
    parser.add_argument("--out", default=str(RESULTS / "latest.json"))
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)
    cfg = ExperimentConfig()
    runs = 50 if args.quick else 200
    results: dict = {"machine": machine_info(device), "config": "default (release numbers)"}
    rate = measure_rates(cfg, device, results, args.quick)
    results["_rate"] = rate
    probe = results["_probe"] = rate_probe(cfg, device, results)
    model = bench_model(cfg, device, runs, results, rate)
    results["flop_floor_ms"] = 1000 * results["forward_flops"] / rate
    bench_end_to_end(cfg, model, device, runs, results)
    if not args.no_onnx:
        bench_onnx(cfg, model, device, runs, results)
    repeats = 1 if args.quick else 3
    bench_batched(cfg, model, device, 32 if args.quick else 128, results, repeats=repeats)
    bench_bf16(cfg, model, device, runs, 32 if args.quick else 128, results, repeats)
    if args.compile:
        bench_compiled(cfg, model, device, runs, results)
    results.pop("_scans")
    results.pop("_rate")
    results.pop("_probe")
    # batched floor: the FLOPs the network executed per frame in lockstep (real search
    # regions along the runs' tracks, padded per batch), at the floor rate
    results["batched_floor_fps"] = rate / results["batched_eval_flops_per_frame"]
    bench_training(cfg, device, 3 if args.quick else 8, results, rate, probe)
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(format_table(results))
    print(f"wrote {out}")
    return 0


def _spread(r: dict, key: str) -> str:
    """ "median of N runs: lo–hi; " for a key measured over several runs, else ""."""
    runs = r.get(key + "_runs", [])
    if len(runs) < 2:
        return ""
    return f"median of {len(runs)} runs: {min(runs):.1f}-{max(runs):.1f}; "


def _cpu_flags(m: dict) -> str:
    """ "avx2 fma | torch AVX2 | no native bf16" (older results lack the keys)."""
    if "cpu_flags" not in m:
        return "not recorded"
    bf16 = "native bf16" if m["native_bf16"] else "no native bf16 (no AMX-BF16 / AVX512-BF16)"
    return f"{' '.join(m['cpu_flags']) or '-'} | torch {m['torch_cpu_capability']} | {bf16}"


def format_table(r: dict) -> str:
    m = r["machine"]
    rows = [
        ("machine", f"{m['cpu']} | {m['threads']} threads | torch {m['torch']} | {m['device']}"),
        ("CPU flags", _cpu_flags(m)),
        (
            "matmul rate",
            f"{r['matmul_gflops']:.1f} GFLOP/s (float32, best of sizes: {r['matmul_best_size']})",
        ),
        (
            "conv rate",
            f"{r['conv_gflops']:.1f} GFLOP/s (Conv3x3 128->128 @32x32, {r['conv_best_case']})",
        ),
        ("floor rate", f"{r['floor_rate_gflops']:.1f} GFLOP/s ({r['floor_rate_source']})"),
        ("forward FLOPs", f"{r['forward_flops'] / 1e9:.2f} GFLOP (B=1, eval)"),
        (
            "model latency",
            f"{r['model_latency_ms']:.1f} ms median, {r['model_latency_p90_ms']:.1f} ms p90",
        ),
        (
            "FLOP floor",
            f"{r['flop_floor_ms']:.1f} ms -> model at {r['model_vs_floor']:.2f}x the floor",
        ),
        (
            "tracking step",
            f"{r['tracking_forward_ms']:.1f} ms network ({r['tracking_forward_flops'] / 1e9:.2f}"
            f" GFLOP, real search region, peak-only head) -> {r['tracking_vs_floor']:.2f}x "
            f"its floor",
        ),
        (
            "end to end",
            f"{r['end_to_end_fps']:.1f} FPS ({r['scan_points']} points per scan; "
            f"{r['end_to_end_overhead_ms']:.1f} ms per frame outside the network)",
        ),
        (
            "onnxruntime",
            f"{r['onnx_latency_ms']:.1f} ms network, {r['onnx_fps']:.1f} FPS end to end "
            f"(max abs diff {r['onnx_max_abs_diff']:.1e})"
            if "onnx_fps" in r
            else r.get("onnx", "skipped"),
        ),
        (
            "batched eval",
            f"{r['batched_eval_fps']:.1f} frames/s ({r['batched_eval_tracklets']} tracklets, "
            f"batch {r['batched_eval_batch_size']}; {_spread(r, 'batched_eval_fps')}floor "
            f"{r['batched_floor_fps']:.0f})",
        ),
        (
            "bf16 (opt-in)",
            f"{r['end_to_end_bf16_fps']:.1f} FPS end to end, "
            f"{r['batched_eval_bf16_fps']:.1f} frames/s batched "
            f"({_spread(r, 'batched_eval_bf16_fps')}"
            + (
                "native bf16: tracker.precision=bf16)"
                if r.get("bf16_native")
                else "emulated, no native bf16: tracker.precision=bf16 runs float32 here)"
            ),
        ),
        (
            "compiled (opt-in)",
            f"{r['end_to_end_compiled_fps']:.1f} FPS end to end, dense forward "
            f"{r['model_latency_compiled_ms']:.1f} ms = {r['model_compiled_vs_floor']:.2f}x the "
            f"floor (tracker.compile=true; first frame {r['compile_s']:.0f} s)"
            if "end_to_end_compiled_fps" in r
            else r.get("compiled", "not measured (--compile)"),
        ),
        (
            "training",
            f"{r['train_samples_per_s']:.1f} samples/s "
            f"(floor {r['train_floor_samples_per_s']:.1f}, "
            f"{100 * r['train_vs_floor']:.0f}%)",
        ),
        ("peak RSS", f"{r['peak_rss_mb']:.0f} MB"),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


if __name__ == "__main__":
    sys.exit(main())
