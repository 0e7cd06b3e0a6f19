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


def test_suite_fills_the_report(bench, small_world):
    cfg = ExperimentConfig()
    cfg.model = model_config("mcstn_tiny")
    cfg.eval.batch_size = 4
    device = torch.device("cpu")
    results: dict = {"machine": bench.machine_info(device)}
    section = bench.Sections(results)
    section("pipeline", bench.bench_pipeline, device, 1, results, source=small_world)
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
    section.close()
    assert 0 < results["bench_seconds"]["pipeline"] <= results["bench_seconds"]["total"]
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
    # the bf16 rows run where bf16 is native or when asked (--bf16), else say why not
    native = cpu_info().native_bf16
    assert bench.bf16_rows(device, asked=False) == (native, native)
    assert bench.bf16_rows(device, asked=True) == (native, True)
    skipped = {k: v for k, v in results.items() if "bf16" not in k or k == "bf16_native"}
    skipped["bf16_native"] = False
    text = bench.format_table(skipped)
    assert "bf16 rows: skipped, no native bf16; --bf16 measures them emulated" in text
    assert "training bf16" in text and "end_to_end_bf16_fps" not in skipped
    table = bench.format_table(results)
    assert "tracking step" in table and "not measured (--compile)" in table
    assert "median of 2 runs" in table
    # the pipeline rows: the shipped defaults beside the network alone, a row per stage
    for row in ("shipped defaults", "network alone", "shipped / network", "  network /frame"):
        assert f"\n{row}" in table, row
    assert "synthetic world" in table and "bench time" in table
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


def _bench_module(name: str):
    spec = importlib.util.spec_from_file_location(f"mcstn_bench_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def small_world(bench):
    """Car tracklets of a tiny synthetic world (1 scene, 4 frames), the pipeline rows' fallback
    where the shared PandaSet sequence is missing."""
    speed = _bench_module("pipeline_speed")
    return speed.tracklet_source("/nonexistent/pandaset_kitti", count=2, scenes=1, frames=4)


def test_pipeline_rows_time_every_stage_beside_the_network_alone(bench, small_world):
    """``benchmarks/pipeline_speed.py``: the shipped tracker as shipped and with the network
    alone, interleaved; each variant's rate, init time and ``Pipeline.seconds`` parts."""
    speed = _bench_module("pipeline_speed")
    tracklets, scans, workload = small_world
    assert 1 <= len(tracklets) <= 2 and "synthetic world" in workload
    assert all(len(scans[t.id]) == len(t.frames) for t in tracklets)
    results: dict = {}
    speed.bench_pipeline("cpu", 2, results, source=small_world)
    p = results["pipeline"]
    assert p["rounds"] == 2 and p["tracklets"] == len(tracklets)
    assert p["frames_per_round"] == sum(len(t.frames) - 1 for t in tracklets)
    shipped, alone = p["variants"][speed.SHIPPED], p["variants"][speed.NETWORK_ONLY]
    for variant in (shipped, alone):
        assert len(variant["rounds_ms_per_frame"]) == 2
        ms = variant["ms_per_frame"]
        assert 0 < ms["min"] <= ms["median"] <= ms["max"]
        assert variant["fps"]["median"] > 0 and variant["init_ms"]["median"] > 0
        assert {"inputs", "network", "record"} <= set(variant["parts_ms"])
    # the network alone starts no stage; the shipped defaults start every enabled one at init
    assert not any(part.endswith(".start") for part in alone["parts_ms"]) and not alone["served"]
    starts = {part for part in shipped["parts_ms"] if part.endswith(".start")}
    assert {"refinement.start", "registration.start"} <= starts
    assert shipped["served"]["height_prior"] == len(tracklets)  # it serves every object
    assert p["ratio_shipped_to_network"] > 0
    rows = dict(speed.pipeline_rows(p))
    assert "synthetic world" in rows["pipeline workload"]
    assert "frames/s" in rows["shipped defaults"] and "network_only" in rows["network alone"]
    assert "  network /frame" in rows and "  refinement.start /init" in rows
    assert all(f"  {part} /frame" in rows for part in shipped["parts_ms"] if "." not in part)


def test_test_time_methods_switch_the_stages_off_one_by_one(bench, small_world):
    """``benchmarks/test_time_methods.py``: its variants enable the shipped stages less one
    more each, then none (the network alone); one interleaved round of them runs."""
    from mcstn.tracking import Tracker
    from mcstn.tracking.stages import enabled_stages

    methods = _bench_module("test_time_methods")
    shipped = Tracker.from_pretrained("synthetic-car")
    variants = methods.tracker_variants(shipped.tracker_config)
    names = {name: [s.name for s in enabled_stages(c)] for name, c in variants.items()}
    assert {"refinement", "registration", "height_prior"} <= set(names["shipped defaults"])
    assert "height_prior" not in names["without height prior"]
    assert not {"height_prior", "refinement"} & set(names["without prior, refinement"])
    assert not {"height_prior", "refinement", "registration"} & set(
        names["without prior, refinement, registration"]
    )
    assert names["network alone"] == []
    timing = _bench_module("timing")
    tracklets, scans, _ = small_world
    trackers = {
        name: Tracker(shipped.model, shipped.config, tracker_config=config)
        for name, config in variants.items()
    }
    milliseconds = timing.tracking_round(trackers, tracklets, scans, flip=False)
    assert set(milliseconds) == set(variants) and all(w > 0 for w, _ in milliseconds.values())


def test_refinement_icp_records_the_stages_calls(bench, small_world):
    """``benchmarks/refinement_icp.py`` patches the refinement stage's ``register_points``
    while it tracks, and puts it back."""
    from mcstn.tracking import Tracker
    from mcstn.tracking.registration import register_points
    from mcstn.tracking.stages import refinement

    icp = _bench_module("refinement_icp")
    tracklets, scans, _ = small_world
    calls = icp.recorded_calls(Tracker.from_pretrained("synthetic-car"), tracklets, scans)
    assert refinement.register_points is register_points
    for arguments, _ in calls:  # object points, scan target, start pose, settings
        assert arguments[0].shape[1] == 3 and arguments[1].shape[1] == 3


def test_compare_releases_loads_this_checkout_beside_itself(bench, small_world, tmp_path):
    """A package with the test-time pipeline (this checkout's ``src/mcstn``), renamed as
    ``compare_releases.py`` renames a release's, tracks beside this one in turns."""
    import mcstn.tracking

    compare = _bench_module("compare_releases")
    compare.renamed_copy(BENCH.parent / "src" / "mcstn", "mcstn_r8", tmp_path)
    assert not any((tmp_path / "mcstn_r8").rglob("__pycache__"))
    sys.path.insert(0, str(tmp_path))
    try:
        tracking = importlib.import_module("mcstn_r8.tracking")
        copy = tracking.Tracker.from_pretrained("synthetic-car")
        assert type(copy.pipeline).__module__ == "mcstn_r8.tracking.pipeline"
        trackers = {"this release": mcstn.tracking.Tracker.from_pretrained("synthetic-car")}
        trackers["copy"] = copy
        tracklets, scans, _ = small_world
        times = compare.time_trackers(trackers, tracklets, scans, rounds=1)
        assert set(times) == {"this release", "copy"} and all(v[0] > 0 for v in times.values())
    finally:
        sys.path.remove(str(tmp_path))
        for name in [n for n in sys.modules if n.split(".")[0] == "mcstn_r8"]:
            del sys.modules[name]
