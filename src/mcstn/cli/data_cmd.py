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
    add_dataset_args(stats)
    stats.add_argument("--json", action="store_true", help="print JSON instead of a table")
    stats.set_defaults(func=_stats)
    first = sub.add_parser(
        "first-boxes",
        help="the labelled boxes of one frame as mcstn track --boxes first.csv",
        description="Write every object of the chosen classes labelled in one frame of one "
        "scene as first.csv (track_id,class,x,y,z,w,l,h,yaw: the --boxes file of mcstn "
        "track), in the scan's sensor frame, converted by the dataset's own reader.",
    )
    add_dataset_args(first, split_default="all")
    first.add_argument(
        "--scene",
        default=None,
        help="the scene when the split holds several (KITTI: a scene index, or --split N; "
        "nuScenes: a scene name; Waymo: a segment name)",
    )
    first.add_argument(
        "--frame",
        type=int,
        default=0,
        help="the scene's frame index (KITTI: the label file's frame, the scan 00000N; "
        "nuScenes: the LIDAR_TOP sweep index; Waymo: the segment's frame; default 0)",
    )
    first.add_argument("--out", required=True, help="the CSV to write (first.csv)")
    first.add_argument(
        "--min-points",
        type=int,
        default=0,
        help="leave out boxes holding fewer scan points than this (default 0: every box)",
    )
    first.set_defaults(func=_first_boxes)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def add_dataset_args(parser: argparse.ArgumentParser, split_default: str | None = None) -> None:
    """The dataset flags of ``data stats`` and ``data first-boxes``."""
    parser.add_argument("--dataset", default="kitti", choices=list(DATASETS))
    parser.add_argument(
        "--root",
        required=True,
        help="KITTI tracking training/ folder, nuScenes root (holding v1.0-*/) or the "
        "Waymo LiDAR-SOT root (holding benchmark/)",
    )
    default = split_default or "train"
    parser.add_argument(
        "--split",
        default=split_default,
        help="KITTI: train (scenes 0-16), val (17-18), test (19-20), all (every scene of the "
        "tree) or scene indices like 0, 19-20 or 0,3,5-7 (default "
        f"{default}); nuScenes: a split name, all or scene names (default "
        f"{split_default or 'val'}); Waymo: easy, medium, hard or all (default all)",
    )
    parser.add_argument(
        "--category", default="all", help="a class of the dataset, comma-separated ones, or all"
    )
    parser.add_argument(
        "--legacy-calibration", action="store_true", help="KITTI: leave R_rect out of the labels"
    )
    parser.add_argument("--version", default=None, help="nuScenes table folder (v1.0-...)")
    parser.add_argument("--split-file", default=None, help="nuScenes scene lists (JSON/YAML)")
    parser.add_argument(
        "--key-frames-only", action="store_true", help="nuScenes: count key frames only"
    )


def open_dataset(args: argparse.Namespace, every_instance: bool = False):
    """(the reader of the dataset flags, the split used). ``every_instance``: nuScenes keeps
    instances whose first annotation holds no lidar point (evaluation leaves them out)."""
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
        if dataset_name == "nuscenes" and every_instance:
            from mcstn.data.nuscenes import NuScenesTracking

            dataset = NuScenesTracking(
                args.root,
                version=args.version,
                split=split,
                category=args.category,
                key_frames_only=args.key_frames_only,
                split_file=args.split_file,
                skip_empty_first=False,
                missing="flag",
            )
        else:
            dataset = build_dataset(data_cfg, split, args.category)
    except DataError as exc:
        if dataset_name == "nuscenes" and not args.split_file and "split file" in str(exc):
            raise DataError(f"{exc}; here: --split-file FILE, or --split all") from None
        if dataset_name == "kitti" and "not found" in str(exc):
            raise DataError(f"{exc}{kitti_split_hint(args.root, split)}") from None
        raise
    return dataset, split


def _stats(args: argparse.Namespace) -> int:
    dataset, split = open_dataset(args)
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


def _first_boxes(args: argparse.Namespace) -> int:
    import sys

    from mcstn.cli.track_setup import CLASS_WEIGHTS, canonical_class
    from mcstn.cli.track_targets import MIN_FIRST_POINTS
    from mcstn.data.first_boxes import count_points, frame_boxes, scan_file, write_first_boxes
    from mcstn.errors import DataError, ScanError

    dataset, _ = open_dataset(args, every_instance=True)
    boxes = frame_boxes(dataset, args.frame, args.scene)
    scene, scan = boxes[0].tracklet.scene, scan_file(dataset, boxes[0])
    try:
        count_points(dataset, boxes)
    except (DataError, ScanError, OSError) as exc:
        if args.min_points > 0:
            raise DataError(f"--min-points needs the frame's scan: {exc}") from None
        print(f"note: the boxes' points not counted ({exc})", file=sys.stderr)
    if getattr(dataset, "missing_frames", None):  # nuScenes reads a missing sweep as empty
        if args.min_points > 0:
            raise DataError(f"--min-points needs the frame's scan: {scan} not found")
        for first in boxes:
            first.points = None
    left_out = [b for b in boxes if b.points is not None and b.points < args.min_points]
    boxes = [b for b in boxes if b not in left_out]
    if not boxes:
        raise DataError(
            f"every box of frame {args.frame} (scene {scene}) holds fewer than "
            f"{args.min_points} points: lower --min-points"
        )
    path = write_first_boxes(args.out, boxes)
    per_class: dict[str, int] = {}
    for b in boxes:
        per_class[b.category] = per_class.get(b.category, 0) + 1
    counts = ", ".join(f"{c} {n}" for c, n in per_class.items())
    print(
        f"wrote {len(boxes)} first box{'es' * (len(boxes) != 1)} of {args.dataset} scene "
        f"{scene}, frame {args.frame} ({counts}) -> {path}"
    )
    if left_out:
        ids = ", ".join(f"{b.track_id} ({b.points})" for b in left_out)
        print(f"left out {len(left_out)} with fewer than {args.min_points} points: {ids}")
    few = [b for b in boxes if b.points is not None and b.points < MIN_FIRST_POINTS]
    if few:
        ids = ", ".join(f"{b.track_id} ({b.points})" for b in few)
        print(
            f"warning: {len(few)} {'boxes hold' if len(few) > 1 else 'box holds'} fewer than "
            f"{MIN_FIRST_POINTS} scan points: {ids}; --min-points {MIN_FIRST_POINTS} leaves "
            "them out",
            file=sys.stderr,
        )
    unknown = sorted(
        {b.category for b in boxes if canonical_class(b.category) not in CLASS_WEIGHTS}
    )
    if unknown:
        pairs = ",".join(f"{c}=NAME" for c in unknown)
        print(
            f"note: no shipped weights for {', '.join(unknown)}: mcstn track --checkpoint {pairs}"
        )
    if scan is not None:
        print(f"first scan: {scan}")
        if args.dataset == "kitti":
            folder = scan.parent
            names = [p.name for p in folder.iterdir() if p.is_file()] if folder.is_dir() else []
            first_in_folder = min(names, default=scan.name)
            if scan.name != first_in_folder:
                print(
                    f"note: mcstn track starts at the folder's first scan ({first_in_folder}); "
                    f"give it a folder that starts at {scan.name}"
                )
            print(f"track them: mcstn track --scans {folder} --boxes {path} --out tracks.json")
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
