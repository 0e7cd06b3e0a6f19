"""The benchmark cases of ``benchmarks/run.py``: each measures one path (model forward,
end to end, onnxruntime, lockstep batches, bf16, compiled, training, bf16 training) and fills
its keys of the results dict, timed against the floor rate where it has a FLOP count.
"""

from __future__ import annotations

import copy
import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from timing import paired_runs, paired_with_rate, timed
from workload import InMemoryDataset, realistic_scan, tracking_inputs

from mcstn.hardware import resolve_precision
from mcstn.model import MCSTN, MCSTNLoss, count_flops, encode_targets
from mcstn.model.flops import example_inputs, flop_counter
from mcstn.tracking import Tracker
from mcstn.tracking.lockstep import track_lockstep
from mcstn.training.timing import interleaved_step_seconds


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


def bench_training_bf16(cfg, device, steps, results) -> None:
    """Training steps in float32 against bfloat16 autocast (``train.precision=bf16-force``,
    whatever the hardware; ``bf16_native`` says whether plain ``bf16`` trains bf16 here), one
    step of each in turns, at ``train.batch_size``, random batches (``mcstn.training.timing``)."""
    configs = {}
    for name, precision in (("fp32", "fp32"), ("bf16", "bf16-force")):
        configs[name] = copy.deepcopy(cfg)
        configs[name].train.precision = precision
        configs[name].train.amp = False  # float32 on CUDA too, not float16 AMP
    times = interleaved_step_seconds(configs, str(device), steps=steps, warmup=1)
    for name, runs in times.items():
        results[f"train_{name}_step_s"] = statistics.median(runs)
        results[f"train_{name}_step_s_runs"] = runs
    # paired: the two steps of a round saw the same moment of the machine
    ratios = [a / b for a, b in zip(times["fp32"], times["bf16"], strict=True)]
    results["train_bf16_speedup"] = statistics.median(ratios)
    results["train_step_batch_size"] = cfg.train.batch_size
    results["train_bf16_native"] = resolve_precision("bf16", device) == "bf16"
