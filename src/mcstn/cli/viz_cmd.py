"""``mcstn viz``: BEV frames / GIF of an evaluated tracklet, and Success/Precision curves."""

from __future__ import annotations

import argparse
from pathlib import Path

from mcstn.cli.common import add_config_args
from mcstn.errors import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser("viz", help="render tracklets and Success/Precision curves")
    sub = p.add_subparsers(dest="viz_command", metavar="WHAT", required=True)

    t = sub.add_parser("tracklet", help="BEV PNG frames + GIF of one tracklet of an evaluation")
    add_config_args(t, required=True)
    t.add_argument("--eval-dir", required=True, help="output folder of mcstn eval")
    t.add_argument("--tracklet", default=None, help="tracklet id (default: the longest)")
    t.add_argument("--split", default="test")
    t.add_argument("--out", required=True, help="output folder")
    t.add_argument("--max-frames", type=int, default=None)
    t.set_defaults(func=run_tracklet)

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


def run_tracklet(args: argparse.Namespace) -> int:
    from mcstn.cli.common import load_experiment_from_args
    from mcstn.data.registry import build_dataset
    from mcstn.viz.animation import render_tracklet_gif

    cfg = load_experiment_from_args(args)
    result = _load_result(Path(args.eval_dir))
    if args.tracklet is None:
        chosen = max(result.tracklets, key=len)
    else:
        matches = [t for t in result.tracklets if t.tracklet_id == args.tracklet]
        if not matches:
            raise ConfigError(f"tracklet {args.tracklet!r} is not in {args.eval_dir}")
        chosen = matches[0]
    dataset = build_dataset(cfg.data, args.split, chosen.category)
    tracklet = next((t for t in dataset.tracklets if t.id == chosen.tracklet_id), None)
    if tracklet is None:
        raise ConfigError(f"tracklet {chosen.tracklet_id} is not in the {args.split} split")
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
    from mcstn.config import load_experiment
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
    config = args.config or first / "config.yaml"
    if not Path(config).is_file():
        raise ConfigError(f"{first}: no config.yaml; give --config")
    cfg = load_experiment(config, args.overrides)
    primary = next(iter(results.values()))
    split = args.split or primary.meta.get("split") or "test"
    write_evaluation_recording(args.out, results, cfg, split, args.tracklet, args.max_scan_points)
    return 0
