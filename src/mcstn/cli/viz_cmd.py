"""``mcstn viz``: BEV frames / GIF of an evaluated tracklet, pictures of ``mcstn track``
output, Success/Precision curves and Rerun recordings of evaluations."""

from __future__ import annotations

import argparse
from pathlib import Path

from mcstn.cli.common import add_config_args
from mcstn.errors import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser("viz", help="render tracklets and Success/Precision curves")
    sub = p.add_subparsers(dest="viz_command", metavar="WHAT", required=True)

    t = sub.add_parser("tracklet", help="BEV PNG frames + GIF of one tracklet of an evaluation")
    add_config_args(t)  # default: the folder's config.yaml
    t.add_argument("--eval-dir", required=True, help="output folder of mcstn eval")
    t.add_argument("--tracklet", default=None, help="tracklet id (default: the longest)")
    t.add_argument(
        "--split", default=None, help="the evaluated split (default: the folder's, else test)"
    )
    t.add_argument("--out", required=True, help="output folder")
    t.add_argument("--max-frames", type=int, default=None)
    t.set_defaults(func=run_tracklet)

    register_track(sub)

    c = sub.add_parser("curves", help="Success / Precision curves of evaluations")
    c.add_argument("eval_dirs", nargs="+", help="folders of mcstn eval (name=DIR to label)")
    c.add_argument("--category", default=None)
    c.add_argument("--out", required=True, help="output PNG")
    c.set_defaults(func=run_curves)

    r = sub.add_parser("rerun", help="a Rerun recording (.rrd) of evaluations ([viz] extra)")
    r.add_argument(
        "eval_dirs", nargs="+", help="folders of mcstn eval; name=DIR to label (first: MCSTN)"
    )
    r.add_argument("--out", required=True, help="output .rrd file (open it with: rerun FILE)")
    add_config_args(r)  # default: the first folder's config.yaml
    r.add_argument("--split", default=None, help="the evaluated split (default: the folder's)")
    r.add_argument(
        "--tracklet", action="append", default=None, help="tracklet id (repeat; default: all)"
    )
    r.add_argument("--max-scan-points", type=int, default=20_000, help="scan points kept per frame")
    r.set_defaults(func=run_rerun)


def _load_result(eval_dir: Path):
    from mcstn.evaluation.results import EvaluationResult

    path = eval_dir / "result.json"
    if not path.is_file():
        raise ConfigError(f"{eval_dir}: no result.json (is this an mcstn eval output folder?)")
    return EvaluationResult.from_json(path)


def register_track(sub) -> None:
    k = sub.add_parser(
        "track", help="mcstn track output drawn over its scans: BEV PNG, GIF or Rerun .rrd"
    )
    k.add_argument("--scans", required=True, help="the scans given to mcstn track")
    k.add_argument("--topic", default=None, help="PointCloud2 topic of a recording")
    k.add_argument("--boxes", required=True, help="mcstn track's JSON or CSV")
    k.add_argument(
        "--labels",
        default=None,
        help="boxes to compare with (drawn dashed), in the same JSON / CSV layout, matched by "
        "track_id",
    )
    k.add_argument(
        "--out",
        required=True,
        help="F.png (one frame), F.gif (every frame) or F.rrd (a Rerun recording, [viz])",
    )
    k.add_argument("--frame", type=int, default=None, help="PNG: the frame (default: the last)")
    k.add_argument("--max-frames", type=int, default=None, help="GIF: the first N frames")
    k.add_argument("--fps", type=float, default=5.0, help="GIF: frames per second")
    k.add_argument(
        "--zoom",
        type=float,
        default=None,
        metavar="METRES",
        help="half-width of the view (default: fitted to every track's boxes + 10 m)",
    )
    k.add_argument(
        "--follow",
        default=None,
        metavar="TRACK_ID",
        help="centre the view on this track in every frame (a single --box run: track); "
        "without --zoom it shows 5 of the object's lengths, at least +-6 m",
    )
    k.set_defaults(func=run_track)


def run_track(args: argparse.Namespace) -> int:
    from mcstn.data.recordings import open_scans
    from mcstn.data.track_files import read_tracks
    from mcstn.viz import track_views

    out = Path(args.out)
    kinds = {".png": "png", ".gif": "gif", ".rrd": "rrd"}
    if out.suffix.lower() not in kinds:
        raise ConfigError(f"--out {out}: name a .png, .gif or .rrd file")
    if out.suffix.lower() == ".rrd":
        from mcstn.viz.rerun import import_rerun

        import_rerun()
    tracks = read_tracks(args.boxes)
    labels = read_tracks(args.labels) if args.labels else None
    scans = open_scans(args.scans, args.topic)
    last = max(f for t in tracks for f in t.frames)
    if last >= len(scans):
        raise ConfigError(
            f"{args.boxes} reaches frame {last}; {args.scans} holds {len(scans)} scans "
            "(the scans given to mcstn track?)"
        )
    kind = kinds[out.suffix.lower()]
    if args.zoom is not None and not args.zoom > 0:
        raise ConfigError(f"--zoom {args.zoom:g}: give the view's half-width in metres (> 0)")
    if args.follow is not None:
        track_views.find_track(tracks, None if args.follow == "track" else args.follow)
    view = {"zoom": args.zoom, "follow": args.follow}
    if kind == "png":
        written = track_views.write_track_png(out, scans, tracks, labels, args.frame, **view)
    elif kind == "gif":
        written = track_views.write_track_gif(
            out, scans, tracks, labels, args.fps, args.max_frames, **view
        )
    else:
        written = track_views.write_track_recording(out, scans, tracks, labels)
    print(f"wrote {written} ({len(tracks)} track{'s' * (len(tracks) != 1)})")
    return 0


def eval_config(args: argparse.Namespace, eval_dir: Path):
    """``--config`` (+ ``--set``), or the evaluation folder's own ``config.yaml``."""
    from mcstn.config import load_experiment

    config = args.config or eval_dir / "config.yaml"
    if not Path(config).is_file():
        raise ConfigError(f"{eval_dir}: no config.yaml; give --config")
    return load_experiment(config, args.overrides)


def run_tracklet(args: argparse.Namespace) -> int:
    from mcstn.data.registry import build_dataset
    from mcstn.viz.animation import render_tracklet_gif

    cfg = eval_config(args, Path(args.eval_dir))
    result = _load_result(Path(args.eval_dir))
    split = args.split or result.meta.get("split") or "test"
    if args.tracklet is None:
        chosen = max(result.tracklets, key=len)
    else:
        matches = [t for t in result.tracklets if t.tracklet_id == args.tracklet]
        if not matches:
            raise ConfigError(f"tracklet {args.tracklet!r} is not in {args.eval_dir}")
        chosen = matches[0]
    dataset = build_dataset(cfg.data, split, chosen.category)
    tracklet = next((t for t in dataset.tracklets if t.id == chosen.tracklet_id), None)
    if tracklet is None:
        raise ConfigError(f"tracklet {chosen.tracklet_id} is not in the {split} split")
    out = Path(args.out)
    gif = render_tracklet_gif(
        dataset,
        tracklet,
        chosen.pred_boxes,
        out / f"{tracklet.id}.gif",
        args.max_frames,
        png_dir=out / tracklet.id,
    )
    print(f"wrote {gif} and PNG frames in {out / tracklet.id}")
    return 0


def run_curves(args: argparse.Namespace) -> int:
    from mcstn.viz.curves import plot_curves

    results = {}
    for item in args.eval_dirs:
        name, sep, folder = item.partition("=")
        folder = folder if sep else item
        results[name if sep else Path(folder).name] = _load_result(Path(folder))
    out = plot_curves(results, args.out, category=args.category)
    print(f"wrote {out}")
    return 0


def run_rerun(args: argparse.Namespace) -> int:
    from mcstn.viz.rerun import import_rerun, write_evaluation_recording

    import_rerun()
    results = {}
    for k, item in enumerate(args.eval_dirs):
        name, sep, folder = item.partition("=")
        folder = folder if sep else item
        results[name if sep else ("MCSTN" if k == 0 else Path(folder).name)] = _load_result(
            Path(folder)
        )
    first = Path(args.eval_dirs[0].partition("=")[2] or args.eval_dirs[0])
    cfg = eval_config(args, first)
    primary = next(iter(results.values()))
    split = args.split or primary.meta.get("split") or "test"
    write_evaluation_recording(args.out, results, cfg, split, args.tracklet, args.max_scan_points)
    return 0
