"""Which tracklets a change moved: two ``mcstn eval`` output folders of the same world, side
by side, tracklet by tracklet (docs/real-lidar.md).

For every tracklet in both: its Success in each run (the area under its own success curve,
3D IoU ``exact``), the change, the share of its tracked frames (the first, given one left
out) whose network score lies below ``--lost-score`` (the tracker's lost threshold, design
§3.4) in each run, and its median score and search-region points. The ``--most`` tracklets
that lost most and gained most are printed, then the world's totals. Run:

    python scripts/compare_tracklets.py eval/world43k/kept_yaw_s0/rows \\
        eval/w44_sparse44b/defaults_s0/rows [--lost-score 0.59] [--most 3]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mcstn.evaluation.results import EvaluationResult


@dataclass(frozen=True)
class TrackletRun:
    success: float  # percent, the tracklet's own success curve
    low_share: float  # share of tracked frames scored below the lost threshold
    median_score: float
    median_points: float  # search-region points, tracked frames


def read_runs(folder: Path, lost_score: float) -> dict[str, TrackletRun]:
    """tracklet id -> its run, from ``folder/result.json``."""
    path = folder / "result.json"
    if not path.is_file():
        raise SystemExit(f"{path} is missing: give an mcstn eval output folder")
    runs = {}
    for t in EvaluationResult.from_json(path).tracklets:
        scores = np.empty(0) if t.scores is None else t.scores[1:]
        points = t.search_points[1:].astype(np.float64)
        runs[t.tracklet_id] = TrackletRun(
            success=t.success("exact"),
            low_share=float((scores < lost_score).mean()) if len(scores) else 0.0,
            median_score=float(np.median(scores)) if len(scores) else float("nan"),
            median_points=float(np.median(points)) if len(points) else 0.0,
        )
    return runs


def row(name: str, a: TrackletRun, b: TrackletRun) -> str:
    return (
        f"| {name} | {a.success:.1f} | {b.success:.1f} | {b.success - a.success:+.1f} | "
        f"{a.low_share:.2f} / {b.low_share:.2f} | {a.median_score:.2f} / {b.median_score:.2f} | "
        f"{a.median_points:.0f} |"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--lost-score", type=float, default=0.59)
    parser.add_argument("--most", type=int, default=3)
    args = parser.parse_args(argv)
    before, after = read_runs(args.before, args.lost_score), read_runs(args.after, args.lost_score)
    shared = sorted(set(before) & set(after), key=lambda k: after[k].success - before[k].success)
    if not shared:
        raise SystemExit("the two folders share no tracklet: are they of the same world?")
    print(f"| tracklet | Success before | after | change | below {args.lost_score} | "
          "median score | median points |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    picked = shared[: args.most] + [k for k in shared[-args.most :] if k not in shared[: args.most]]
    for key in picked:
        print(row(key, before[key], after[key]))
    low = [np.mean([runs[k].low_share for k in shared]) for runs in (before, after)]
    change = np.mean([after[k].success - before[k].success for k in shared])
    print(
        f"{len(shared)} tracklets, unweighted means: change {change:+.2f} Success; share of "
        f"frames below {args.lost_score}: {low[0]:.2f} -> {low[1]:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
