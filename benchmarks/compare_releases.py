"""Tracking speed after init of earlier releases against this one, in one process.

Separate processes run minutes apart, and a shared VM's speed drifts by more than the few per
cent a release may cost. This script therefore loads each earlier release's package beside
this one: every ``--release REV`` is checked out (``git worktree``, detached, in a temporary
folder), its ``src/mcstn`` copied under another package name (``mcstn_r1``, ...) with its
absolute imports renamed, and its shipped ``synthetic-car`` ``Tracker`` built from its own
weights and defaults. After one untimed warm-up tracklet each, the trackers take turns
tracklet by tracklet (the order reversed every other tracklet and round) over PandaSet Car
tracklets of ``../shared/data/pandaset_kitti`` with the scans in memory, one torch thread, the
runtime the ``mcstn`` command sets up. Prints each round and the median over rounds of each
release's milliseconds per step, and its ratio to this release (the median of the rounds'
ratios too).

Run: ``python benchmarks/compare_releases.py --release 6a5e250 [--release REV ...]
[--root DIR] [--tracklets 10] [--rounds 8]`` from a git checkout.
"""

from __future__ import annotations

import argparse
import importlib
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from mcstn.hardware import cpu_info
from mcstn.runtime import retain_freed_memory
from mcstn.tracking import Tracker

REPO = Path(__file__).resolve().parents[1]
ROOT = REPO / ".." / "shared" / "data" / "pandaset_kitti"
IMPORT = re.compile(r"\bmcstn(?=[.\s\"'])")  # mcstn.x, "from mcstn import", "mcstn" in strings


def renamed_package(revision: str, name: str, folder: Path) -> str:
    """Copy ``src/mcstn`` of ``revision`` to ``folder/name`` with ``mcstn`` renamed ``name``
    in every module; returns the commit it came from."""
    checkout = folder / f"{name}_checkout"
    git = ["git", "-C", str(REPO)]
    subprocess.run(
        [*git, "worktree", "add", "-f", "--detach", str(checkout), revision],
        check=True,
        capture_output=True,
    )
    try:
        commit = subprocess.run(
            [*git, "rev-parse", "--short", revision], check=True, capture_output=True, text=True
        ).stdout.strip()
        shutil.copytree(checkout / "src" / "mcstn", folder / name)
    finally:
        subprocess.run(
            [*git, "worktree", "remove", "--force", str(checkout)], check=True, capture_output=True
        )
    for module in (folder / name).rglob("*.py"):
        module.write_text(IMPORT.sub(name, module.read_text()))
    return commit


def main() -> None:
    from mcstn.data.kitti import KittiTracking

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--release", action="append", required=True, help="a git revision")
    parser.add_argument("--root", default=str(ROOT))
    parser.add_argument("--tracklets", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=8)
    args = parser.parse_args()
    retain_freed_memory()
    torch.set_num_threads(1)
    dataset = KittiTracking(args.root, split="0", category="Car")
    every = max(len(dataset.tracklets) // args.tracklets, 1)
    tracklets = dataset.tracklets[::every][: args.tracklets]
    scans = {t.id: [dataset.load_points(t, i) for i in range(len(t.frames))] for t in tracklets}
    with tempfile.TemporaryDirectory() as folder:
        sys.path.insert(0, folder)
        trackers = {"this release": Tracker.from_pretrained("synthetic-car")}
        for index, revision in enumerate(args.release, 1):
            name = f"mcstn_r{index}"
            commit = renamed_package(revision, name, Path(folder))
            tracking = importlib.import_module(f"{name}.tracking")
            trackers[commit] = tracking.Tracker.from_pretrained("synthetic-car")
        times = time_trackers(trackers, tracklets, scans, args.rounds)
    steps = sum(len(scans[t.id]) - 1 for t in tracklets)
    print(f"{cpu_info().describe()}; 1 thread; {len(tracklets)} tracklets, {steps} steps a round")
    medians = {name: statistics.median(values) for name, values in times.items()}
    ours = times["this release"]
    for name, values in times.items():
        ratio = statistics.median(o / v for o, v in zip(ours, values))
        print(
            f"{name:14s} {medians[name]:6.2f} ms/step; this release / it: "
            f"{medians['this release'] / medians[name]:.3f} (median of the rounds' ratios "
            f"{ratio:.3f}); rounds: " + ", ".join(f"{v:.2f}" for v in values)
        )


def time_trackers(trackers: dict, tracklets, scans, rounds: int) -> dict[str, list[float]]:
    """Each tracker's mean milliseconds per ``track`` after init, per round, in turns."""
    steps = sum(len(scans[t.id]) - 1 for t in tracklets)
    frames = scans[tracklets[0].id]
    for tracker in trackers.values():  # warm-up, untimed: first calls allocate and dispatch
        tracker.init(frames[0], tracklets[0].boxes[0], seed=0)
        for points in frames[1:]:
            tracker.track(points)
    times: dict[str, list[float]] = {name: [] for name in trackers}
    for round_index in range(rounds):
        seconds = dict.fromkeys(trackers, 0.0)
        for index, tracklet in enumerate(tracklets):
            names = list(trackers)
            names = names if (index + round_index) % 2 == 0 else names[::-1]
            frames = scans[tracklet.id]
            for name in names:
                tracker = trackers[name]
                tracker.init(frames[0], tracklet.boxes[0], seed=0)
                for points in frames[1:]:
                    start = time.perf_counter()
                    tracker.track(points)
                    seconds[name] += time.perf_counter() - start
        for name, value in seconds.items():
            times[name].append(1e3 * value / steps)
        print(
            f"round {round_index}: " + ", ".join(f"{n} {v[-1]:.2f}" for n, v in times.items()),
            flush=True,
        )
    return times


if __name__ == "__main__":
    main()
