"""``mcstn reproduce``: train the four KITTI class models with the paper's recipe, evaluate them
on the test split and write the paper-layout table beside the paper's numbers."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from mcstn.cli.common import add_device_arg, add_overrides_arg
from mcstn.config.shipped import SHIPPED_CONFIG_DIR
from mcstn.errors import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's KITTI table (train, evaluate, table)",
        description="Train each class with its paper config (re-running continues), "
        "evaluate on the test split (scenes 19-20) with N sampling seeds and write "
        "table.md / table.tex next to the paper's numbers. Works on real KITTI and on a "
        "tree replayed by `mcstn synth --trajectories ... --sequences ...`.",
    )
    p.add_argument("--root", required=True, help="KITTI tracking training/ folder")
    p.add_argument("--out", required=True, help="output folder (runs, evaluations, tables)")
    p.add_argument("--classes", default="Car,Pedestrian,Van,Cyclist", help="comma-separated")
    p.add_argument(
        "--parity",
        choices=("clean", "release"),
        default="clean",
        help="clean: this project's choices (default); release: every known difference from "
        "the official release goes the release's way",
    )
    add_device_arg(p)
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="sampling seeds at test time")
    p.add_argument(
        "--checkpoint",
        action="append",
        default=[],
        metavar="CLASS=CKPT",
        help="evaluate these models instead of training (repeat per class, e.g. "
        "Car=synthetic-car Van=synthetic-car)",
    )
    p.add_argument(
        "--baselines",
        default="",
        help="also evaluate non-learned trackers: comma-separated kalman, previous_box",
    )
    p.add_argument(
        "--config-dir",
        default=str(SHIPPED_CONFIG_DIR),
        help="folder of kitti_<class>.yaml (default: the shipped configs)",
    )
    add_overrides_arg(p, help="override a config value of every class (repeatable)")
    p.add_argument("--max-tracklets", type=int, default=None, help="test tracklets per class")
    p.add_argument("--dry-run", action="store_true", help="print the runs and a time estimate")
    p.set_defaults(func=run)


def _plan(args: argparse.Namespace):
    from mcstn.cli.common import parse_checkpoints
    from mcstn.experiments.reproduce import plan_runs

    checkpoints = parse_checkpoints(args.checkpoint) if args.checkpoint else None
    if checkpoints and None in checkpoints:
        raise ConfigError("--checkpoint needs CLASS=CKPT (one per class)")
    return plan_runs(
        args.root,
        args.out,
        args.classes,
        args.parity,
        args.overrides,
        args.config_dir,
        checkpoints,
    )


def dry_run(args: argparse.Namespace, runs) -> int:
    """Print every run, its settings and an estimate from a measured step time."""
    from mcstn.data.kitti import KittiTracking
    from mcstn.experiments.reproduce import parity_overrides
    from mcstn.training.timing import measure_step_seconds

    print(f"parity {args.parity}: {', '.join(parity_overrides(args.parity)) or 'no overrides'}")
    total_steps = 0
    for run in runs:
        cfg = run.config
        if run.checkpoint is not None:
            print(f"{run.category}: evaluate {run.checkpoint} (no training) -> {run.out_dir}")
            continue
        train = KittiTracking(cfg.data.root, cfg.data.train_split, run.category)
        first = 0 if cfg.samples.first_frame_samples else 1
        samples = cfg.samples.candidates_per_frame * sum(len(t) - first for t in train.tracklets)
        steps = math.ceil(samples / cfg.train.batch_size)
        if cfg.train.max_steps_per_epoch is not None:
            steps = min(steps, cfg.train.max_steps_per_epoch)
        total_steps += steps * cfg.train.epochs
        print(
            f"{run.category}: {len(train.tracklets)} training tracklets, {samples} samples, "
            f"{steps} steps x {cfg.train.epochs} epochs -> {run.train_dir}"
        )
        path = Path(args.config_dir) / f"kitti_{run.category.lower()}.yaml"
        print(f"  config: {path if path.is_file() else 'the schema defaults'}")
        print(f"  with: {' '.join(run.overrides)}")
    if total_steps:
        seconds = measure_step_seconds(runs[0].config, args.device)
        print(
            f"measured training step ({args.device}, batch {runs[0].config.train.batch_size}): "
            f"{seconds:.3f} s -> about {total_steps * seconds / 3600:.1f} h for "
            f"{total_steps} steps (data loading, validation and evaluation not included)"
        )
    return 0


def run(args: argparse.Namespace) -> int:
    from mcstn.evaluation.seeds import seed_list
    from mcstn.evaluation.tables.reproduce import pooled_statistics, write_tables
    from mcstn.experiments.reproduce import (
        evaluate_baselines,
        evaluate_run,
        parity_overrides,
        train_run,
    )

    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    runs = _plan(args)
    if args.dry_run:
        return dry_run(args, runs)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    seeds = seed_list(runs[0].config.tracker.seed, args.seeds)
    per_class = {}
    for one in runs:
        status = train_run(one, args.device, log)
        log(f"{one.category}: training {status}")
        per_class[one.category] = evaluate_run(one, seeds, args.device, args.max_tracklets, log)
    stats = pooled_statistics(per_class, seeds)
    names = [b.strip() for b in args.baselines.split(",") if b.strip()]
    baselines = evaluate_baselines(runs, names, args.max_tracklets, args.out) if names else {}
    models = {r.category: r.checkpoint for r in runs if r.checkpoint}
    label = f"MCSTN (this run, {args.parity})" if not models else "MCSTN (given models)"
    switches = ", ".join(parity_overrides(args.parity)) or "this project's choices"
    notes = [f"data: {args.root}", f"parity {args.parity}: {switches}"]
    if models:
        notes.append("models: " + ", ".join(f"{c} = {m}" for c, m in models.items()))
    if args.max_tracklets is not None:
        notes.append(f"at most {args.max_tracklets} test tracklets per class")
    paths = write_tables(args.out, stats, label, notes, baselines)
    print(paths["md"].read_text())
    print(f"wrote {paths['md']}, {paths['tex']}, {paths['json']}")
    return 0
