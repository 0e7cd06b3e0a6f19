"""How far an object may move between two scans and still be followed: the long tracklets
of a synthetic world (10 Hz) tracked at frame strides 1, 2, 3, ... (2 = 5 Hz, ...), by MCSTN
(shipped weights; without and with the scans' timestamps, which turn on the motion prior)
and the registration tracker. Prints Success / Precision per stride, and
per step size (the object's centre displacement between two tracked scans, sensor frame)
the share of steps after which the tracker is still on the object (centre error below
``--on`` metres) when it was on it before the step. The numbers of docs/own-data.md:

    mcstn synth --out /tmp/world --scenes 4 --frames 80 --seed 20261213 --quiet
    python scripts/frame_gaps.py /tmp/world --category Car --weights synthetic-car --on 1.0
    python scripts/frame_gaps.py /tmp/world --category Pedestrian \\
        --weights synthetic-pedestrian --on 0.5
"""

from __future__ import annotations

import argparse

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.evaluation.metrics import success_precision
from mcstn.geometry import center_distance, iou3d
from mcstn.tracking import Tracker
from mcstn.tracking.registration_tracker import RegistrationTracker

EDGES = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 7.0, np.inf)


def long_tracklets(dataset, min_frames: int) -> list:
    """Tracklets of at least ``min_frames`` consecutive frames."""
    return [
        t
        for t in dataset.tracklets
        if len(t) >= min_frames and t.frames == list(range(t.frames[0], t.frames[0] + len(t)))
    ]


def run_stride(dataset, tracklets, trackers: dict, stride: int) -> dict:
    """Per tracker: IoUs, centre errors and (step, error before, error after) of every step."""
    out = {name: {"iou": [], "error": [], "steps": []} for name in trackers}
    for tracklet in tracklets:
        index = list(range(0, len(tracklet), stride))
        truth = tracklet.boxes[index]
        scans = [dataset.load_points(tracklet, i) for i in index]
        step = np.linalg.norm(np.diff(truth[:, :2], axis=0), axis=1)
        times = [0.1 * i for i in index]  # seconds, 10 Hz
        for name, make in trackers.items():
            tracker = make()
            when = (lambda k, t=times: {"timestamp": t[k]}) if "prior" in name else (lambda k: {})
            tracker.init(scans[0], truth[0], seed=0, **when(0))
            tracked = [tracker.track(s, **when(k)).box for k, s in enumerate(scans[1:], 1)]
            boxes = np.array([truth[0], *tracked])
            error = center_distance(boxes, truth)
            out[name]["iou"] += list(iou3d(boxes, truth))
            out[name]["error"] += list(error)
            out[name]["steps"] += list(zip(step, error[:-1], error[1:]))
    return out


def followed_table(steps: np.ndarray, on: float) -> list[str]:
    d, before, after = steps.T
    lines = []
    for lo, hi in zip(EDGES[:-1], EDGES[1:]):
        chosen = (before < on) & (d >= lo) & (d < hi)
        if chosen.any():
            share = 100 * np.mean(after[chosen] < on)
            lines.append(f"  {lo:>4.1f}-{hi:<4.1f} m  {int(chosen.sum()):5d} steps  {share:5.1f} %")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", help="a KITTI-layout world (mcstn synth)")
    parser.add_argument("--category", default="Car")
    parser.add_argument("--weights", default="synthetic-car")
    parser.add_argument("--strides", default="1,2,3,4,6,8,12")
    parser.add_argument("--min-frames", type=int, default=40)
    parser.add_argument("--on", type=float, default=1.0, help="metres: on the object")
    args = parser.parse_args(argv)
    dataset = KittiTracking(args.root, split="all", category=args.category)
    tracklets = long_tracklets(dataset, args.min_frames)
    network = Tracker.from_pretrained(args.weights)
    trackers = {
        "MCSTN": lambda: network,
        "MCSTN + motion prior": lambda: network,  # the scans' timestamps given (design §3.4)
        "Registration": RegistrationTracker,
    }
    print(f"{args.category}: {len(tracklets)} tracklets of >= {args.min_frames} frames")
    steps = {name: [] for name in trackers}
    for stride in (int(s) for s in args.strides.split(",")):
        result = run_stride(dataset, tracklets, trackers, stride)
        moved = np.array([s[0] for s in result["MCSTN"]["steps"]])
        cells = []
        for name, r in result.items():
            s, p = success_precision(np.array(r["iou"]), np.array(r["error"]))
            cells.append(f"{name} {s:.1f} / {p:.1f}")
            steps[name] += r["steps"]
        print(
            f"stride {stride:2d} ({10 / stride:4.1f} Hz): step median {np.median(moved):.2f} m, "
            f"90% {np.percentile(moved, 90):.2f} m; Success / Precision: {'; '.join(cells)}"
        )
    for name, rows in steps.items():
        print(f"{name}: steps followed (on the object, error < {args.on} m, before and after)")
        print("\n".join(followed_table(np.array(rows, dtype=float), args.on)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
