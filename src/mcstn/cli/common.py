"""Arguments shared by several sub-commands."""

from __future__ import annotations

import argparse


def add_config_args(parser: argparse.ArgumentParser, required: bool = False) -> None:
    parser.add_argument(
        "--config",
        required=required,
        metavar="FILE|NAME",
        help="YAML file, or a shipped config by name (kitti_car, synthetic_car, ...: the "
        "files in configs/)",
    )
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


def add_checkpoints_arg(parser: argparse.ArgumentParser, required: bool, note: str = "") -> None:
    """``--checkpoint [CATEGORY=]CKPT`` (repeatable) -> ``args.checkpoint`` (a list, read by
    :func:`parse_checkpoints`): the trained networks of a run over one or more classes."""
    parser.add_argument(
        "--checkpoint",
        action="append",
        required=required,
        default=None if required else [],
        metavar="[CATEGORY=]CKPT",
        help="checkpoint, weights file or shipped model name; repeat as Car=a.pt "
        "Pedestrian=b.pt to use one model per category (a bare CKPT serves every other "
        "category)" + (f"; {note}" if note else ""),
    )


def parse_checkpoints(values: list[str] | None) -> dict[str | None, str]:
    """``["a.pt"]`` -> {None: "a.pt"}; ``["Car=a.pt", ...]`` -> {"Car": "a.pt", ...}."""
    out: dict[str | None, str] = {}
    for value in values or ():
        category, sep, path = value.partition("=")
        key = category if sep else None
        out[key] = path if sep else value
    return out


def checkpoint_for_category(
    checkpoints: dict[str | None, str], category: str, class_mapping: dict[str, str]
) -> str | None:
    """The checkpoint named for ``category`` itself, else for the KITTI class it maps to (a
    nuScenes / Waymo class), else the bare one; None when none is given."""
    model_category = class_mapping.get(category, category)
    return checkpoints.get(category, checkpoints.get(model_category, checkpoints.get(None)))


def load_experiment_from_args(args: argparse.Namespace):
    from mcstn.config import load_experiment

    return load_experiment(args.config, args.overrides)
