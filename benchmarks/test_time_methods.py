"""What the test-time methods beside the network cost a tracking step after init.

One process, interleaved: the shipped ``synthetic-car`` tracker with its test-time defaults
against the same tracker without the height prior (design §3.9, ``climb_step_m=-1``), then
also without refinement by the first scan's points (design §3.7, ``refinement_min_points=0``),
then also without registration beside the network (design §3.6,
``registration_below_score=0``, ``registration_compare_points=0``), single-object ``Tracker``
steps on real scans (PandaSet Car tracklets of ``../shared/data/pandaset_kitti``, held in
memory). The variants take turns tracklet by tracklet (the order reversed every other
tracklet and round), so a slow spell of a shared machine falls on all of them alike. Prints
the median over rounds of each variant's milliseconds per step and its ratio to the shipped
defaults, with the CPU.

Run: ``python benchmarks/test_time_methods.py [--root DIR] [--tracklets 10] [--rounds 3]
[--threads 1]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

import torch

from mcstn.hardware import cpu_info
from mcstn.tracking import Tracker

ROOT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "pandaset_kitti"


def tracklet_seconds(tracker: Tracker, tracklet, frames) -> float:
    """Seconds of ``track`` over every frame of ``tracklet`` after the first (``frames``)."""
    tracker.init(frames[0], tracklet.boxes[0], seed=0)
    total = 0.0
    for points in frames[1:]:
        start = time.perf_counter()
        tracker.track(points)
        total += time.perf_counter() - start
    return total


def round_milliseconds(trackers: dict, tracklets, scans, flip: bool) -> dict[str, float]:
    """One round: each variant's mean milliseconds per step, taking turns per tracklet."""
    seconds = dict.fromkeys(trackers, 0.0)
    for index, tracklet in enumerate(tracklets):
        names = list(trackers) if (index % 2 == 0) != flip else list(trackers)[::-1]
        for name in names:
            seconds[name] += tracklet_seconds(trackers[name], tracklet, scans[tracklet.id])
    steps = sum(len(scans[t.id]) - 1 for t in tracklets)
    return {name: 1e3 * value / steps for name, value in seconds.items()}


def main() -> None:
    from mcstn.data.kitti import KittiTracking

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=str(ROOT))
    parser.add_argument("--tracklets", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = KittiTracking(args.root, split="0", category="Car")
    every = max(len(dataset.tracklets) // args.tracklets, 1)
    tracklets = dataset.tracklets[::every][: args.tracklets]
    scans = {t.id: [dataset.load_points(t, i) for i in range(len(t.frames))] for t in tracklets}
    shipped = Tracker.from_pretrained("synthetic-car")
    defaults = shipped.tracker_config
    without_prior = replace(defaults, climb_step_m=-1.0)
    without_refinement = replace(without_prior, refinement_min_points=0)
    variants = {
        "shipped defaults": defaults,
        "without height prior": without_prior,
        "without prior, refinement": without_refinement,
        "without prior, refinement, registration": replace(
            without_refinement, registration_below_score=0.0, registration_compare_points=0
        ),
    }
    trackers = {
        name: Tracker(shipped.model, shipped.config, tracker_config=config)
        for name, config in variants.items()
    }
    times: dict[str, list[float]] = {name: [] for name in variants}
    for round_index in range(args.rounds):
        milliseconds = round_milliseconds(trackers, tracklets, scans, round_index % 2 == 1)
        for name, value in milliseconds.items():
            times[name].append(value)
    frames = sum(len(scans[t.id]) - 1 for t in tracklets)
    print(
        f"{cpu_info().describe()}; {args.threads} thread(s); {len(tracklets)} tracklets, "
        f"{frames} steps per round, {args.rounds} rounds"
    )
    medians = {name: statistics.median(values) for name, values in times.items()}
    for name, values in times.items():
        rounds = ", ".join(f"{v:.1f}" for v in values)
        ratio = medians[name] / medians["shipped defaults"]
        print(f"{name:40s} {medians[name]:6.1f} ms/step, {ratio:.3f} x shipped (rounds: {rounds})")


if __name__ == "__main__":
    main()
