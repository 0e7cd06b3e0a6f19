"""Speed as users get it: the shipped ``synthetic-car`` tracker with its test-time defaults
beside the network alone (``tracker.network_only=true``), single-object ``Tracker`` runs on
real tracklets, and where a frame and an init go, stage by stage (``Pipeline.seconds``).

The tracklets: 12 Car tracklets of the PandaSet sequence in ``../shared/data/pandaset_kitti``
(:func:`workload.real_car_tracklets`) where it exists, else of a small synthetic world the
simulator writes on the fly (2 scenes of 40 frames, the default LiDAR); the scans are held in
memory. The variants take turns tracklet by tracklet (the order reversed every other tracklet
and every other round, so a slow spell of a shared machine falls on both alike); each round
gives each variant's wall milliseconds per frame after init, per init, and per part of
``Pipeline.seconds``; the report is the median over rounds and their spread (min-max).
``benchmarks/run.py`` (``make bench``) runs it; ``benchmarks/test_time_methods.py`` switches
the stages off one by one.

Alone: ``python benchmarks/pipeline_speed.py [--threads N] [--tracklets 12] [--rounds 3]
[--root DIR] [--device cuda]``.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch
from timing import sync, turns
from workload import PANDASET, real_car_tracklets

from mcstn.tracking import Tracker

SHIPPED, NETWORK_ONLY = "shipped defaults", "network alone"
TRACKLETS = 12

# per-frame parts of Pipeline.seconds, in the order a step runs them, and what each is
FRAME_PARTS = {
    "inputs": "crops and point sampling (tracking window, search region, templates)",
    "network": "forward pass and decoding, every frame",
    "hold": "where a still car stands (needs poses: none given here, so it holds nothing)",
    "calibration": "the first-scan bias removed from the network's box",
    "refinement": "one ICP of the first scan's points, dense cars' frames",
    "registration": "follows every car; ICPs on low-score frames and sparse cars' frames",
    "height_prior": "the height change bounded",
    "record": "lost evidence, previous template crop, history",
}
# per-init parts: "<stage>.start" (the stages that start at init, whichever serve the object)
INIT_PARTS = {
    "hold.start": "nothing to prepare",
    "calibration.start": "network on the first scan from the given box and displaced starts",
    "refinement.start": "the first scan's object points, thinned",
    "registration.start": "a registration tracker started on the first scan",
    "height_prior.start": "nothing to prepare",
}


def tracklet_source(
    root=PANDASET, count: int = TRACKLETS, scenes: int = 2, frames: int = 40, sensor=None
) -> tuple[list, dict, str]:
    """(tracklets, {id: scans in memory}, what they are): ``count`` PandaSet Car tracklets
    where ``root`` exists, else those of a synthetic world generated here and now (``scenes``
    scenes of ``frames`` frames, seed 0; ``sensor``: the simulator's LiDAR, None its default)."""
    root = Path(root)
    if (root / "label_02").is_dir():
        tracklets, scans = real_car_tracklets(root, count)
        return tracklets, scans, f"{len(tracklets)} PandaSet Car tracklets ({root.name})"
    from mcstn.simulator import generate_world

    with tempfile.TemporaryDirectory() as folder:
        generate_world(
            folder, scenes=scenes, frames=frames, seed=0, classes=("Car",), sensor=sensor
        )
        tracklets, scans = real_car_tracklets(folder, count, split=f"0-{scenes - 1}")
    return (
        tracklets,
        scans,
        f"{len(tracklets)} Car tracklets of a synthetic world (no {root.name}: {scenes} "
        f"scenes x {frames} frames generated on the fly, seed 0)",
    )


def pipeline_trackers(device) -> dict[str, Tracker]:
    """The shipped ``synthetic-car`` tracker as shipped and with the network alone (one
    network, two pipelines)."""
    shipped = Tracker.from_pretrained("synthetic-car", device)
    alone = replace(shipped.tracker_config, network_only=True)
    return {
        SHIPPED: shipped,
        NETWORK_ONLY: Tracker(shipped.model, shipped.config, device, tracker_config=alone),
    }


def run_tracklet(tracker: Tracker, tracklet, frames, device) -> dict:
    """One tracklet: init then every later frame; wall seconds of the init and of the steps,
    the parts of ``Pipeline.seconds`` it added and the stages the object started with."""
    pipeline = tracker.pipeline
    before = dict(pipeline.seconds)
    start = time.perf_counter()
    tracker.init(frames[0], tracklet.boxes[0], seed=0)
    sync(device)
    init = time.perf_counter() - start
    stages = [stage.name for stage in tracker.state.stages]
    start = time.perf_counter()
    for points in frames[1:]:
        tracker.track(points)
    sync(device)
    steps = time.perf_counter() - start
    parts = {k: v - before.get(k, 0.0) for k, v in pipeline.seconds.items()}
    return {"init": init, "steps": steps, "parts": parts, "stages": stages}


def pipeline_round(trackers: dict, tracklets, scans, flip: bool, device) -> dict[str, dict]:
    """One round of the trackers taking turns tracklet by tracklet: per tracker, the ms per
    frame after init, ms per init, and each part of ``Pipeline.seconds`` in ms per frame
    (per init for ``<stage>.start``), and per stage how many objects it served."""
    totals = {name: {"init": 0.0, "steps": 0.0, "parts": {}, "served": {}} for name in trackers}
    for tracklet, name in turns(list(trackers), tracklets, flip):
        run = run_tracklet(trackers[name], tracklet, scans[tracklet.id], device)
        total = totals[name]
        total["init"] += run["init"]
        total["steps"] += run["steps"]
        for part, seconds in run["parts"].items():
            total["parts"][part] = total["parts"].get(part, 0.0) + seconds
        for stage in run["stages"]:
            total["served"][stage] = total["served"].get(stage, 0) + 1
    frames = sum(len(scans[t.id]) - 1 for t in tracklets)
    out = {}
    for name, total in totals.items():
        parts = {
            part: 1e3 * seconds / (len(tracklets) if part.endswith(".start") else frames)
            for part, seconds in total["parts"].items()
        }
        out[name] = {
            "ms_per_frame": 1e3 * total["steps"] / frames,
            "init_ms": 1e3 * total["init"] / len(tracklets),
            "parts_ms": parts,
            "served": total["served"],
        }
    return out


def _summary(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def bench_pipeline(
    device, rounds: int, results: dict, count: int = TRACKLETS, root=PANDASET, source=None
) -> None:
    """Fill ``results["pipeline"]``: the workload, and per variant the median and spread over
    ``rounds`` interleaved rounds of ms per frame, frames/s, ms per init and each part.
    ``source``: (tracklets, scans, description) as :func:`tracklet_source` returns them
    (default: ``tracklet_source(root, count)``)."""
    device = torch.device(device)
    tracklets, scans, workload = source or tracklet_source(root, count)
    trackers = pipeline_trackers(device)
    for tracker in trackers.values():  # untimed: first calls allocate and dispatch
        run_tracklet(tracker, tracklets[0], scans[tracklets[0].id], device)
    per_round = [
        pipeline_round(trackers, tracklets, scans, index % 2 == 1, device)
        for index in range(rounds)
    ]
    variants = {}
    for name in trackers:
        runs = [r[name] for r in per_round]
        parts = sorted({part for run in runs for part in run["parts_ms"]})
        variants[name] = {
            "ms_per_frame": _summary([run["ms_per_frame"] for run in runs]),
            "fps": _summary([1e3 / run["ms_per_frame"] for run in runs]),
            "init_ms": _summary([run["init_ms"] for run in runs]),
            "parts_ms": {
                part: _summary([run["parts_ms"].get(part, 0.0) for run in runs]) for part in parts
            },
            "served": runs[0]["served"],
            "rounds_ms_per_frame": [run["ms_per_frame"] for run in runs],
        }
    results["pipeline"] = {
        "workload": workload,
        "tracklets": len(tracklets),
        "frames_per_round": sum(len(scans[t.id]) - 1 for t in tracklets),
        "rounds": rounds,
        "threads": torch.get_num_threads(),
        "variants": variants,
        "ratio_shipped_to_network": statistics.median(
            r[SHIPPED]["ms_per_frame"] / r[NETWORK_ONLY]["ms_per_frame"] for r in per_round
        ),
    }


def _spread(summary: dict, digits: int = 1) -> str:
    return (
        f"{summary['median']:.{digits}f} ({summary['min']:.{digits}f}-{summary['max']:.{digits}f})"
    )


def _served(summary: dict, served: int, count: int) -> str:
    """ "; serves 6/12 (about 2.1 ms per served object)": a stage's mean over every object,
    and over those it serves (as if the others cost nothing: they pay a check)."""
    if served in (0, count):
        return f"; serves {served}/{count}"
    return (
        f"; serves {served}/{count} (about {summary['median'] * count / served:.2f} ms per "
        "served object)"
    )


def pipeline_rows(p: dict) -> list[tuple[str, str]]:
    """The ``make bench`` table rows of ``results["pipeline"]``."""
    shipped, alone = p["variants"][SHIPPED], p["variants"][NETWORK_ONLY]
    how = (
        f"{p['workload']}, {p['frames_per_round']} frames a round after init, {p['rounds']} "
        f"interleaved rounds, {p['threads']} threads; median (min-max over rounds)"
    )
    rows = [
        ("pipeline workload", how),
        (
            "shipped defaults",
            f"{_spread(shipped['fps'])} frames/s = {_spread(shipped['ms_per_frame'])} ms per "
            f"frame; init {_spread(shipped['init_ms'])} ms per tracklet",
        ),
        (
            "network alone",
            f"{_spread(alone['fps'])} frames/s = {_spread(alone['ms_per_frame'])} ms per frame; "
            f"init {_spread(alone['init_ms'])} ms per tracklet (tracker.network_only=true)",
        ),
        (
            "shipped / network",
            f"{p['ratio_shipped_to_network']:.2f}x the network alone's ms per frame (median of "
            "the rounds' ratios)",
        ),
    ]
    served, count = shipped["served"], p["tracklets"]
    parts = shipped["parts_ms"]
    for part, what in FRAME_PARTS.items():
        if part in parts:
            where = _served(parts[part], served.get(part, 0), count) if part in served else ""
            alone_ms = alone["parts_ms"].get(part)
            beside = f" (network alone {_spread(alone_ms, 2)})" if alone_ms else ""
            rows.append(
                (
                    f"  {part} /frame",
                    f"{_spread(parts[part], 2)} ms{beside}: {what}{where}",
                )
            )
    inside = sum(parts[part]["median"] for part in FRAME_PARTS if part in parts)
    rows.append(
        (
            "  rest /frame",
            f"{shipped['ms_per_frame']['median'] - inside:.2f} ms: outside the pipeline's parts "
            "(scan check, step context, Tracker call), median frame less the parts' medians",
        )
    )
    starts = sum(parts[part]["median"] for part in INIT_PARTS if part in parts)
    rows.append(
        (
            "  rest /init",
            f"{shipped['init_ms']['median'] - starts:.2f} ms: the first templates and state, "
            "median init less the stages' medians",
        )
    )
    for part, what in INIT_PARTS.items():
        if part in parts:
            stage = part.removesuffix(".start")
            rows.append(
                (
                    f"  {part} /init",
                    f"{_spread(parts[part], 2)} ms: {what}"
                    + _served(parts[part], served.get(stage, 0), count),
                )
            )
    return rows


def main(argv=None) -> int:
    """The pipeline rows of ``make bench`` alone."""
    import argparse

    from machine import prepare_process

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    parser.add_argument("--root", default=str(PANDASET))
    parser.add_argument("--tracklets", type=int, default=TRACKLETS)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)  # as the CLI and make bench run
    results: dict = {}
    bench_pipeline(device, args.rounds, results, args.tracklets, args.root)
    rows = pipeline_rows(results["pipeline"])
    width = max(len(name) for name, _ in rows)
    print("\n".join(f"{name.ljust(width)}  {text}" for name, text in rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
