"""Test-time settings measured on several validation worlds at once, for choosing defaults
(docs/real-lidar.md): ``mcstn eval`` of every variant on every world, one table of Success /
Precision per world and the mean Success over the worlds (each world counts once; the mined
real objects are one world).

    python scripts/choose_defaults.py --config configs/synthetic_car.yaml \
        --checkpoint synthetic-car --category Car --out eval/choose \
        --world replayed=data/val_replayed:18 --world streets=data/val_streets:200-201 \
        --world rows=data/val_rows:200-201 --world mined=data/mined_kitti00_val:all \
        --variant "defaults=" --variant "no calibration=tracker.calibration.enabled=false"

``--one-world real=mined,moved``: the mean column counts those worlds' mean as one world (the
issue's rule for the mined real cars as mined and as moved).

A variant is ``name=key=value,key=value`` (``--set`` overrides; empty: the config's own). Runs
are kept under ``--out/<variant>/<world>`` and not repeated when their summary.json exists.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mcstn.cli.main import main as mcstn


def parse_pair(text: str) -> tuple[str, str]:
    name, _, value = text.partition("=")
    if not name:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE")
    return name.strip(), value.strip()


def mean_row(summary: dict) -> tuple[float, float]:
    mean = summary["summary"]["categories"]["Mean"]
    return float(mean["success"]), float(mean["precision"])


def run_one(args, variant: str, sets: str, world: str, where: str) -> tuple[float, float]:
    root, _, split = where.partition(":")
    out = args.out / variant.replace(" ", "_") / world
    summary = out / "summary.json"
    if not summary.is_file():
        argv = ["eval", "--config", args.config, "--checkpoint", args.checkpoint,
                "--category", args.category, "--set", f"data.root={root}",
                "--split", split or "all", "--out", str(out),
                "--seeds", str(args.seeds)]  # fmt: skip
        if args.max_tracklets:
            argv += ["--max-tracklets", str(args.max_tracklets)]
        for item in filter(None, (s.strip() for s in sets.split(","))):
            argv += ["--set", item]
        if args.threads:
            argv += ["--threads", str(args.threads)]
        if mcstn(argv) != 0:
            raise SystemExit(f"mcstn eval failed: {' '.join(argv)}")
    return mean_row(json.loads(summary.read_text()))


def world_mean(successes: dict[str, float], groups: dict[str, str]) -> float:
    """Mean Success over the worlds, each group of ``groups`` (name -> "w1,w2") counted as
    one world with its members' mean."""
    values, grouped = [], set()
    for members in groups.values():
        names = [m.strip() for m in members.split(",") if m.strip()]
        unknown = [m for m in names if m not in successes]
        if unknown:
            raise SystemExit(f"--one-world names unknown worlds: {', '.join(unknown)}")
        values.append(sum(successes[m] for m in names) / len(names))
        grouped |= set(names)
    values += [v for name, v in successes.items() if name not in grouped]
    return sum(values) / len(values)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--category", default="Car")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--world", type=parse_pair, action="append", required=True)
    parser.add_argument("--variant", type=parse_pair, action="append", required=True)
    parser.add_argument("--max-tracklets", type=int, default=None)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument(
        "--one-world",
        type=parse_pair,
        action="append",
        default=[],
        help="NAME=W1,W2: these worlds' mean counts as one world in the mean column",
    )
    args = parser.parse_args(argv)
    worlds = dict(args.world)
    header = " | ".join(worlds)
    print(f"| {args.category}, Success / Precision | {header} | mean Success |")
    print("|---" * (len(worlds) + 2) + "|")
    for variant, sets in args.variant:
        cells, successes = [], []
        for world, where in worlds.items():
            s, p = run_one(args, variant, sets, world, where)
            cells.append(f"{s:.1f} / {p:.1f}")
            successes.append(s)
        mean = world_mean(dict(zip(worlds, successes)), dict(args.one_world))
        print(f"| {variant} | {' | '.join(cells)} | {mean:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
