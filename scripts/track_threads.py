"""Whether 1 or 2 intra-op threads track faster, on this machine idle and beside a process that
keeps one core busy, for one object and for several (the default of ``mcstn track
--threads``; the table of docs/own-data.md).

The objects are the first-frame boxes of the labelled objects of one scene of a KITTI
tracking tree (a world of ``mcstn synth``, or PandaSet-as-KITTI): the first ``--objects``
of ``--category`` with the most points in frame 0. Each measurement is the loop ``mcstn
track`` runs (read a scan, step every object's tracker) over ``--frames`` scans, in this
process, with ``torch.set_num_threads(N)``. The settings are interleaved: every round runs
each (load, objects, threads) once, the order of the threads alternating between rounds, and
the load (a numpy matrix product loop on one thread, stopped after at most 2 minutes) is
started afresh for each loaded measurement. Prints one line per measurement and a table of
medians (seconds per frame) at the end::

    mcstn synth --out /tmp/world --scenes 1 --frames 40 --seed 7 --quiet
    python scripts/track_threads.py /tmp/world --scene 0 --objects 4 --rounds 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

import numpy as np
import torch

from mcstn.data.kitti import KittiTracking
from mcstn.geometry import points_in_box
from mcstn.hardware import cpu_info
from mcstn.runtime import retain_freed_memory
from mcstn.tracking import Tracker

# one busy core for at most 120 s (the process ends itself; the script also stops it)
LOAD = (
    "import time, numpy as np\n"
    "a = np.random.rand(400, 400); end = time.time() + 120\n"
    "while time.time() < end: a = (a @ a) / 400.0 + 1e-3\n"
)


def start_load() -> subprocess.Popen:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    process = subprocess.Popen([sys.executable, "-c", LOAD], env=env)
    time.sleep(1.0)  # let it reach its loop
    return process


def first_boxes(root: str, scene: int, category: str, count: int):
    """(scan paths, [(track id, class, first box)]) of ``scene``: the ``count`` objects of
    frame 0 holding the most points."""
    data = KittiTracking(root, split=str(scene), category=category)
    paths = sorted((data.root / "velodyne" / f"{scene:04d}").glob("*.bin"))
    scan = data.load_scan(scene, 0)
    starts = [t for t in data.tracklets if t.frames[0] == 0]
    held = [int(points_in_box(scan[:, :3], t.boxes[0]).sum()) for t in starts]
    order = np.argsort(held)[::-1][:count]
    return paths, [(starts[k].track_id, starts[k].category, starts[k].boxes[0]) for k in order]


def track_once(paths, objects, trackers, threads: int) -> float:
    """Seconds per frame of the ``mcstn track`` loop with ``threads`` intra-op threads."""
    from mcstn.data.scans import read_scan

    torch.set_num_threads(threads)
    began = time.perf_counter()
    first = read_scan(paths[0])
    for tracker, (_, _, box) in zip(trackers, objects):
        tracker.init(first, box)
    for path in paths[1:]:
        points = read_scan(path)
        for tracker in trackers:
            tracker.track(points)
    return (time.perf_counter() - began) / (len(paths) - 1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", help="a KITTI tracking tree (mcstn synth --out ...)")
    parser.add_argument("--scene", type=int, default=0)
    parser.add_argument("--category", default="Car")
    parser.add_argument("--weights", default="synthetic-car")
    parser.add_argument("--objects", type=int, default=4, help="objects of the 'several' case")
    parser.add_argument("--frames", type=int, default=20, help="scans tracked per measurement")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    retain_freed_memory()  # as the command line does
    paths, objects = first_boxes(args.root, args.scene, args.category, args.objects)
    paths = paths[: args.frames]
    trackers = [Tracker.from_pretrained(args.weights) for _ in objects]
    cases = {"1 object": 1, f"{len(objects)} objects": len(objects)}
    print(f"{cpu_info().describe()}; {os.cpu_count()} cores; torch {torch.__version__}")
    print(f"{len(paths)} scans of {args.root} scene {args.scene}; load average {os.getloadavg()}")
    track_once(paths[:3], objects[:1], trackers[:1], 2)  # warm-up
    times: dict[tuple, list[float]] = {}
    for round_ in range(args.rounds):
        order = (1, 2) if round_ % 2 == 0 else (2, 1)
        for loaded in (False, True):
            for case, count in cases.items():
                for threads in order:
                    load = start_load() if loaded else None
                    try:
                        seconds = track_once(paths, objects[:count], trackers[:count], threads)
                    finally:
                        if load is not None:
                            load.kill()
                            load.wait()
                    key = ("loaded" if loaded else "idle", case, threads)
                    times.setdefault(key, []).append(seconds)
                    print(f"round {round_} {key}: {seconds:.3f} s/frame", flush=True)
    print("\n| machine | objects | 1 thread (s/frame) | 2 threads (s/frame) | faster |")
    print("|---|---|---|---|---|")
    for loaded in ("idle", "loaded"):
        for case in cases:
            one = statistics.median(times[(loaded, case, 1)])
            two = statistics.median(times[(loaded, case, 2)])
            faster = "1" if one < two else "2"
            print(f"| {loaded} | {case} | {one:.3f} | {two:.3f} | {faster} |")
    print(f"load average at the end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
