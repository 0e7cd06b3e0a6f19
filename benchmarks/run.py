"""mcstn benchmark suite: measures speed on the current machine and writes
``benchmarks/results/latest.json`` plus a table. Run: ``make bench`` or
``python benchmarks/run.py [--device cuda] [--threads N] [--quick]``.

Nothing here is a unit test; numbers depend on the machine, which the report names.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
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
from results_table import format_table

from mcstn.config import ExperimentConfig

RESULTS = Path(__file__).resolve().parent / "results"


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
    bench_training_bf16(cfg, device, 3 if args.quick else 8, results)
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(format_table(results))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
