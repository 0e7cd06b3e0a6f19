"""The wall time of KISS-ICP pose estimation (``data.poses: estimate``, ``mcstn track
--poses estimate``; design §3.11) on KITTI odometry 00's real scans, and its drift from the
benchmark's poses.

Reads the scans first (not timed), then registers them one by one as ``OnlineOdometry`` does
for ``mcstn track`` and prints seconds per scan, the CPU, and the translation error against
``poses.txt`` (median and largest over the scans, and at the last scan). Nothing here is a
test; the time depends on the machine, which it names.

Run: ``python benchmarks/odometry_speed.py [--scans N] [--threads T]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import machine_info, prepare_process  # noqa: E402

from mcstn.data.poses import OnlineOdometry, path_length, read_poses  # noqa: E402
from mcstn.data.recordings import open_scans  # noqa: E402

ODOMETRY = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "kitti_odometry_00"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=ODOMETRY)
    parser.add_argument("--scans", type=int, default=101)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)
    if not (args.root / "poses.txt").is_file():
        print(f"{args.root}: no KITTI odometry sequence (../shared absent); nothing to time")
        return 0
    sequence = open_scans(args.root / "scans")
    count = min(args.scans, len(sequence))
    scans = [points for frame, points, _ in sequence.frames({}, "raise") if frame < count]
    truth = read_poses(args.root / "poses.txt")[:count]
    odometry = OnlineOdometry()
    start = time.perf_counter()
    found = np.stack([odometry.register(scan) for scan in scans])
    wall = time.perf_counter() - start
    error = np.linalg.norm(found[:, :3, 3] - truth[:, :3, 3], axis=1)
    report = {
        "machine": machine_info(device),
        "scans": count,
        "wall_s": round(wall, 2),
        "ms_per_scan": round(1000 * wall / count, 1),
        "path_m": round(path_length(truth), 1),
        "error_m": {
            "median": round(float(np.median(error)), 3),
            "max": round(float(error.max()), 3),
            "last": round(float(error[-1]), 3),
        },
    }
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
