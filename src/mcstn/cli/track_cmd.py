"""``mcstn track``: follow one object through your own scans (one file per frame)."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from mcstn.cli.common import add_device_arg, add_overrides_arg
from mcstn.errors import ConfigError
from mcstn.geometry import BOX_FIELDS


def register(subparsers) -> None:
    p = subparsers.add_parser("track", help="track one object through a folder of scans")
    p.add_argument("--scans", required=True, help="folder of .bin / .npy / .pcd scans, by name")
    p.add_argument(
        "--box",
        required=True,
        help='first-frame box "x,y,z,w,l,h,yaw" (m, rad, the scans\' frame); negative values '
        "work as written: --box -0.77,-30.94,0.79,1.65,4.92,2.00,4.67 (or --box=-0.77,...)",
    )
    p.add_argument("--checkpoint", required=True, help="checkpoint, weights or shipped name")
    p.add_argument("--out", required=True, help="output JSON (a CSV is written next to it)")
    p.add_argument(
        "--on-no-points",
        choices=("network", "keep", "constant_velocity"),
        default=None,
        help="what to do when the search region is empty (default: the checkpoint's config)",
    )
    p.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        default=None,
        help="also write a Rerun recording of the run (needs the [viz] extra)",
    )
    add_overrides_arg(
        p,
        help="set a test-time value of the checkpoint's config, e.g. --set tracker.seed=1 "
        "(repeatable; fields the trained network fixes are refused)",
    )
    add_device_arg(p)
    p.set_defaults(func=run)


def parse_box(text: str) -> np.ndarray:
    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise ConfigError(f"--box {text!r}: expected 7 comma-separated numbers") from None
    if len(values) != 7:
        raise ConfigError(
            f"--box {text!r}: expected 7 numbers (x,y,z,w,l,h,yaw), got {len(values)}"
        )
    return np.array(values)


def run(args: argparse.Namespace) -> int:
    from mcstn.config import save_config
    from mcstn.data.scans import list_scans, read_scan
    from mcstn.tracking import Tracker

    box = parse_box(args.box)
    if args.rerun:
        from mcstn.viz.rerun import import_rerun

        import_rerun()  # fail before tracking when rerun-sdk is missing
    paths = list_scans(args.scans)
    if not paths:
        raise ConfigError(f"{args.scans}: no .bin, .npy or .pcd scans found")
    sets = list(args.overrides)
    if args.on_no_points:
        sets.append(f"tracker.on_no_points={args.on_no_points}")
    tracker = Tracker.from_checkpoint(args.checkpoint, device=args.device, overrides=sets)
    tracker.init(read_scan(paths[0]), box)
    rows = [{"frame": 0, "file": paths[0].name, "box": box.tolist(), "score": 1.0, "lost": False}]
    for index, path in enumerate(paths[1:], 1):
        result = tracker.track(read_scan(path))
        rows.append(
            {
                "frame": index,
                "file": path.name,
                "box": result.box.tolist(),
                "score": result.score,
                "search_points": result.search_points,
                "lost": result.lost,
            }
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"box_fields": list(BOX_FIELDS), "frames": rows}, indent=2))
    with out.with_suffix(".csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["frame", "file", *BOX_FIELDS, "score", "lost"])
        for row in rows:
            writer.writerow([row["frame"], row["file"], *row["box"], row["score"], row["lost"]])
    save_config(tracker.config, out.with_suffix(".config.yaml"))  # the run's, test-time values
    print(f"tracked {len(rows)} frames -> {out} and {out.with_suffix('.csv')}")
    if args.rerun:
        from mcstn.tracking.state import crop_settings
        from mcstn.viz.rerun import record_track

        boxes = np.array([row["box"] for row in rows])
        scores = np.array([row["score"] for row in rows])
        settings = crop_settings(tracker.tracker_config, tracker.config.model)
        print(f"wrote {record_track(args.rerun, paths, boxes, scores, settings)} (rerun FILE)")
    return 0
