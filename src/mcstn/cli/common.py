"""Arguments shared by several sub-commands."""

from __future__ import annotations

import argparse


def add_config_args(parser: argparse.ArgumentParser, required: bool = False) -> None:
    parser.add_argument("--config", required=required, help="YAML file in configs/")
    add_overrides_arg(parser)


def add_overrides_arg(
    parser: argparse.ArgumentParser,
    help: str = "override one config value, e.g. --set train.lr=5e-4 (repeatable)",
) -> None:
    """``--set KEY=VALUE`` (repeatable) -> ``args.overrides``."""
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=help
    )


def add_device_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, ...")


def load_experiment_from_args(args: argparse.Namespace):
    from mcstn.config import load_experiment

    return load_experiment(args.config, args.overrides)
