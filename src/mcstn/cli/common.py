"""Arguments shared by several sub-commands."""

from __future__ import annotations

import argparse
import os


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
    """``--device`` and, with it, ``--threads`` (:func:`add_threads_arg`): every command that
    runs the network takes both."""
    parser.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, ...")
    add_threads_arg(parser)


# environment variables that size the thread pools of OpenMP and MKL: set by --threads for the
# processes a command starts (workers), read at start-up by torch in this one
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS")


def set_threads(threads: int) -> int:
    """``torch.set_num_threads(threads)`` (the intra-op pool of this process) and the OpenMP /
    MKL variables of the processes it starts; returns the threads now in effect."""
    import torch

    torch.set_num_threads(int(threads))
    for name in THREAD_VARIABLES:
        os.environ[name] = str(int(threads))
    return torch.get_num_threads()


def free_cores() -> int:
    """The cores other processes leave free: the cores this process may run on less the
    1-minute load average (rounded), at least 1; 1 where the load is unknown (Windows). On an
    idle 2-core machine 2, beside one busy process 1 (the faster thread count of each:
    scripts/track_threads.py, docs/own-data.md)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return 1
    return max(1, min(cores, cores - round(load)))


def default_threads(threads: int | None, default: int | None) -> int:
    """The threads of a run: ``threads`` (``--threads``) when given; else what
    ``OMP_NUM_THREADS`` asked for when it is set (torch read it at start-up); else ``default``
    (None: torch's own, one per core). Returns the threads in effect."""
    import torch

    if threads is not None:
        return set_threads(threads)
    if default is not None and not os.environ.get("OMP_NUM_THREADS", "").strip():
        torch.set_num_threads(int(default))
    return torch.get_num_threads()


def _threads(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: at least 1 thread")
    return value


class _SetThreads(argparse.Action):
    """``--threads N`` takes effect as it is parsed (before the command runs)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        set_threads(values)


def add_threads_arg(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """``--threads N`` -> ``args.threads`` (None when not given): torch's intra-op threads, set
    when parsed (:func:`set_threads`; also ``OMP_NUM_THREADS`` / ``MKL_NUM_THREADS`` for the
    processes the command starts). Without it torch keeps its default (one thread per core,
    or ``OMP_NUM_THREADS``). A parser that has ``--threads`` already is left as it is."""
    if "--threads" in parser._option_string_actions:
        return
    parser.add_argument(
        "--threads",
        type=_threads,
        action=_SetThreads,
        default=None,
        metavar="N",
        help=help
        or "torch intra-op threads (default: one per core, or OMP_NUM_THREADS); on a machine "
        "that other processes keep busy, 1 is often much faster",
    )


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
