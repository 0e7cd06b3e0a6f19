"""Where each tree's labels put the road (design §4.11): the median height of the points
beside every true box (a ring 1 m wide, 0.2 m clear of its footprint, within 0.5 m of its
bottom) above the box's bottom, metres (negative: the road lies below the box). Frames whose
scan is missing are skipped and counted (the shared KITTI tree holds one scan). Run:

    python scripts/label_heights.py --category Car,Van,Cyclist,Pedestrian \
        --tree ../shared/data/kitti_tracking:0 --tree data/mined_kitti00:all
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.data.label_heights import road_heights


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--tree", action="append", required=True, help="ROOT:SPLIT of a KITTI tracking tree"
    )
    parser.add_argument("--category", default="Car", help="one class or several, comma-separated")
    parser.add_argument("--max-tracklets", type=int, default=60)
    parser.add_argument("--steps", type=int, default=4, help="frames measured a tracklet")
    args = parser.parse_args(argv)
    print("| tree | class | boxes | frames without a scan | road above bottom m (median) | each |")
    print("|---|---|---|---|---|---|")
    for tree in args.tree:
        root, _, split = tree.partition(":")
        for category in args.category.split(","):
            data = KittiTracking(
                root, split=split or "all", category=category, max_tracklets=args.max_tracklets
            )
            heights, skipped = road_heights(data, args.steps)
            median = f"{np.median(heights):+.3f}" if len(heights) else "-"
            each = " ".join(f"{h:+.3f}" for h in heights) if len(heights) <= 6 else ""
            print(f"| {tree} | {category} | {len(heights)} | {skipped} | {median} | {each} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
