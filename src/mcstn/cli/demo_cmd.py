"""``mcstn demo`` (what ``make demo`` runs): a fresh synthetic world, the shipped weights,
the non-learned baselines, one comparison table, curves and a BEV animation. Offline.

``summary.json`` holds only what the run computes, so two runs on one machine write the same
file byte for byte (tests/cli/test_demo_cmd.py); what the clock measures (frames/s, seconds,
torch's thread count) goes to ``timing.json`` beside it. The summary names the ICP's
nearest-neighbour search, the one installed library that changes results (small_gicp's
k-d tree or the brute-force fallback)."""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from mcstn.cli.common import add_device_arg

DEMO_SEED = 20261213  # never used for training worlds (see MODEL_CARD.md)
DEMO_MODELS = {"Car": "synthetic-car", "Pedestrian": "synthetic-pedestrian"}


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="offline demo on a fresh synthetic world")
    p.add_argument("--out", default="demo_out", help="output folder")
    p.add_argument("--scenes", type=int, default=4, help="synthetic scenes to generate")
    p.add_argument("--frames", type=int, default=100, help="frames per scene (10 Hz)")
    p.add_argument("--seed", type=int, default=DEMO_SEED, help="world seed")
    p.add_argument("--no-gif", action="store_true", help="skip the BEV animation")
    add_device_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mcstn.evaluation.tables.comparison import format_comparison_table

    out = Path(args.out)
    t0 = time.perf_counter()
    world = make_world(out / "world", args.scenes, args.frames, args.seed)
    results, fps, datasets = track_world(world, args.device)
    table = format_comparison_table(results, title=f"Synthetic world (seed {args.seed})")
    print()
    print(table)
    print("frames/s: " + ", ".join(f"{name} {value:.0f}" for name, value in fps.items()))
    beats = beats_baselines(results)
    print(
        "MCSTN beats every baseline on Success and Precision: "
        + ", ".join(f"{c} {'yes' if ok else 'NO'}" for c, ok in beats.items())
    )
    print("[4/4] writing results")
    out.mkdir(parents=True, exist_ok=True)
    summary = demo_summary(args.seed, args.device, results, table)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "table.txt").write_text(table + "\n")
    write_figures(out, results, datasets, gif=not args.no_gif)
    seconds = time.perf_counter() - t0
    (out / "timing.json").write_text(json.dumps(demo_timing(fps, seconds), indent=2))
    print(
        f"wrote {out}/summary.json, timing.json, table.txt, curves.png, tracklet.gif "
        f"(total {seconds:.0f} s)"
    )
    return 0


def demo_summary(seed: int, device: str, results: dict, table: str) -> dict:
    """``summary.json``: the world's seed, the device, the ICP's neighbour search, every
    method's Success / Precision per class, whether MCSTN beats the baselines and the table.
    Nothing the clock measures: two runs on one machine give the same dict."""
    from mcstn.tracking.registration import NEIGHBOUR_SEARCH

    return {
        "seed": seed,
        "device": device,
        "neighbour_search": NEIGHBOUR_SEARCH,
        "methods": {name: r.summary() for name, r in results.items()},
        "mcstn_beats_baselines": beats_baselines(results),
        "table": table,
    }


def demo_timing(fps: dict[str, float], seconds: float) -> dict:
    """``timing.json``: frames/s per method, the run's seconds and torch's intra-op threads
    (they vary from run to run, so they stay out of ``summary.json``)."""
    import torch

    return {
        "fps": {name: round(value, 1) for name, value in fps.items()},
        "seconds": round(seconds, 1),
        "torch_threads": torch.get_num_threads(),
    }


def make_world(world: Path, scenes: int, frames: int, seed: int) -> Path:
    """Step 1: a fresh synthetic test world of the demo's classes (a previous one is removed)."""
    from mcstn.simulator import generate_world

    t0 = time.perf_counter()
    if (world / "label_02").is_dir():  # a previous demo's world: start afresh
        shutil.rmtree(world)
    print(f"[1/4] generating a synthetic test world (seed {seed}) in {world}")
    generate_world(world, scenes=scenes, frames=frames, seed=seed, classes=tuple(DEMO_MODELS))
    print(f"      done in {time.perf_counter() - t0:.0f} s")
    return world


def track_world(world: Path, device: str):
    """Steps 2-3: every tracklet of each demo class with its shipped model and with every
    baseline -> (method -> merged result, method -> frames/s, class -> dataset)."""
    from mcstn.data.kitti import KittiTracking
    from mcstn.evaluation.results import EvaluationResult
    from mcstn.evaluation.runner import evaluate_baseline, evaluate_tracking
    from mcstn.model.checkpoints import load_network
    from mcstn.tracking import baseline_trackers

    baselines = baseline_trackers()
    methods = {"MCSTN": [], **{name: [] for name in baselines}}
    datasets = {}
    for category, model_name in DEMO_MODELS.items():
        dataset = KittiTracking(world, split="all", category=category)
        datasets[category] = dataset
        if not dataset.tracklets:
            print(f"      no {category} tracklets in this world; skipped")
            continue
        model, cfg = load_network(model_name, device)
        print(
            f"[2/4] {category}: {len(dataset.tracklets)} tracklets, {dataset.num_frames} frames "
            f"— MCSTN ({model_name})"
        )
        methods["MCSTN"].append(evaluate_tracking(model, dataset, cfg, device))
        print(f"[3/4] {category}: baselines")
        for name, make in baselines.items():
            methods[name].append(
                evaluate_baseline(make, name, dataset, cfg, dataset.tracklets, progress=False)
            )
    results = {name: EvaluationResult.merged(parts) for name, parts in methods.items() if parts}
    fps: dict[str, float] = {}
    for name, parts in methods.items():
        frames = sum(p.num_frames() for p in parts)
        seconds = sum(p.num_frames() / max(p.meta.get("fps", 0), 1e-9) for p in parts)
        fps[name] = frames / seconds if seconds else 0.0
    return results, fps, datasets


def beats_baselines(results: dict) -> dict[str, bool]:
    """Class -> whether MCSTN beats every baseline on both Success and Precision."""
    return {
        cat: all(
            results["MCSTN"].success(cat) > results[b].success(cat)
            and results["MCSTN"].precision(cat) > results[b].precision(cat)
            for b in results
            if b != "MCSTN"
        )
        for cat in results["MCSTN"].categories
    }


def write_figures(out: Path, results: dict, datasets: dict, gif: bool = True) -> None:
    """curves.png of every method and, with ``gif``, the BEV animation of the longest tracklet."""
    from mcstn.viz.curves import plot_curves

    plot_curves(results, out / "curves.png")
    if gif and results["MCSTN"].tracklets:
        from mcstn.viz.animation import render_tracklet_gif

        best = max(results["MCSTN"].tracklets, key=len)
        dataset = datasets[best.category]
        tracklet = next(t for t in dataset.tracklets if t.id == best.tracklet_id)
        render_tracklet_gif(dataset, tracklet, best.pred_boxes, out / "tracklet.gif", max_frames=80)
