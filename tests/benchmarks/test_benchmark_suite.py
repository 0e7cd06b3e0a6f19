"""The benchmark suite runs and reports every key (tiny model, a few calls; no timing asserts)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

from mcstn.config import ExperimentConfig
from mcstn.hardware import cpu_info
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
    probe = results["_probe"] = bench.rate_probe(cfg, device, results, calls=1)
    assert probe() > 0
    model = bench.bench_model(cfg, device, 3, results, rate)
    results["flop_floor_ms"] = 1000 * results["forward_flops"] / rate
    bench.bench_end_to_end(cfg, model, device, 3, results)
    bench.bench_batched(cfg, model, device, 4, results, repeats=2)
    bench.bench_bf16(cfg, model, device, 2, 4, results)
    results.pop("_scans")
    results.pop("_rate")
    results.pop("_probe")
    results["batched_floor_fps"] = rate / results["batched_eval_flops_per_frame"]
    cfg.train.batch_size = 2
    bench.bench_training(cfg, device, 1, results, rate, probe)
    bench.bench_training_bf16(cfg, device, 1, results)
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
        "model_vs_floor",
        "tracking_vs_floor",
        "train_vs_floor",
        "train_fp32_step_s",
        "train_bf16_step_s",
        "train_bf16_speedup",
    ):
        assert results[key] > 0, key
    # the tracking step reads a real search region: fewer pillars than the dense input
    flops, _ = count_flops(MCSTN(cfg.model))
    assert 0 < results["tracking_forward_flops"] < flops
    assert len(results["batched_eval_fps_runs"]) == 2  # the median of whole runs
    # counted over real lockstep batches: at least one tracking step's FLOPs per frame (the
    # batches carry padding), and the bf16 run does not overwrite it
    assert results["batched_eval_flops_per_frame"] >= 0.9 * results["tracking_forward_flops"]
    assert min(results["batched_eval_fps_runs"]) <= results["batched_eval_fps"]
    table = bench.format_table(results)
    assert "tracking step" in table and "not measured (--compile)" in table
    assert "median of 2 runs" in table
    # every figure sits beside the CPU it was measured on, with its bf16-relevant flags
    machine = results["machine"]
    assert machine["cpu_flags"] == list(cpu_info().flags)
    assert machine["native_bf16"] == results["bf16_native"] == cpu_info().native_bf16
    assert f"{' '.join(cpu_info().flags) or '-'} | torch {machine['torch_cpu_capability']}" in table
    assert ("native bf16: " if cpu_info().native_bf16 else "emulated, no native bf16") in table
    # fp32 against bf16 training steps, and whether train.precision=bf16 trains bf16 here
    assert results["train_bf16_native"] == cpu_info().native_bf16
    assert results["train_step_batch_size"] == 2 and "training bf16" in table
    trains = "trains bf16 here" if cpu_info().native_bf16 else "trains float32 here"
    assert trains in table


def test_paired_ratio_divides_each_block_by_its_own_rate(bench):
    """``benchmarks/timing.py``: each block's median time is compared with the rate measured
    just before it."""
    spec = importlib.util.spec_from_file_location("mcstn_bench_timing", BENCH / "timing.py")
    timing = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(timing)
    rates = iter([100.0, 50.0, 25.0])
    calls = iter([0.5, 0.5, 1.0, 1.0, 2.0, 2.0])  # "seconds" per call, slowing with the rate
    clock = [0.0]

    def fn():
        clock[0] += next(calls)

    original = timing.time.perf_counter
    timing.time.perf_counter = lambda: clock[0]
    try:
        times, ratios = timing.paired_with_rate(
            fn, 50.0, lambda: next(rates), 3, 2, torch.device("cpu")
        )
    finally:
        timing.time.perf_counter = original
    assert times == [0.5, 0.5, 1.0, 1.0, 2.0, 2.0]
    # floor per block: 50 FLOP / rate = 0.5, 1.0, 2.0 s → every block at 1.0x its floor
    assert ratios == [1.0, 1.0, 1.0]


def test_lockstep_breakdown_runs(bench, capsys):
    """``benchmarks/lockstep.py``: every table prints (tiny model, few tracklets, one round)."""
    spec = importlib.util.spec_from_file_location("mcstn_bench_lockstep", BENCH / "lockstep.py")
    lockstep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(lockstep)
    cfg = ExperimentConfig()
    cfg.model = model_config("mcstn_tiny")
    cfg.eval.batch_size = 3
    scans, boxes = lockstep.scans_and_boxes(3)
    inputs = lockstep.crop_phase(cfg, scans, boxes, tracklets=4, threads=2, rounds=1)
    assert len(inputs) == 4 and all(s.search.shape == (cfg.model.search_points, 3) for s in inputs)
    model = MCSTN(cfg.model).eval()
    lockstep.network(model, inputs, rate=1e11, rounds=1)
    lockstep.whole_runs(cfg, model, scans, boxes, tracklets=4, rounds=1)
    out = capsys.readouterr().out
    for heading in ("1. crop phase", "2. network", "3. track_lockstep"):
        assert heading in out


def test_parts_breakdown_adds_up_to_the_forward(bench):
    """``benchmarks/parts.py``: the parts' FLOPs add up to the whole forward's, and the
    'between the parts' row is the whole forward's time less the parts' (tiny model)."""
    spec = importlib.util.spec_from_file_location("mcstn_bench_parts", BENCH / "parts.py")
    parts = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(parts)
    torch.manual_seed(0)
    model = MCSTN(model_config("mcstn_tiny")).eval()
    rows = parts.measure(model, 2, rate=1e11, rounds=1, device=torch.device("cpu"), cold=True)
    whole = rows["whole forward"]
    assert sum(rows[name]["flops"] for name in parts.PARTS) == whole["flops"] > 0
    between = whole["seconds"] - sum(rows[name]["seconds"] for name in parts.PARTS)
    assert rows["between the parts"]["seconds"] == pytest.approx(between)
    assert whole["share"] == pytest.approx(1.0)
    assert 0 < rows["backbone, 8 + 4 tokens"]["flops"] < rows["backbone"]["flops"]
    for name in parts.PARTS:  # the same work after a cache flush
        assert rows[f"{name}, cold"]["flops"] == rows[name]["flops"]
    table = parts.format_rows(rows, 2, 1e11)
    for name in rows:
        assert name in table


def test_compare_releases_loads_a_release_beside_this_one(tmp_path):
    """benchmarks/compare_releases.py copies a revision's package under another name: its
    Tracker is its own, its modules import only the copy, its weights are the copy's."""
    import re
    import subprocess

    import mcstn.tracking

    repo = BENCH.parent
    if not (repo / ".git").exists():
        pytest.skip("not a git checkout")
    spec = importlib.util.spec_from_file_location("mcstn_bench_cmp", BENCH / "compare_releases.py")
    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    commit = compare.renamed_package("HEAD", "mcstn_r9", tmp_path)
    head = subprocess.run(
        ["git", "-C", str(repo), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    )
    assert commit == head.stdout.strip()
    for module in (tmp_path / "mcstn_r9").rglob("*.py"):
        code = module.read_text()
        assert not re.search(r"^\s*(from|import) mcstn\b", code, re.MULTILINE), module
    sys.path.insert(0, str(tmp_path))
    try:
        tracking = importlib.import_module("mcstn_r9.tracking")
        checkpoints = importlib.import_module("mcstn_r9.model.checkpoints")
        assert tracking.Tracker is not mcstn.tracking.Tracker
        assert tracking.Tracker.__module__ == "mcstn_r9.tracking.tracker"
        weights = Path(checkpoints.pretrained_path("synthetic-car")).resolve()
        assert weights.is_relative_to(tmp_path.resolve()) and weights.is_file()
    finally:
        sys.path.remove(str(tmp_path))
        for name in [n for n in sys.modules if n.split(".")[0] == "mcstn_r9"]:
            del sys.modules[name]
    assert not any(tmp_path.glob("*_checkout"))  # the worktree is removed again
