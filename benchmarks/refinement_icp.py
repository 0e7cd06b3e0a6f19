"""The ICP of refinement by the first scan's points (design §3.7), alone, on real calls.

Runs the shipped ``synthetic-car`` tracker (its test-time defaults) over PandaSet Car
tracklets of ``../shared/data/pandaset_kitti`` once, records the arguments of every
``register_points`` call the refinement makes (the object's first-scan points, the scan's
points around the network's box), then replays those calls for several rounds. Prints the
CPU, the calls, their mean ICP iterations, the median and the fastest round's microseconds
per ICP (CPU time, ``time.process_time``), and a digest of every resulting pose, so that two
checkouts can be shown to compute the same poses: ``PYTHONPATH=<checkout>/src python
benchmarks/refinement_icp.py``, alternately.

Run: ``python benchmarks/refinement_icp.py [--root DIR] [--tracklets 10] [--rounds 7]``.
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import tracklet_seconds  # noqa: E402
from workload import PANDASET, real_car_tracklets  # noqa: E402

from mcstn.hardware import cpu_info  # noqa: E402
from mcstn.tracking import Tracker  # noqa: E402
from mcstn.tracking.registration import register_points  # noqa: E402
from mcstn.tracking.stages import refinement  # noqa: E402


def recorded_calls(tracker: Tracker, tracklets, scans) -> list[tuple]:
    """The (positional, keyword) arguments of every ``register_points`` call the refinement
    makes in a tracking run of ``tracklets`` (object points, scan target, start, IcpSettings)."""
    calls = []

    def recording(*arguments, **keywords):
        calls.append((arguments, keywords))
        return register_points(*arguments, **keywords)

    refinement.register_points = recording  # the name refine() calls
    try:
        for tracklet in tracklets:
            tracklet_seconds(tracker, tracklet, scans[tracklet.id])
    finally:
        refinement.register_points = register_points
    return calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=str(PANDASET))
    parser.add_argument("--tracklets", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    tracklets, scans = real_car_tracklets(args.root, args.tracklets)
    calls = recorded_calls(Tracker.from_pretrained("synthetic-car"), tracklets, scans)
    results = [register_points(*arguments, **keywords) for arguments, keywords in calls]
    rounds = []
    for _ in range(args.rounds):
        start = time.process_time()
        for arguments, keywords in calls:
            register_points(*arguments, **keywords)
        rounds.append(1e6 * (time.process_time() - start) / len(calls))
    poses = np.stack([result.pose for result in results])
    digest = hashlib.sha256(poses.tobytes()).hexdigest()[:16]
    iterations = np.mean([result.iterations for result in results])
    print(
        f"{cpu_info().describe()}; {len(calls)} refinement ICPs ({iterations:.1f} iterations "
        f"each on average); CPU microseconds per ICP: median {statistics.median(rounds):.0f}, "
        f"fastest round {min(rounds):.0f}; poses sha256 {digest}"
    )


if __name__ == "__main__":
    main()
