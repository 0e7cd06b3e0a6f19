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
