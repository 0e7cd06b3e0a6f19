"""``mcstn train``: train MCSTN (single process, or one process per GPU under ``torchrun``)."""

from __future__ import annotations

import argparse

from mcstn.cli.common import add_config_args, add_device_arg, load_experiment_from_args


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train a model (design §4)",
        description=(
            "Train MCSTN. Writes config.yaml, metrics.csv, steps.csv, last.pt and best.pt to "
            "train.out_dir. Multi-GPU / multi-node: torchrun --nproc_per_node N "
            "-m mcstn.cli.main train ..."
        ),
    )
    add_config_args(parser, required=True)
    add_device_arg(parser)
    parser.add_argument(
        "--resume", action="store_true", help="continue exactly from <out_dir>/last.pt"
    )
    parser.add_argument("--out", default=None, help="output folder (overrides train.out_dir)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.out:
        args.overrides = [*args.overrides, f"train.out_dir={args.out}"]
    cfg = load_experiment_from_args(args)
    from mcstn.training.trainer import train

    history = train(cfg, device=args.device, resume=args.resume)
    if history:
        last = history[-1]
        shown = {
            k: last[k] for k in ("epoch", "train_loss", "val_loss", "val_success") if k in last
        }
        print(
            " ".join(
                f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in shown.items()
            )
        )
    return 0
