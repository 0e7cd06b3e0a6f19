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
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import tracking_round, tracklet_seconds  # noqa: E402
from workload import PANDASET, real_car_tracklets  # noqa: E402

from mcstn.hardware import cpu_info  # noqa: E402
from mcstn.runtime import retain_freed_memory  # noqa: E402
from mcstn.tracking import Tracker  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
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
        renamed_copy(checkout / "src" / "mcstn", name, folder)
    finally:
        subprocess.run(
            [*git, "worktree", "remove", "--force", str(checkout)], check=True, capture_output=True
        )
    return commit


def renamed_copy(package: Path, name: str, folder: Path) -> Path:
    """Copy the package folder ``package`` (an ``mcstn`` tree: a release's, or this checkout's
    ``src/mcstn``) to ``folder/name`` with ``mcstn`` renamed ``name`` in every module."""
    target = folder / name
    shutil.copytree(package, target, ignore=shutil.ignore_patterns("__pycache__"))
    for module in target.rglob("*.py"):
        module.write_text(IMPORT.sub(name, module.read_text()))
    return target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--release", action="append", required=True, help="a git revision")
    parser.add_argument("--root", default=str(PANDASET))
    parser.add_argument("--tracklets", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=8)
    args = parser.parse_args()
    retain_freed_memory()
    torch.set_num_threads(1)
    tracklets, scans = real_car_tracklets(args.root, args.tracklets)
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
    """Each tracker's mean wall milliseconds per ``track`` after init, per round, in turns
    (:func:`timing.tracking_round`), after one untimed warm-up tracklet each."""
    for tracker in trackers.values():  # first calls allocate and dispatch
        tracklet_seconds(tracker, tracklets[0], scans[tracklets[0].id])
    times: dict[str, list[float]] = {name: [] for name in trackers}
    for round_index in range(rounds):
        milliseconds = tracking_round(trackers, tracklets, scans, round_index % 2 == 1)
        for name, (wall, _) in milliseconds.items():
            times[name].append(wall)
        print(
            f"round {round_index}: " + ", ".join(f"{n} {v[-1]:.2f}" for n, v in times.items()),
            flush=True,
        )
    return times


if __name__ == "__main__":
    main()
