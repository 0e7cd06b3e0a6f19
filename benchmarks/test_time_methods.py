"""What the test-time methods beside the network cost a tracking step after init.

One process, interleaved: the shipped ``synthetic-car`` tracker with its test-time defaults
against the same tracker without the height prior (design §3.9, ``climb_step_m=-1``), then
also without refinement by the first scan's points (design §3.7, ``refinement_min_points=0``),
then also without registration beside the network (design §3.6,
``registration_below_score=0``, ``registration_compare_points=0``), single-object ``Tracker``
steps on real scans (PandaSet Car tracklets of ``../shared/data/pandaset_kitti``, held in
memory). The variants take turns tracklet by tracklet (the order reversed every other
tracklet and round), so a slow spell of a shared machine falls on all of them alike. Prints,
with the CPU, the median over rounds of each variant's milliseconds per step in wall time and
in CPU time (``time.process_time``: time the VM's host took the core away is not counted, so
it is the steadier of the two on a shared machine), and the ratios to the shipped defaults.

``--shipped-only`` times the shipped defaults alone and reads no tracker field by name, so
the same file also times an earlier release: ``PYTHONPATH=<its checkout>/src python
benchmarks/test_time_methods.py --shipped-only``, run alternately with this release's.

Run: ``python benchmarks/test_time_methods.py [--root DIR] [--tracklets 10] [--rounds 3]
[--threads 1] [--shipped-only]``.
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


def tracklet_seconds(tracker: Tracker, tracklet, frames) -> tuple[float, float]:
    """Wall and CPU seconds of ``track`` over every frame of ``tracklet`` after the first
    (``frames``: its scans)."""
    tracker.init(frames[0], tracklet.boxes[0], seed=0)
    wall = cpu = 0.0
    for points in frames[1:]:
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        tracker.track(points)
        wall += time.perf_counter() - wall_start
        cpu += time.process_time() - cpu_start
    return wall, cpu


def round_milliseconds(trackers: dict, tracklets, scans, flip: bool) -> dict[str, tuple]:
    """One round: each variant's mean (wall, CPU) milliseconds per step, taking turns per
    tracklet."""
    seconds = {name: [0.0, 0.0] for name in trackers}
    for index, tracklet in enumerate(tracklets):
        names = list(trackers) if (index % 2 == 0) != flip else list(trackers)[::-1]
        for name in names:
            wall, cpu = tracklet_seconds(trackers[name], tracklet, scans[tracklet.id])
            seconds[name][0] += wall
            seconds[name][1] += cpu
    steps = sum(len(scans[t.id]) - 1 for t in tracklets)
    return {name: (1e3 * wall / steps, 1e3 * cpu / steps) for name, (wall, cpu) in seconds.items()}


def tracker_variants(defaults, shipped_only: bool) -> dict:
    """The tracker settings timed, by name: the shipped defaults first."""
    if shipped_only:
        return {"shipped defaults": defaults}
    without_prior = replace(defaults, climb_step_m=-1.0)
    without_refinement = replace(without_prior, refinement_min_points=0)
    return {
        "shipped defaults": defaults,
        "without height prior": without_prior,
        "without prior, refinement": without_refinement,
        "without prior, refinement, registration": replace(
            without_refinement, registration_below_score=0.0, registration_compare_points=0
        ),
    }


def main() -> None:
    from mcstn.data.kitti import KittiTracking

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=str(ROOT))
    parser.add_argument("--tracklets", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--shipped-only", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    dataset = KittiTracking(args.root, split="0", category="Car")
    every = max(len(dataset.tracklets) // args.tracklets, 1)
    tracklets = dataset.tracklets[::every][: args.tracklets]
    scans = {t.id: [dataset.load_points(t, i) for i in range(len(t.frames))] for t in tracklets}
    shipped = Tracker.from_pretrained("synthetic-car")
    variants = tracker_variants(shipped.tracker_config, args.shipped_only)
    trackers = {
        name: Tracker(shipped.model, shipped.config, tracker_config=config)
        for name, config in variants.items()
    }
    times: dict[str, list[tuple]] = {name: [] for name in variants}
    for round_index in range(args.rounds):
        milliseconds = round_milliseconds(trackers, tracklets, scans, round_index % 2 == 1)
        for name, value in milliseconds.items():
            times[name].append(value)
    frames = sum(len(scans[t.id]) - 1 for t in tracklets)
    print(
        f"{cpu_info().describe()}; {args.threads} thread(s); {len(tracklets)} tracklets, "
        f"{frames} steps per round, {args.rounds} rounds; ms/step wall / CPU"
    )
    medians = {
        name: [statistics.median(v[i] for v in values) for i in (0, 1)]
        for name, values in times.items()
    }
    wall0, cpu0 = medians["shipped defaults"]
    for name, values in times.items():
        wall, cpu = medians[name]
        rounds = ", ".join(f"{w:.1f}/{c:.1f}" for w, c in values)
        print(
            f"{name:40s} {wall:6.1f} / {cpu:5.1f} ms/step, {wall / wall0:.3f} / "
            f"{cpu / cpu0:.3f} x shipped (rounds: {rounds})"
        )


if __name__ == "__main__":
    main()
