"""``mcstn synth``: write a synthetic LiDAR world as a KITTI tracking tree."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from mcstn.errors import DataError
from mcstn.simulator.layouts import register_format_options, run_format


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "synth",
        help="generate a synthetic LiDAR world in KITTI tracking format",
        description="Simulate streets seen by a 64-beam LiDAR on a moving car and write "
        "velodyne/, label_02/ and calib/ (KITTI tracking layout). Same seed, same files.",
    )
    p.add_argument("--out", required=True, help="output folder (the KITTI tracking root)")
    _add_world_options(p)
    _add_sensor_options(p)
    _add_street_options(p)
    p.add_argument("--preview", default=None, metavar="PNG", help="also render a BEV PNG")
    p.add_argument("--preview-frame", type=int, default=0, help="frame shown by --preview")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _add_world_options(p) -> None:
    """Scenes, frames, seed, classes, replayed trajectories and the output format."""
    p.add_argument("--scenes", type=int, default=1, help="number of scenes (default 1)")
    p.add_argument(
        "--frames",
        type=int,
        default=None,
        help="frames per scene at 10 Hz (default 100; "
        "with --trajectories: all frames of the real sequence)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--classes", default="Car,Pedestrian,Van,Cyclist", help="comma-separated object classes"
    )
    p.add_argument(
        "--trajectories",
        default=None,
        metavar="PATH/label_02",
        help="replay the object boxes of real KITTI label files (calib from ../calib)",
    )
    p.add_argument(
        "--sequences",
        default=None,
        metavar="IDS",
        help="with --trajectories: replay these sequence ids, e.g. 19,20 (the KITTI test split) "
        "or 0-20, instead of the first --scenes",
    )
    register_format_options(p)
    p.add_argument("--first-scene", type=int, default=0, help="id of the first scene written")


def _add_sensor_options(p) -> None:
    """The simulated LiDAR."""
    p.add_argument("--azimuth-columns", type=int, default=2000, help="LiDAR columns per turn")
    p.add_argument(
        "--beams",
        type=int,
        default=None,
        help="LiDAR beams of the default sensor (default 64); not with --sensor, whose model "
        "fixes its beams",
    )
    p.add_argument(
        "--sensor",
        default=None,
        metavar="NAME",
        help="LiDAR model: hdl64 (default), pandar64, hdl32, vlp32c, os1-64 (at "
        "--azimuth-columns), or random (model, mounting height 1.6-2.1 m and noise drawn per "
        "scene; resolution scaled by --azimuth-columns / 2000); not with --beams",
    )
    p.add_argument(
        "--max-range",
        type=float,
        default=None,
        metavar="M",
        help="the LiDAR's maximum range in metres (default: the model's, 100-120 m); "
        "long-range sensors (Pandar64, Pandar128, Ouster OS2) reach 200 m",
    )


def _add_street_options(p) -> None:
    """What the generated streets hold and what is labelled."""
    p.add_argument(
        "--label-view",
        choices=("camera", "all"),
        default="camera",
        help="label what camera 2 sees (KITTI, default) or every object within --label-range",
    )
    p.add_argument(
        "--label-range",
        type=float,
        default=60.0,
        metavar="M",
        help="generated streets: label objects within M metres of the sensor (default 60, "
        "KITTI's; PandaSet and Waymo label far beyond; the sensor sees to --max-range)",
    )
    p.add_argument(
        "--parking",
        choices=("spaced", "rows"),
        default="spaced",
        help="generated streets: single parked vehicles 5-40 m apart (default) or kerbside "
        "rows with 0.4-2.5 m bumper gaps, where neighbours hide each other",
    )
    p.add_argument(
        "--road-below",
        default=None,
        metavar="LO,HI",
        help="depth (m) of the rendered road below the label boxes' bottoms, drawn per scene "
        "from U(LO, HI); negative = above (default 0.02,0.1); replayed scenes too",
    )
    p.add_argument(
        "--ego-speed",
        default=None,
        metavar="LO,HI",
        help="generated streets: the ego's cruise speed (m/s), drawn per scene from U(LO, HI) "
        "(default 6,11); the vehicles near it follow it",
    )
    p.add_argument(
        "--through-traffic",
        type=float,
        default=None,
        metavar="PER_S",
        help="generated streets: oncoming vehicles entering per second (default 0.18); "
        "a third as many overtake the ego from behind",
    )
    p.add_argument(
        "--passing-speed",
        type=float,
        default=None,
        metavar="M_S",
        help="generated streets: the least speed (m/s) of the vehicles overtaking the ego, "
        "times U(1, 1.25) (default: 1.2-1.5 times the ego's speed only), so that a creeping "
        "ego's parked neighbours get passed close by at town speed",
    )


def parse_sequences(text: str | None) -> list[int] | None:
    """``"19,20"`` / ``"0-16,19"`` -> sequence ids (the KITTI split syntax of
    :func:`mcstn.data.kitti.resolve_split`); None stays None."""
    if text is None:
        return None
    from mcstn.data.kitti import resolve_split

    try:
        return resolve_split(text)
    except DataError as exc:
        raise DataError(f"--sequences: {exc}") from None


def world_settings(
    parking: str,
    road_below: str | None,
    ego_speed: str | None = None,
    through_traffic: float | None = None,
    passing_speed: float | None = None,
):
    """The generator's :class:`~mcstn.simulator.WorldSettings` from the command line
    (``road_below`` ``"LO,HI"`` metres, ``ego_speed`` ``"LO,HI"`` m/s, ``through_traffic``
    oncoming vehicles per second, a third as many from behind, ``passing_speed`` m/s; None:
    the default); DataError naming the flag for a malformed or out-of-range value."""
    from mcstn.simulator import WorldSettings

    ranges: dict = {}  # only the values typed: the others keep WorldSettings' defaults
    typed: dict[str, dict] = {}  # flag -> the settings it sets
    if through_traffic is not None:
        typed["--through-traffic"] = {
            "oncoming_per_s": through_traffic,
            "behind_per_s": through_traffic / 3.0,
        }
    if passing_speed is not None:
        typed["--passing-speed"] = {"passing_speed": passing_speed}
    for flag, values in typed.items():
        try:
            WorldSettings(**values)  # its range checks, named by the flag
        except ValueError as exc:
            raise DataError(f"{flag}: out of range ({exc})") from None
        ranges.update(values)
    for name, flag, text in (
        ("road_below", "--road-below", road_below),
        ("ego_speed", "--ego-speed", ego_speed),
    ):
        if text is None:
            continue
        try:
            lo, hi = (float(v) for v in text.split(","))
            ranges[name] = (lo, hi)
            WorldSettings(**{name: ranges[name]})  # its range check, named by the flag
        except ValueError as exc:
            raise DataError(f"{flag}: expected LO,HI in range, got {text!r} ({exc})") from None
    return WorldSettings(parking=parking, **ranges)


def run(args: argparse.Namespace) -> int:
    from mcstn.simulator import LidarSensor, RandomSensor, generate_world, sensor_preset

    if args.scenes < 1:
        raise DataError("--scenes must be >= 1")
    if args.sequences is not None and not args.trajectories:
        raise DataError("--sequences needs --trajectories (the label_02 folder to replay)")
    if args.beams is not None and args.sensor is not None:
        raise DataError(
            f"--beams cannot be combined with --sensor {args.sensor}: the sensor model fixes "
            "its beams (leave out --beams, or --sensor for the 64-beam default with --beams)"
        )
    beams = 64 if args.beams is None else args.beams
    if args.azimuth_columns < 16 or beams < 1:
        raise DataError("--azimuth-columns must be >= 16 and --beams >= 1")
    if args.max_range is not None and args.max_range <= 0:
        raise DataError(f"--max-range must be > 0 m, got {args.max_range}")
    if args.label_range <= 0:
        raise DataError(f"--label-range must be > 0 m, got {args.label_range}")
    sensor = LidarSensor(n_beams=beams, n_azimuth=args.azimuth_columns)
    if args.sensor == "random":
        sensor = RandomSensor(args.azimuth_columns, max_range=args.max_range)
    elif args.sensor is not None:
        try:
            sensor = replace(sensor_preset(args.sensor), n_azimuth=args.azimuth_columns)
        except ValueError as exc:
            raise DataError(str(exc)) from None
    if args.max_range is not None and isinstance(sensor, LidarSensor):
        sensor = replace(sensor, max_range=args.max_range)
    frames = args.frames if args.frames is not None or args.trajectories else 100
    settings = world_settings(
        args.parking, args.road_below, args.ego_speed, args.through_traffic, args.passing_speed
    )
    start = time.perf_counter()

    def progress(scene: int, frame: int, total: int) -> None:
        if not args.quiet and (frame + 1 == total or (frame + 1) % 50 == 0):
            print(f"scene {scene:04d}: frame {frame + 1}/{total}", file=sys.stderr)

    kitti_root = Path(args.out) if args.format == "kitti" else Path(args.out) / "kitti"
    stats = generate_world(
        kitti_root,
        scenes=args.scenes,
        frames=frames,
        seed=args.seed,
        classes=args.classes,
        trajectories=args.trajectories,
        sensor=sensor,
        first_scene=args.first_scene,
        progress=progress,
        label_view=args.label_view,
        sequences=parse_sequences(args.sequences),
        settings=settings,
        label_range=args.label_range,
    )
    for s in stats:
        tracks = ", ".join(f"{k} {v}" for k, v in s.tracks.items()) or "none"
        print(
            f"scene {s.scene:04d}: {s.frames} frames, {s.points_per_scan:.0f} points/scan, "
            f"{s.labels} labels, tracklets: {tracks}, {s.frames_per_second:.1f} frames/s"
        )
    print(f"wrote {len(stats)} scene(s) to {kitti_root} in {time.perf_counter() - start:.1f} s")
    converted = run_format(args, kitti_root, args.out)
    if converted is not None:
        print(f"converted to {args.format} in {args.out}: {converted}")
    if args.preview:
        out = preview(kitti_root, stats[0].scene, args.preview_frame, Path(args.preview))
        print(f"preview: {out}")
    return 0


def preview(root: Path, scene: int, frame: int, out_path: Path) -> Path:
    """BEV PNG of one written frame with its labelled boxes (read back like KITTI)."""
    from mcstn.data.kitti import KittiTracking
    from mcstn.data.scans import read_scan
    from mcstn.viz.bev import render_bev

    ds = KittiTracking(root, split=[scene], category="all")
    points = read_scan(root / "velodyne" / f"{scene:04d}" / f"{frame:06d}.bin")
    colors = {"Car": "lime", "Van": "cyan", "Pedestrian": "red", "Cyclist": "orange"}
    sets = []
    for cls, col in colors.items():
        boxes = [
            t.boxes[t.frames.index(frame)]
            for t in ds.tracklets
            if t.category == cls and frame in t.frames
        ]
        if boxes:
            sets.append({"boxes": boxes, "color": col, "label": f"{cls} ({len(boxes)})"})
    return render_bev(
        points,
        box_sets=sets,
        extent=(-30.0, 70.0, -40.0, 40.0),
        title=f"synthetic scan: scene {scene:04d} frame {frame} ({len(points)} points)",
        out_path=out_path,
    )
