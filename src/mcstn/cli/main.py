"""The ``mcstn`` command line. Each sub-command lives in its own module ``mcstn.cli.<name>_cmd``
with a ``register(subparsers)`` function that adds its parser and sets ``func``; heavy imports
happen inside the commands, so ``mcstn --help`` stays fast."""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from mcstn.errors import MCSTNError
from mcstn.runtime import retain_freed_memory

COMMANDS = (
    "data",
    "synth",
    "mine",
    "model",
    "train",
    "adapt",
    "eval",
    "diagnose",
    "track",
    "viz",
    "demo",
    "export",
    "ablate",
    "report",
    "reproduce",
)


# a comma-separated list of numbers that starts with a minus ("-0.77,-30.9,..."), which argparse
# would take for an option; it is glued to the option before it ("--box=-0.77,...")
_NEGATIVE_LIST = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,\s*[-+]?[\d.eE+-]+)+$")


def glue_negative_lists(argv: list[str]) -> list[str]:
    """``["--box", "-1,2,..."]`` -> ``["--box=-1,2,..."]``; everything else unchanged."""
    out: list[str] = []
    for token in argv:
        previous = out[-1] if out else ""
        if _NEGATIVE_LIST.match(token) and re.match(r"^--[A-Za-z][\w-]*$", previous):
            out[-1] = f"{previous}={token}"
        else:
            out.append(token)
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mcstn", description="MCSTN 3D single-object tracking in LiDAR point clouds"
    )
    parser.add_argument("--version", action="version", version=_version())
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"mcstn.cli.{name}_cmd").register(subparsers)
    return parser


def _version() -> str:
    from mcstn import __version__

    return f"mcstn {__version__}"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(glue_negative_lists(sys.argv[1:] if argv is None else list(argv)))
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    retain_freed_memory()  # faster tensor reuse between frames (mcstn.runtime)
    try:
        return int(args.func(args) or 0)
    except MCSTNError as exc:
        print(f"mcstn {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"mcstn {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
