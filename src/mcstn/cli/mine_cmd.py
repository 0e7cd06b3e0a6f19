"""``mcstn mine``: find the parked cars and vans of a posed, unlabelled scan sequence and
write them as a KITTI tracking tree (docs/mining.md)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path


def add_scans_and_poses(p: argparse.ArgumentParser) -> None:
    """``--scans DIR`` and ``--poses FILE`` of a posed recording (``mine``, ``adapt``)."""
    p.add_argument("--scans", required=True, help="folder of scans (.bin .npy .pcd .ply .las .laz)")
    p.add_argument(
        "--poses",
        default=None,
        help="KITTI odometry poses file (one 3x4 row-major matrix per scan: scan i's sensor "
        "frame into scan 0's); default: estimate them with KISS-ICP",
    )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "mine",
        help="mine still cars and vans from a posed, unlabelled scan sequence",
        description="Remove the ground, gather the scans in scan 0's frame by the poses, "
        "cluster, fit boxes to the clusters that look like parked cars or vans, and write "
        "them, carried into every scan, as a KITTI tracking tree (velodyne/, label_02/, "
        "calib/, poses/, mined.json) with a bird's-eye PNG. Moving objects, pedestrians and "
        "cyclists are not mined.",
    )
    add_scans_and_poses(p)
    p.add_argument("--out", required=True, help="output folder (the KITTI tracking root)")
    p.add_argument(
        "--min-scans", type=int, default=10, help="scans an object is seen in (default 10)"
    )
    p.add_argument(
        "--min-points",
        type=int,
        default=10,
        help="points a box holds for a scan to count, and for a tracklet frame (default 10)",
    )
    p.add_argument(
        "--min-objects", type=int, default=1, help="refuse a sequence with fewer (default 1)"
    )
    p.add_argument("--max-range", type=float, default=60.0, help="points used, metres (default 60)")
    p.add_argument(
        "--min-alignment",
        type=float,
        default=0.8,
        help="refuse poses under which a median share of each scan's voxels below this meets "
        "the previous scan's (default 0.8)",
    )
    p.add_argument(
        "--bottom-gap",
        type=float,
        default=0.0,
        help="metres a box starts above the ground under its points (default 0: KITTI's "
        "labels start at the road; the shipped stage 3 mined with 0.05, design §4.11)",
    )
    p.add_argument(
        "--scan-files",
        choices=("bin", "link"),
        default="bin",
        help="velodyne/ as .bin copies (default) or links to the original files",
    )
    p.add_argument("--figure", default=None, help="bird's-eye PNG (default OUT/mining.png)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mcstn.errors import DataError
    from mcstn.mining.fit import ShapeLimits
    from mcstn.mining.mine import MiningSettings
    from mcstn.mining.pipeline import mine_folder
    from mcstn.progress import StageBars

    if args.min_scans < 1 or args.min_points < 1 or args.max_range <= 0:
        raise DataError("--min-scans and --min-points must be >= 1, --max-range > 0")
    if not -0.3 <= args.bottom_gap <= 0.3:
        raise DataError(f"--bottom-gap must lie in [-0.3, 0.3] m, got {args.bottom_gap}")
    settings = replace(
        MiningSettings(),
        min_scans=args.min_scans,
        min_points=args.min_points,
        min_objects=args.min_objects,
        max_range=args.max_range,
        min_alignment=args.min_alignment,
        limits=replace(ShapeLimits(), bottom_gap=args.bottom_gap),
    )
    progress = StageBars("mine", enabled=not args.quiet)
    summary, _, result = mine_folder(
        args.scans,
        args.out,
        args.poses,
        settings,
        scan_files=args.scan_files,
        figure=args.figure,
        progress=progress,
    )
    progress.close()
    cars = sum(o.cls == "Car" for o in result.objects)
    tracks = ", ".join(f"{k} {v}" for k, v in summary["tracklets"].items()) or "none"
    print(
        f"mined {len(result.objects)} still vehicles ({cars} Car, {len(result.objects) - cars} "
        f"Van) from {summary['n_scans']} scans ({summary['path_length_m']:.0f} m, poses "
        f"{summary['poses']}, alignment {result.alignment:.2f}); tracklets: {tracks}; "
        f"{summary['label_rows']} label rows",
        file=sys.stdout,
    )
    print(f"tree: {Path(args.out)}  picture: {summary['figure']}")
    return 0
