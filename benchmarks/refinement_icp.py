"""The ICP of refinement by the first scan's points (design §3.7), alone, on real calls.

Runs the shipped ``synthetic-car`` tracker (its test-time defaults) over PandaSet Car
tracklets of ``../shared/data/pandaset_kitti`` once, records every call of
``FirstScanRefiner.refine`` (the object's first-scan points and the step's scan), cuts each
call's target as ``refine`` does, then replays ``register_points`` on those (source, target)
pairs for several rounds. Prints the CPU, the calls, their mean ICP iterations, the median
and the fastest round's microseconds per ICP (CPU time, ``time.process_time``), and a digest
of every resulting pose, so that two checkouts can be shown to compute the same poses:
``PYTHONPATH=<checkout>/src python benchmarks/refinement_icp.py``, alternately.

Run: ``python benchmarks/refinement_icp.py [--root DIR] [--tracklets 10] [--rounds 7]``.
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from mcstn.hardware import cpu_info
from mcstn.tracking import Tracker
from mcstn.tracking.refinement import FirstScanRefiner
from mcstn.tracking.registration import register_points, voxel_thin

ROOT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "pandaset_kitti"


def recorded_pairs(tracker: Tracker, tracklets, scans) -> list[tuple]:
    """(object points (M, 3), scan target (N, 3), IcpSettings) of every refinement call of a
    tracking run that reaches the ICP."""
    calls = []
    refine = FirstScanRefiner.refine

    def recording(self, points, box, window=None):
        calls.append((self, points, np.array(box, dtype=np.float64), window))
        return refine(self, points, box, window)

    FirstScanRefiner.refine = recording
    try:
        for tracklet in tracklets:
            frames = scans[tracklet.id]
            tracker.init(frames[0], tracklet.boxes[0], seed=0)
            for points in frames[1:]:
                tracker.track(points)
    finally:
        FirstScanRefiner.refine = refine
    pairs = []
    for refiner, points, box, window in calls:
        s = refiner.settings
        if not refiner.usable:
            continue
        target = voxel_thin(refiner._crop(points, box, s.search_margin, window), s.scan_voxel)
        if len(target) >= s.min_points:
            pairs.append((refiner.object_points, target, s.icp))
    return pairs


def main() -> None:
    from mcstn.data.kitti import KittiTracking

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=str(ROOT))
    parser.add_argument("--tracklets", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    dataset = KittiTracking(args.root, split="0", category="Car")
    every = max(len(dataset.tracklets) // args.tracklets, 1)
    tracklets = dataset.tracklets[::every][: args.tracklets]
    scans = {t.id: [dataset.load_points(t, i) for i in range(len(t.frames))] for t in tracklets}
    tracker = Tracker.from_pretrained("synthetic-car")
    pairs = recorded_pairs(tracker, tracklets, scans)
    results = [register_points(source, target, np.zeros(4), icp) for source, target, icp in pairs]
    rounds = []
    for _ in range(args.rounds):
        start = time.process_time()
        for source, target, icp in pairs:
            register_points(source, target, np.zeros(4), icp)
        rounds.append(1e6 * (time.process_time() - start) / len(pairs))
    poses = np.stack([result.pose for result in results])
    digest = hashlib.sha256(poses.tobytes()).hexdigest()[:16]
    iterations = np.mean([result.iterations for result in results])
    print(
        f"{cpu_info().describe()}; {len(pairs)} refinement ICPs ({iterations:.1f} iterations "
        f"each on average); CPU microseconds per ICP: median {statistics.median(rounds):.0f}, "
        f"fastest round {min(rounds):.0f}; poses sha256 {digest}"
    )


if __name__ == "__main__":
    main()
