"""``mcstn track``: follow one object (``--box``) or many (``--boxes``) through your own
scans: a folder of scan files or a recording's PointCloud2 topic (``--topic``)."""

from __future__ import annotations

import argparse

from mcstn.cli.common import add_device_arg, add_overrides_arg, add_threads_arg
from mcstn.cli.track_setup import CLASS_WEIGHTS, METHOD_NAMES, METHODS
from mcstn.cli.track_targets import MIN_FIRST_POINTS, parse_box  # noqa: F401 (parse_box: API)
from mcstn.errors import ConfigError

# torch intra-op threads of a track run without --threads or OMP_NUM_THREADS: the cores other
# processes leave free (common.free_cores). On a 2-core AMD EPYC (scripts/track_threads.py,
# docs/own-data.md) 2 threads tracked 1.2-2x faster than 1 on the idle machine, and 1 thread
# 1.6-2.3x faster than 2 beside one busy core


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track", help="track objects through a folder of scans or a recording"
    )
    _add_input_options(p)
    _add_tracker_options(p)
    _add_run_options(p)
    p.set_defaults(func=run)


def _add_input_options(p) -> None:
    """The scans, their times and the first boxes."""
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
        help="many objects: a CSV of first-frame boxes, columns track_id,class,x,y,z,w,l,h,yaw "
        "(track_id a whole number)",
    )
    p.add_argument(
        "--class",
        dest="category",
        default=None,
        metavar="CLASS",
        help="the class of the --box object (Car, Van, Pedestrian, Cyclist, ...): picks its "
        "shipped weights without --checkpoint and its size checks (default: Car)",
    )
    p.add_argument(
        "--timestamps",
        metavar="FILE",
        default=None,
        help="a folder's scan times: one line per scan, TIME or NAME TIME, in seconds (they "
        "reach the motion prior; recordings carry their own)",
    )
    p.add_argument(
        "--poses",
        metavar="FILE|estimate|none",
        default="auto",
        help="the scans' sensor poses, for the hold of objects still in the world "
        "(tracker.hold): a KITTI odometry poses file (one 3x4 row-major line per scan, scan i "
        "into scan 0), estimate (KISS-ICP scan by scan) or none (default: "
        "estimated where kiss-icp is installed)",
    )


def _add_tracker_options(p) -> None:
    """Which tracker, which weights, which test-time settings."""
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
        "--on-no-points",
        choices=("network", "keep", "constant_velocity"),
        default=None,
        help="what to do when the search region is empty: the network's box, the last box, or "
        "the last box moved on (default: the checkpoint's tracker.empty_search)",
    )
    add_overrides_arg(p, help="a tracker setting, e.g. --set tracker.network_only=true")


def _add_run_options(p) -> None:
    """Outputs, what to do with suspect input, threads and device."""
    p.add_argument(
        "--out",
        required=True,
        help="output JSON (a CSV is written next to it: --out b.json -> b.json, b.csv)",
    )
    p.add_argument(
        "--allow-empty-start",
        action="store_true",
        help=f"track even a first box holding fewer than {MIN_FIRST_POINTS} scan points (with "
        "--boxes, such objects are otherwise left out and listed in the output)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="track boxes that look wrong (a car wider than long, a pedestrian longer than "
        "1.5 m, a yaw beyond 2 pi, times that look like milliseconds) instead of stopping",
    )
    p.add_argument(
        "--skip-bad-scans",
        action="store_true",
        help="skip unreadable scans (flagged skipped in the output) instead of stopping before "
        "tracking",
    )
    p.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        default=None,
        help="also write a Rerun recording of the run (needs the [viz] extra)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_threads_arg(
        p,
        help="torch intra-op threads (default: OMP_NUM_THREADS when set, else the cores other "
        "processes leave free by the load average: on a 2-core machine 2 threads were faster "
        "idle, 1 beside a busy core)",
    )
    add_device_arg(p)


def run(args: argparse.Namespace) -> int:
    from mcstn.cli.common import default_threads, free_cores
    from mcstn.cli.track_run import output_paths
    from mcstn.cli.track_setup import canonical_class, parse_checkpoints
    from mcstn.cli.track_targets import Target, read_boxes_csv
    from mcstn.data.recordings import open_scans

    single = args.box is not None
    checkpoints = parse_checkpoints(args.checkpoint)
    if args.category is not None and not single:
        raise ConfigError("--class is for --box; --boxes gives each object's class in its rows")
    if single:
        category = canonical_class(args.category) if args.category else None
        if category is None and args.method == "mcstn" and not checkpoints:
            category = "Car"  # the default weights: synthetic-car
        targets = [Target(parse_box(args.box), None, category)]
    else:
        targets = read_boxes_csv(args.boxes)
    if args.method == "mcstn" and single and not checkpoints and category not in CLASS_WEIGHTS:
        raise ConfigError(
            f"no shipped weights for class {category!r} (shipped: "
            f"{', '.join(f'{c}: {w}' for c, w in CLASS_WEIGHTS.items())}); give --checkpoint"
        )
    check_boxes(targets, args.force)
    output_paths(args.out, args.rerun)  # refuse clashing outputs before tracking
    if args.rerun:
        from mcstn.viz.rerun import import_rerun

        import_rerun()  # fail before tracking when rerun-sdk is missing
    scans = open_scans(args.scans, args.topic)
    if args.timestamps:
        if not hasattr(scans, "use_timestamps"):
            raise ConfigError(f"--timestamps: {args.scans} is a {scans.kind} with its own times")
        scans.use_timestamps(args.timestamps)
        check_times(scans.timestamps, args.timestamps, args.force)
    skip = check_scans(scans, args.skip_bad_scans)
    from mcstn.data.scene_poses import StreamPoses

    poses = StreamPoses(args.poses, len(scans))  # a bad poses file stops before tracking
    import torch

    before = torch.get_num_threads()
    threads = default_threads(args.threads, free_cores())
    try:
        _track(args, scans, targets, checkpoints, skip, single, threads, poses)
    finally:
        if args.threads is None:  # the default is this run's: callers in-process keep theirs
            torch.set_num_threads(before)
    return 0


def _track(args, scans, targets, checkpoints, skip, single: bool, threads: int, poses) -> None:
    from mcstn.cli.track_run import track_objects, write_configs, write_outputs
    from mcstn.cli.track_setup import TrackerFactory

    factory = TrackerFactory(
        args.method, checkpoints, args.device, args.on_no_points, args.overrides
    )
    run = track_objects(
        scans,
        targets,
        factory,
        args.allow_empty_start,
        skip=skip,
        skip_bad=args.skip_bad_scans,
        single=single,
        progress=not args.quiet,
        poses=poses,
    )
    meta = {"scans": str(scans.source), "method": args.method}
    json_path, csv_path = write_outputs(run, args.out, meta, args.rerun)
    write_configs(factory, run, json_path, single)
    print(summary(run, single, threads) + f" -> {json_path} and {csv_path}")
    if args.rerun:
        _write_recording(args, scans, run, factory)


def summary(run, single: bool, threads: int) -> str:
    """The line printed at the end: what was tracked, how fast, what was left out."""
    tracked, frames = run.tracked, run.frames
    speed = f"{run.seconds:.1f} s, {run.frames_per_second:.1f} frames/s"
    if not single:
        speed += f", {len(tracked) * run.frames_per_second:.1f} object-frames/s"
    speed += f", {threads} thread{'s' * (threads != 1)}"
    line = f"tracked {frames} frames ({speed})"
    if not single:
        line = f"tracked {len(tracked)} of {len(run.series)} objects over {frames} frames ({speed})"
    notes = []
    left = [s for s in run.series if s not in tracked]
    if left:
        ids = ", ".join(str(s.track_id) for s in left)
        notes.append(f"{len(left)} left out (too few first-box points: track {ids})")
    if run.skipped:
        notes.append(f"{len(run.skipped)} scan{'s' * (len(run.skipped) != 1)} skipped")
    return line + (f"; {'; '.join(notes)}" if notes else "")


def check_boxes(targets, force: bool) -> None:
    """The first boxes' numbers (:func:`~mcstn.cli.track_checks.box_findings`): warnings on
    stderr, errors raised together (warnings with ``force``)."""
    from mcstn.cli.track_checks import box_findings
    from mcstn.cli.track_run import warn

    errors = []
    for target in targets:
        for finding in box_findings(target):
            if finding.error and not force:
                errors.append(finding.message)
            else:
                warn(finding.message)
    if errors:
        raise ConfigError("; ".join(errors) + " (--force tracks the boxes as given)")


def check_times(times: list[float], path: str, force: bool) -> None:
    """Refuse scan times whose median gap looks like milliseconds or nanoseconds (unless
    ``force``)."""
    import statistics

    if len(times) < 2:
        return
    gap = statistics.median(b - a for a, b in zip(times, times[1:]))
    if gap >= 10.0 and not force:
        raise ConfigError(
            f"--timestamps {path}: scans {gap:g} s apart (median): milliseconds or "
            "nanoseconds? The times are in seconds (--force takes them as given)"
        )


def check_scans(scans, skip_bad: bool) -> dict[int, str]:
    """Every scan checked before tracking (:meth:`ScanSequence.check`): the unreadable ones
    (an error naming them, or skipped with ``skip_bad``) and warnings for suspicious ones."""
    from mcstn.cli.track_run import warn
    from mcstn.errors import ScanError

    bad, warnings = scans.check()
    for line in warnings:
        warn(line)
    if bad and (not skip_bad or 0 in bad):
        listed = "; ".join(bad[k] for k in sorted(bad)[:3])
        more = f" and {len(bad) - 3} more" if len(bad) > 3 else ""
        where = f"{len(bad)} of {len(scans)} scans cannot be read: {listed}{more}"
        if 0 in bad:
            raise ScanError(f"{where}; the first one holds the first boxes")
        raise ScanError(f"{where} (--skip-bad-scans tracks on without them)")
    for k in sorted(bad):
        warn(f"skipping scan {k}: {bad[k]}")
    return bad


def _write_recording(args, scans, run, factory) -> None:
    from mcstn.viz.track_views import write_track_recording

    series = [s.tracked_rows() for s in run.tracked]
    settings = None
    if args.method == "mcstn":
        from mcstn.tracking.state import crop_settings

        tracker = factory.new(series[0].category)
        settings = crop_settings(tracker.tracker_config, tracker.config.model)
    path = write_track_recording(
        args.rerun, scans, series, method=METHOD_NAMES[args.method], settings=settings
    )
    print(f"wrote {path} (rerun FILE)")
