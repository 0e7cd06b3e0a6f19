"""``mcstn data stats``: tracklets and frames per class of a dataset split."""

from __future__ import annotations

import argparse
import json

from mcstn.errors import DataError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("data", help="inspect datasets")
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION")
    stats = sub.add_parser("stats", help="number of tracklets and frames per class")
    stats.add_argument("--dataset", default="kitti", choices=["kitti"])
    stats.add_argument("--root", required=True, help="KITTI tracking training/ folder")
    stats.add_argument(
        "--split", default="train", help="train, val, test, all, or scene indices like '0,3,5-7'"
    )
    stats.add_argument("--category", default="all", help="Car, Pedestrian, Van, Cyclist or all")
    stats.add_argument("--json", action="store_true", help="print JSON instead of a table")
    stats.add_argument(
        "--legacy-calibration", action="store_true", help="leave R_rect out of the label chain"
    )
    stats.set_defaults(func=_stats)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _stats(args: argparse.Namespace) -> int:
    from mcstn.data.kitti import KittiTracking

    if args.dataset != "kitti":
        raise DataError(f"dataset {args.dataset!r} is not supported by 'data stats'")
    dataset = KittiTracking(
        args.root,
        split=args.split,
        category=args.category,
        legacy_calibration=args.legacy_calibration,
    )
    stats = dataset.stats()
    if args.json:
        payload = {"dataset": args.dataset, "split": args.split, "scenes": dataset.scenes}
        payload["classes"] = stats
        print(json.dumps(payload, indent=2))
        return 0
    print(f"{args.dataset} split {args.split} (scenes {dataset.scenes})")
    print(f"{'class':<16}{'tracklets':>10}{'frames':>10}")
    for category, row in stats.items():
        print(f"{category:<16}{row['tracklets']:>10}{row['frames']:>10}")
    total_t = sum(r["tracklets"] for r in stats.values())
    total_f = sum(r["frames"] for r in stats.values())
    print(f"{'total':<16}{total_t:>10}{total_f:>10}")
    return 0
