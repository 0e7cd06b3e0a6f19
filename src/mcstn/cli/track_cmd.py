"""``mcstn track``: follow one object (``--box``) or many (``--boxes``) through your own
scans: a folder of scan files or a recording's PointCloud2 topic (``--topic``)."""

from __future__ import annotations

import argparse

from mcstn.cli.common import add_device_arg, add_overrides_arg
from mcstn.cli.track_setup import METHOD_NAMES, METHODS
from mcstn.cli.track_targets import MIN_FIRST_POINTS, parse_box  # noqa: F401 (parse_box: API)
from mcstn.errors import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track", help="track objects through a folder of scans or a recording"
    )
    p.add_argument(
        "--scans",
        required=True,
        help="a folder of .bin / .npy / .pcd / .ply / .las / .laz scans (one per frame, by "
        "name), a ROS 1 .bag, a ROS 2 bag folder (or .db3), or an .mcap file",
    )
    p.add_argument(
        "--topic", default=None, help="PointCloud2 topic of a recording (default: its only one)"
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--box",
        help='first-frame box "x,y,z,w,l,h,yaw" (m, rad, the scans\' frame); negative values '
        "work as written: --box -0.77,-30.94,0.79,1.65,4.92,2.00,4.67 (or --box=-0.77,...)",
    )
    what.add_argument(
        "--boxes",
        metavar="FIRST.csv",
        help="many objects: a CSV of first-frame boxes, columns track_id,class,x,y,z,w,l,h,yaw",
    )
    p.add_argument(
        "--method",
        choices=METHODS,
        default="mcstn",
        help="mcstn (the network, default) or a non-learned tracker: registration (ICP), "
        "kalman (constant velocity), previous (the first box, always)",
    )
    p.add_argument(
        "--checkpoint",
        default=None,
        help="checkpoint, weights file or shipped name (mcstn model weights lists them); with "
        "--boxes also CLASS=NAME,... (default per class: Car, Van: synthetic-car; Pedestrian, "
        "Cyclist: synthetic-pedestrian)",
    )
    p.add_argument(
        "--out",
        required=True,
        help="output JSON (a CSV is written next to it: --out b.json -> b.json, b.csv)",
    )
    p.add_argument(
        "--on-no-points",
        choices=("network", "keep", "constant_velocity"),
        default=None,
        help="what to do when the search region is empty: the network's box, the last box, or "
        "the last box moved on (default: the checkpoint's tracker.empty_search)",
    )
    add_overrides_arg(p, help="a tracker setting, e.g. --set tracker.network_only=true")
    p.add_argument(
        "--allow-empty-start",
        action="store_true",
        help=f"track even a first box holding fewer than {MIN_FIRST_POINTS} scan points",
    )
    p.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        default=None,
        help="also write a Rerun recording of the run (needs the [viz] extra)",
    )
    add_device_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mcstn.cli.track_run import output_paths, track_objects, write_configs, write_outputs
    from mcstn.cli.track_setup import TrackerFactory, parse_checkpoints
    from mcstn.cli.track_targets import Target, read_boxes_csv
    from mcstn.data.recordings import open_scans

    single = args.box is not None
    targets = [Target(parse_box(args.box))] if single else read_boxes_csv(args.boxes)
    checkpoints = parse_checkpoints(args.checkpoint)
    if args.method == "mcstn" and single and None not in checkpoints:
        raise ConfigError(
            "--checkpoint is needed with --box (a file or a shipped name; mcstn model weights "
            "lists them); --boxes picks the weights by class"
        )
    output_paths(args.out, args.rerun)  # refuse clashing outputs before tracking
    if args.rerun:
        from mcstn.viz.rerun import import_rerun

        import_rerun()  # fail before tracking when rerun-sdk is missing
    scans = open_scans(args.scans, args.topic)
    factory = TrackerFactory(
        args.method, checkpoints, args.device, args.on_no_points, args.overrides
    )
    series = track_objects(scans, targets, factory, args.allow_empty_start)
    json_path, csv_path = write_outputs(series, args.out, single, args.rerun)
    write_configs(factory, targets, json_path, single)
    frames = len(series[0].rows)
    if single:
        print(f"tracked {frames} frames -> {json_path} and {csv_path}")
    else:
        print(f"tracked {len(series)} objects, {frames} frames -> {json_path} and {csv_path}")
    if args.rerun:
        _write_recording(args, scans, series, factory)
    return 0


def _write_recording(args, scans, series, factory) -> None:
    from mcstn.viz.track_views import write_track_recording

    settings = None
    if args.method == "mcstn":
        from mcstn.tracking.state import crop_settings

        tracker = factory.new(series[0].category)
        settings = crop_settings(tracker.tracker_config, tracker.config.model)
    path = write_track_recording(
        args.rerun, scans, series, method=METHOD_NAMES[args.method], settings=settings
    )
    print(f"wrote {path} (rerun FILE)")
