"""The benchmark suite runs and reports every key (tiny model, a few calls; no timing asserts)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

from mcstn.config import ExperimentConfig
from mcstn.model import MCSTN, count_flops, model_config

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def bench():
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location("mcstn_bench_run", BENCH / "run.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.path.remove(str(BENCH))


def test_suite_fills_the_report(bench):
    cfg = ExperimentConfig()
    cfg.model = model_config("mcstn_tiny")
    cfg.eval.batch_size = 4
    device = torch.device("cpu")
    results: dict = {"machine": bench.machine_info(device)}
    rate = bench.measure_rates(cfg, device, results, quick=True)
    results["_rate"] = rate
    model = bench.bench_model(cfg, device, 3, results, rate)
    results["flop_floor_ms"] = 1000 * results["forward_flops"] / rate
    results["model_vs_floor"] = results["model_latency_ms"] / results["flop_floor_ms"]
    bench.bench_end_to_end(cfg, model, device, 3, results)
    bench.bench_batched(cfg, model, device, 4, results)
    bench.bench_bf16(cfg, model, device, 2, 4, results)
    results.pop("_scans")
    results.pop("_rate")
    results["batched_floor_fps"] = rate / results["forward_flops"]
    cfg.train.batch_size = 2
    bench.bench_training(cfg, device, 1, results, rate)
    results["peak_rss_mb"] = 1.0
    for key in (
        "end_to_end_fps",
        "model_latency_ms",
        "flop_floor_ms",
        "batched_eval_fps",
        "train_samples_per_s",
        "train_floor_samples_per_s",
        "tracking_forward_ms",
        "tracking_forward_flops",
    ):
        assert results[key] > 0, key
    # the tracking step reads a real search region: fewer pillars than the dense input
    flops, _ = count_flops(MCSTN(cfg.model))
    assert 0 < results["tracking_forward_flops"] < flops
    table = bench.format_table(results)
    assert "tracking step" in table and "not measured (--compile)" in table
