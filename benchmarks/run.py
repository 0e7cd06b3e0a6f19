"""mcstn benchmark suite: measures speed on the current machine and writes
``benchmarks/results/latest.json`` plus a table. Run: ``make bench`` or
``python benchmarks/run.py [--device cuda] [--threads N] [--quick] [--bf16]``.

Besides the network and batched rows (a default-config network with random weights on
synthetic 120k-point scans), it times the shipped ``synthetic-car`` tracker as users get it,
its test-time defaults beside the network alone, with a row per stage
(``benchmarks/pipeline_speed.py``). The bf16 rows run only where bf16 is native
(``mcstn.hardware``) or with ``--bf16`` (emulated bf16 takes minutes and no one runs it).

Nothing here is a unit test; numbers depend on the machine, which the report names.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

from cases import (
    bench_batched,
    bench_bf16,
    bench_compiled,
    bench_end_to_end,
    bench_model,
    bench_onnx,
    bench_training,
    bench_training_bf16,
)
from floor_rate import measure_rates, rate_probe
from machine import machine_info, prepare_process
from pipeline_speed import TRACKLETS, bench_pipeline
from results_table import format_table
from workload import PANDASET

from mcstn.config import ExperimentConfig
from mcstn.hardware import cpu_info

RESULTS = Path(__file__).resolve().parent / "results"


def bf16_rows(device, asked: bool) -> tuple[bool, bool]:
    """(whether bf16 is native on ``device``, whether the bf16 rows run: native or asked)."""
    if device.type == "cuda":
        import torch

        native = torch.cuda.is_bf16_supported()
    else:
        native = cpu_info().native_bf16  # what resolve_precision goes by, without its log line
    return native, native or asked


class Sections:
    """Wall seconds of each part of the run (``results["bench_seconds"]``)."""

    def __init__(self, results: dict) -> None:
        self.seconds = results.setdefault("bench_seconds", {})
        self.start = time.perf_counter()

    def __call__(self, name: str, fn, *args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start

    def close(self) -> None:
        self.seconds["total"] = time.perf_counter() - self.start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--no-onnx", action="store_true", help="skip the onnxruntime numbers")
    parser.add_argument(
        "--bf16",
        action="store_true",
        help="also measure the bf16 rows where bf16 is not native (emulated: minutes)",
    )
    parser.add_argument(
        "--compile",
        action="store_true",
        help="also measure the opt-in torch.compile path (compiles for a few minutes first)",
    )
    parser.add_argument(
        "--root",
        default=str(PANDASET),
        help="KITTI-layout folder of the pipeline rows' Car tracklets (default: the shared "
        "PandaSet sequence; missing: a synthetic world generated on the fly)",
    )
    parser.add_argument("--tracklets", type=int, default=TRACKLETS, help="pipeline tracklets")
    parser.add_argument("--rounds", type=int, default=None, help="pipeline rounds (3; quick 2)")
    parser.add_argument("--out", default=str(RESULTS / "latest.json"))
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)
    cfg = ExperimentConfig()
    runs = 30 if args.quick else 100
    results: dict = {"machine": machine_info(device), "config": "default (release numbers)"}
    section = Sections(results)
    results["bf16_native"], measure_bf16 = bf16_rows(device, args.bf16)
    rate = section("rates", measure_rates, cfg, device, results, args.quick)
    results["_rate"] = rate
    probe = results["_probe"] = rate_probe(cfg, device, results)
    model = section("model", bench_model, cfg, device, runs, results, rate)
    results["flop_floor_ms"] = 1000 * results["forward_flops"] / rate
    section("end to end", bench_end_to_end, cfg, model, device, runs, results)
    if not args.no_onnx:
        section("onnxruntime", bench_onnx, cfg, model, device, runs, results)
    rounds = args.rounds or (2 if args.quick else 3)
    tracklets = min(args.tracklets, 6) if args.quick else args.tracklets
    section("pipeline", bench_pipeline, device, rounds, results, tracklets, args.root)
    repeats = 1 if args.quick else 3
    batched = 16 if args.quick else 64  # tracklets: one batch of eval.batch_size
    section("batched", bench_batched, cfg, model, device, batched, results, repeats=repeats)
    if measure_bf16:
        section("bf16", bench_bf16, cfg, model, device, runs, batched, results, repeats)
    if args.compile:
        section("compiled", bench_compiled, cfg, model, device, runs, results)
    results.pop("_scans")
    results.pop("_rate")
    results.pop("_probe")
    # batched floor: the FLOPs the network executed per frame in lockstep (real search
    # regions along the runs' tracks, padded per batch), at the floor rate
    results["batched_floor_fps"] = rate / results["batched_eval_flops_per_frame"]
    steps = 2 if args.quick else 5
    section("training", bench_training, cfg, device, steps, results, rate, probe)
    if measure_bf16:
        section("training bf16", bench_training_bf16, cfg, device, steps, results)
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    section.close()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(format_table(results))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
