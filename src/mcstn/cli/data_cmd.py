"""``mcstn data stats``: tracklets and frames per class of a dataset split, for every dataset
the package reads (KITTI tracking, nuScenes, Waymo LiDAR-SOT), as one table or JSON."""

from __future__ import annotations

import argparse
import json

# --dataset value -> the config's data.dataset (``waymo-sot`` as ``mcstn synth --format``)
DATASETS = {"kitti": "kitti", "nuscenes": "nuscenes", "waymo": "waymo", "waymo-sot": "waymo"}
DEFAULT_SPLITS = {"kitti": "train", "nuscenes": "val", "waymo": "all"}
_DIFFICULTY_ORDER = ("easy", "medium", "hard", "unknown")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("data", help="inspect datasets")
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION")
    stats = sub.add_parser("stats", help="number of tracklets and frames per class")
    stats.add_argument("--dataset", default="kitti", choices=list(DATASETS))
    stats.add_argument(
        "--root",
        required=True,
        help="KITTI tracking training/ folder, nuScenes root (holding v1.0-*/) or the "
        "Waymo LiDAR-SOT root (holding benchmark/)",
    )
    stats.add_argument(
        "--split",
        default=None,
        help="KITTI: train (scenes 0-16), val (17-18), test (19-20), all (every scene of the "
        "tree) or scene indices like 0, 19-20 or 0,3,5-7 (default train); "
        "nuScenes: a split name, all or scene names (default val); "
        "Waymo: easy, medium, hard or all (default all)",
    )
    stats.add_argument(
        "--category", default="all", help="a class of the dataset, comma-separated ones, or all"
    )
    stats.add_argument("--json", action="store_true", help="print JSON instead of a table")
    stats.add_argument(
        "--legacy-calibration", action="store_true", help="KITTI: leave R_rect out of the labels"
    )
    stats.add_argument("--version", default=None, help="nuScenes table folder (v1.0-...)")
    stats.add_argument("--split-file", default=None, help="nuScenes scene lists (JSON/YAML)")
    stats.add_argument(
        "--key-frames-only", action="store_true", help="nuScenes: count key frames only"
    )
    stats.set_defaults(func=_stats)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _stats(args: argparse.Namespace) -> int:
    from mcstn.config import DataConfig
    from mcstn.data.registry import build_dataset
    from mcstn.errors import DataError

    dataset_name = DATASETS[args.dataset]
    split = args.split or DEFAULT_SPLITS[dataset_name]
    data_cfg = DataConfig(
        dataset=dataset_name,
        root=args.root,
        category=args.category,
        legacy_calibration=args.legacy_calibration,
        split_file=args.split_file,
        key_frames_only=args.key_frames_only,
        version=args.version,
    )
    try:
        dataset = build_dataset(data_cfg, split, args.category)
    except DataError as exc:
        if dataset_name == "nuscenes" and not args.split_file and "split file" in str(exc):
            raise DataError(f"{exc}; here: --split-file FILE, or --split all") from None
        if dataset_name == "kitti" and "not found" in str(exc):
            raise DataError(f"{exc}{kitti_split_hint(args.root, split)}") from None
        raise
    stats = dataset.stats()
    scenes = scene_names(dataset)
    if args.json:
        payload = {"dataset": args.dataset, "split": split, "scenes": scenes, "classes": stats}
        print(json.dumps(payload, indent=2))
        return 0
    shown = scenes if len(scenes) <= 12 else [*scenes[:6], "...", *scenes[-3:]]
    print(f"{args.dataset} split {split} ({len(scenes)} scenes: {', '.join(map(str, shown))})")
    print(stats_table(stats))
    return 0


def kitti_split_hint(root: str, split: str) -> str:
    """What to try when a KITTI split names scenes the tree lacks: the scenes it holds."""
    from pathlib import Path

    labels = Path(root) / "label_02"
    held = sorted(int(p.stem) for p in labels.glob("*.txt") if p.stem.isdigit())
    if not held:
        return ""
    shown = ",".join(map(str, held)) if len(held) <= 12 else f"{held[0]}-{held[-1]}"
    return (
        f"; split {split!r} names scenes this tree lacks (it holds scenes {shown}): "
        f"--split all reads every scene of the tree, --split {held[0]} one"
    )


def scene_names(dataset) -> list:
    """The dataset's scenes: KITTI scene indices, nuScenes scene names, Waymo segments."""
    scenes = getattr(dataset, "scenes", None)
    if scenes is None:
        return sorted({t.scene for t in dataset.tracklets})
    return [s["name"] if isinstance(s, dict) else s for s in scenes]


def stats_table(stats: dict[str, dict[str, int]]) -> str:
    """Class rows of tracklets and frames, then the dataset's own counts (nuScenes
    scored_frames, Waymo frames per difficulty), and a total row."""
    extra = []
    for row in stats.values():
        extra += [key for key in row if key not in ("tracklets", "frames", *extra)]
    extra.sort(key=lambda k: _DIFFICULTY_ORDER.index(k) if k in _DIFFICULTY_ORDER else -1)
    columns = ["tracklets", "frames", *extra]
    widths = [max(10, len(c) + 2) for c in columns]
    lines = [f"{'class':<16}" + "".join(f"{c:>{w}}" for c, w in zip(columns, widths))]
    rows = [
        *stats.items(),
        ("total", {c: sum(r.get(c, 0) for r in stats.values()) for c in columns}),
    ]
    for name, row in rows:
        lines.append(
            f"{name:<16}" + "".join(f"{row.get(c, 0):>{w}}" for c, w in zip(columns, widths))
        )
    return "\n".join(lines)
