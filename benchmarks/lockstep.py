"""Where a batched (lockstep) evaluation frame goes, measured in one process, interleaved.

``python benchmarks/lockstep.py [--device cuda] [--threads N] [--rounds K] [--tracklets T]
[--bf16]`` prints, per frame:

1. the crop phase of a step (finite check, tracking window, search crop, sampling, and the
   template crop that records the prediction) for 64 tracklets on 120k-point scans, in the
   calling thread and on ``eval.crop_threads`` threads;
2. the network (``forward_peak``) on those tracklets' real search regions at batch 1, 8 and 64,
   float32 and bf16 autocast, next to the float32 FLOP floor per frame at the matmul rate
   measured in the same run;
3. whole ``track_lockstep`` runs with the crops in the calling thread and on threads, and
   what each frame spends outside the network (``--bf16``: also under
   ``tracker.precision=bf16``).

Each row is the best (minimum over rounds) of the median times; the variants of a table
alternate round by round so that a slow moment of the machine hits all of them alike.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from floor_rate import matmul_rate  # noqa: E402
from machine import prepare_process  # noqa: E402
from timing import best_block_medians  # noqa: E402
from workload import InMemoryDataset, realistic_scan  # noqa: E402

from mcstn.config import ExperimentConfig  # noqa: E402
from mcstn.model import MCSTN  # noqa: E402
from mcstn.model.flops import flop_counter  # noqa: E402
from mcstn.tracking.lockstep import track_lockstep  # noqa: E402
from mcstn.tracking.state import (  # noqa: E402
    advance,
    check_points,
    crop_settings,
    start_state,
    step_inputs,
)


def scans_and_boxes(count: int = 10):
    """Scans of an object moving 0.5 m per frame (sensor frame), as in ``benchmarks/run.py``."""
    rng = np.random.default_rng(0)
    box = np.array([12.0, 2.0, -0.98, 1.6, 3.9, 1.5, 0.3])
    boxes = [box + [0.5 * i, 0, 0, 0, 0, 0, 0] for i in range(count)]
    return [realistic_scan(rng, b) for b in boxes], np.array(boxes)


def crop_phase(cfg, scans, boxes, tracklets: int, threads: int, rounds: int) -> list:
    """Table 1; returns the step inputs of the tracklets (for table 2)."""
    settings = crop_settings(cfg.tracker, cfg.model)
    states = [
        start_state(scans[0], boxes[0], settings, np.random.default_rng(k))
        for k in range(tracklets)
    ]
    frames = [1 + k % (len(scans) - 1) for k in range(tracklets)]  # a scan per tracklet

    def crop(k: int):
        points = check_points(scans[frames[k]])
        reference = states[k].previous_box  # a step one frame on: the last box
        inputs = step_inputs(
            states[k], points, reference, settings, cfg.model, cfg.tracker.min_points
        )
        advance(states[k], points, boxes[frames[k]], settings, inputs.window)
        states[k].previous_box = boxes[0].copy()  # the same step every call
        states[k].history.pop()
        return inputs

    pool = ThreadPoolExecutor(threads)
    result = best_block_medians(
        {
            "calling thread": lambda: [crop(k) for k in range(tracklets)],
            f"{threads} threads": lambda: list(pool.map(crop, range(tracklets))),
        },
        rounds,
        3,
    )
    pool.shutdown()
    print(f"1. crop phase, {tracklets} tracklets on {len(scans[0])}-point scans (ms per frame)")
    for name, seconds in result.items():
        print(f"   {name:24s} {1000 * seconds / tracklets:7.2f}")
    return [crop(k) for k in range(tracklets)]


def network(model, inputs: list, rate: float, rounds: int, device="cpu") -> None:
    """Table 2: forward_peak per frame by batch size and precision, and the float32 floor."""
    device = torch.device(device)
    print(f"2. network on those search regions (ms per frame; floor at {rate / 1e9:.0f} GFLOP/s)")
    print(f"   {'batch':>5s} {'float32':>8s} {'bf16':>8s} {'floor':>8s}")
    for batch in sorted({1, min(8, len(inputs)), len(inputs)}):
        chunk = inputs[:batch]
        template = torch.from_numpy(np.stack([s.template for s in chunk])).to(device)
        search = torch.from_numpy(np.stack([s.search for s in chunk])).to(device)
        with torch.inference_mode():
            with flop_counter() as counter:
                model.forward_peak(template, search)

            def float32(template=template, search=search):
                model.forward_peak(template, search)

            def bf16(template=template, search=search):
                with torch.autocast(device.type, dtype=torch.bfloat16):
                    model.forward_peak(template, search)

            result = best_block_medians(
                {"float32": float32, "bf16": bf16}, rounds, max(2, 32 // batch), device=device
            )
        floor = counter.get_total_flops() / rate / batch
        row = f"{1000 * result['float32'] / batch:8.2f} {1000 * result['bf16'] / batch:8.2f}"
        print(f"   {batch:5d} {row} {1000 * floor:8.2f}")


def whole_runs(cfg, model, scans, boxes, tracklets: int, rounds: int, device="cpu") -> None:
    """Table 3: track_lockstep frames/s with the crops in the calling thread and on threads."""
    dataset = InMemoryDataset(scans, boxes, tracklets)
    threads = max(torch.get_num_threads(), 2)
    variants = (("calling thread (default)", 0), (f"{threads} crop threads", threads))
    fps: dict[str, list[float]] = {name: [] for name, _ in variants}
    rest: dict[str, list[float]] = {name: [] for name, _ in variants}  # ms per frame
    track_lockstep(model, cfg, dataset, dataset.tracklets[:4], device, progress=False)  # warm-up
    for _ in range(rounds):
        for name, threads in variants:
            outcome = track_lockstep(
                model, cfg, dataset, dataset.tracklets, device, progress=False, crop_threads=threads
            )
            fps[name].append(outcome.fps)
            outside = outcome.seconds - outcome.network_seconds  # crops, loading, bookkeeping
            rest[name].append(1000 * outside / outcome.frames)
    precision = cfg.tracker.precision
    print(
        f"3. track_lockstep, {tracklets} tracklets, batch {cfg.eval.batch_size}, {precision}"
        " (frames/s)"
    )
    for name, values in fps.items():
        outside = statistics.median(rest[name])
        print(
            f"   {name:24s} best {max(values):6.1f}  median {statistics.median(values):6.1f}"
            f"  (outside the network {outside:.2f} ms/frame, median)"
        )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--tracklets", type=int, default=64)
    parser.add_argument("--bf16", action="store_true", help="table 3 also in bf16 autocast")
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)  # as the CLI and make bench run
    cfg = ExperimentConfig()
    threads = torch.get_num_threads()
    print(f"torch {torch.__version__}, {threads} threads, device {device}")
    torch.manual_seed(0)
    model = MCSTN(cfg.model).to(device).eval()
    rate = matmul_rate(device)["rate"]
    scans, boxes = scans_and_boxes()
    inputs = crop_phase(cfg, scans, boxes, args.tracklets, max(threads, 2), args.rounds)
    network(model, inputs, rate, args.rounds, device)
    rounds = max(2, args.rounds // 2)
    whole_runs(cfg, model, scans, boxes, 2 * args.tracklets, rounds, device)
    if args.bf16:
        bf16 = copy.deepcopy(cfg)
        bf16.tracker.precision = "bf16"
        whole_runs(bf16, model, scans, boxes, 2 * args.tracklets, rounds, device)
    return 0


if __name__ == "__main__":
    sys.exit(main())
