"""``mcstn adapt``: fit a tracker to your own sensor from an unlabelled, posed recording
(design §4.6, docs/own-data.md)."""

from __future__ import annotations

import argparse
import sys

from mcstn.cli.common import add_device_arg
from mcstn.cli.mine_cmd import add_scans_and_poses


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "adapt",
        help="fine-tune a tracker on the parked cars of your own unlabelled recording",
        description="Mine the still cars of a posed scan sequence (mcstn mine), hold out 30 % "
        "of them, fine-tune the checkpoint on pairs cut from the rest (mixed with pairs of a "
        "small generated world), validate on the "
        "held-out cars (the starting weights too) and write the best as a weights file with "
        "the checkpoint's test-time settings. The starting checkpoint is never written to.",
    )
    add_scans_and_poses(p)
    p.add_argument(
        "--checkpoint",
        default="synthetic-car",
        help="weights to start from: a .pt file or a shipped model (default synthetic-car)",
    )
    p.add_argument("--out", required=True, help="the adapted weights file to write (my_car.pt)")
    p.add_argument(
        "--work-dir", default=None, help="mined tree and training run (default OUT.adapt/)"
    )
    p.add_argument("--epochs", type=int, default=None, help="fine-tuning epochs (default 3)")
    p.add_argument("--steps", type=int, default=None, help="steps an epoch (default 25)")
    p.add_argument("--batch-size", type=int, default=None, help="samples a step (default 32)")
    p.add_argument(
        "--simulated-scenes",
        type=int,
        default=None,
        help="generated scenes whose simulated pairs are mixed in, against forgetting "
        "(default 2; 0: real pairs only)",
    )
    p.add_argument(
        "--simulated-frames", type=int, default=None, help="frames a scene (default 100)"
    )
    p.add_argument(
        "--real-share",
        type=float,
        default=None,
        help="share of real pairs in each epoch (default 0.5, as chosen for the shipped "
        "weights; 1 with --simulated-scenes 0)",
    )
    p.add_argument("--seed", type=int, default=0, help="which objects are held out, and draws")
    add_device_arg(p)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def settings_from_args(args: argparse.Namespace):
    """The :class:`AdaptSettings` of the flags the user typed (the rest the defaults)."""
    from dataclasses import replace

    from mcstn.experiments.adapt import AdaptSettings

    settings = replace(AdaptSettings(), seed=args.seed)
    if args.epochs is not None:
        settings = replace(settings, epochs=args.epochs)
    if args.steps is not None:
        settings = replace(settings, steps_per_epoch=args.steps)
    if args.batch_size is not None:
        settings = replace(settings, batch_size=args.batch_size)
    if args.simulated_scenes is not None:
        settings = replace(settings, simulated_scenes=args.simulated_scenes)
        if args.simulated_scenes == 0:
            settings = replace(settings, fraction=1.0)
    if args.simulated_frames is not None:
        settings = replace(settings, simulated_frames=args.simulated_frames)
    if args.real_share is not None:
        settings = replace(settings, fraction=args.real_share)
    return settings


def format_table(result) -> str:
    """The before / after table on the held-out objects (Markdown)."""
    train_objects, held_objects = result.objects
    lines = [
        f"held out: {held_objects} mined objects, {result.tracklets[1]} tracklets, "
        f"{result.held_out_frames} frames (trained on {train_objects} objects, "
        f"{result.tracklets[0]} tracklets)",
        "",
        "| weights | tracker | Success | Precision |",
        "|---|---|---|---|",
    ]
    for row in result.rows:
        lines.append(
            f"| {row['weights']} | {row['tracker']} | {row['success']:.1f} | "
            f"{row['precision']:.1f} |"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from mcstn.cli.checkpoint_arg import check_checkpoint
    from mcstn.experiments.adapt import adapt
    from mcstn.progress import StageBars

    check_checkpoint(args.checkpoint)
    progress = StageBars("adapt", enabled=not args.quiet)
    result = adapt(
        args.scans,
        args.out,
        args.checkpoint,
        poses=args.poses,
        work_dir=args.work_dir,
        device=args.device,
        threads=args.threads,
        settings=settings_from_args(args),
        progress=progress,
        log=(lambda msg: None) if args.quiet else None,
    )
    progress.close()
    print(format_table(result))
    if result.best_epoch == 0:
        print(
            "fine-tuning did not beat the starting weights on the held-out objects: "
            f"{result.out} holds the starting weights"
        )
    else:
        print(f"best epoch {result.best_epoch} of {len(result.history) - 1}")
    times = ", ".join(f"{k} {v:.0f} s" for k, v in result.seconds.items())
    print(f"wrote {result.out} ({times}); track with: mcstn track --checkpoint {result.out} ...")
    sys.stdout.flush()
    return 0
