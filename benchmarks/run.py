"""mcstn benchmark suite: measures speed on the current machine and writes
``benchmarks/results/latest.json`` plus a table. Run: ``make bench`` or
``python benchmarks/run.py [--device cuda] [--threads N] [--quick]``.

Nothing here is a unit test; numbers depend on the machine, which the report names.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from mcstn.config import ExperimentConfig
from mcstn.data.tracklets import Tracklet
from mcstn.model import MCSTN, MCSTNLoss, count_flops, encode_targets
from mcstn.model.flops import example_inputs
from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep

RESULTS = Path(__file__).resolve().parent / "results"


def machine_info(device: torch.device) -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {
        "cpu": cpu,
        "logical_cores": torch.get_num_threads() if device.type == "cpu" else None,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "device": str(device),
        "threads": torch.get_num_threads(),
    }
    if device.type == "cuda":
        info["gpu"] = torch.cuda.get_device_name(device)
    return info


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


def matmul_rate(device: torch.device, size: int = 1024, runs: int = 20) -> float:
    """Measured float32 matrix-multiply rate (FLOP/s) on ``device``."""
    a = torch.randn(size, size, device=device)
    b = torch.randn(size, size, device=device)
    best = min(timed(lambda: a @ b, runs, 3, device))
    return 2 * size**3 / best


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


def bench_model(cfg, device, runs, results) -> MCSTN:
    torch.manual_seed(0)
    model = MCSTN(cfg.model).to(device).eval()
    template, search = example_inputs(cfg.model, 1, device)
    flops, _ = count_flops(model, (template, search))
    with torch.inference_mode():
        times = timed(lambda: model(template, search), runs, 20, device)
    rate = matmul_rate(device)
    results["forward_flops"] = flops
    results["matmul_gflops"] = rate / 1e9
    results["model_latency_ms"] = 1000 * statistics.median(times)
    results["model_latency_p90_ms"] = 1000 * float(np.percentile(times, 90))
    results["flop_floor_ms"] = 1000 * flops / rate
    results["model_vs_floor"] = results["model_latency_ms"] / results["flop_floor_ms"]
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
    # the same loop without the network: crop + sample + decode overhead
    results["_scans"] = (scans, np.array(boxes))


def bench_batched(cfg, model, device, tracklets, results) -> None:
    scans, boxes = results.pop("_scans")
    dataset = InMemoryDataset(scans, boxes, tracklets)
    track_lockstep(model, cfg, dataset, dataset.tracklets[:4], device, progress=False)  # warm-up
    outcome = track_lockstep(model, cfg, dataset, dataset.tracklets, device, progress=False)
    results["batched_eval_fps"] = outcome.fps
    results["batched_eval_tracklets"] = tracklets
    results["batched_eval_batch_size"] = cfg.eval.batch_size


def bench_training(cfg, device, steps, results) -> None:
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

    times = timed(step, steps, 2, device)
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        model(template, search)  # training-mode forward: every supervised stage
    train_flops = counter.get_total_flops()
    rate = results["matmul_gflops"] * 1e9
    results["train_forward_flops_per_sample"] = train_flops / batch
    results["train_samples_per_s"] = batch / statistics.median(times)
    # forward + backward = 3x the forward FLOPs
    results["train_floor_samples_per_s"] = rate / (3 * train_flops / batch)
    results["train_vs_floor"] = (
        results["train_samples_per_s"] / results["train_floor_samples_per_s"]
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--out", default=str(RESULTS / "latest.json"))
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    cfg = ExperimentConfig()
    runs = 50 if args.quick else 200
    results: dict = {"machine": machine_info(device), "config": "default (release numbers)"}
    model = bench_model(cfg, device, runs, results)
    bench_end_to_end(cfg, model, device, runs, results)
    bench_batched(cfg, model, device, 32 if args.quick else 128, results)
    bench_training(cfg, device, 3 if args.quick else 8, results)
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(format_table(results))
    print(f"wrote {out}")
    return 0


def format_table(r: dict) -> str:
    m = r["machine"]
    rows = [
        ("machine", f"{m['cpu']} | {m['threads']} threads | torch {m['torch']} | {m['device']}"),
        ("matmul rate", f"{r['matmul_gflops']:.1f} GFLOP/s (float32, 1024^3)"),
        ("forward FLOPs", f"{r['forward_flops'] / 1e9:.2f} GFLOP (B=1, eval)"),
        (
            "model latency",
            f"{r['model_latency_ms']:.1f} ms median, {r['model_latency_p90_ms']:.1f} ms p90",
        ),
        (
            "FLOP floor",
            f"{r['flop_floor_ms']:.1f} ms -> model at {r['model_vs_floor']:.2f}x the floor",
        ),
        ("end to end", f"{r['end_to_end_fps']:.1f} FPS ({r['scan_points']} points per scan)"),
        (
            "batched eval",
            f"{r['batched_eval_fps']:.1f} frames/s ({r['batched_eval_tracklets']} tracklets)",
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
