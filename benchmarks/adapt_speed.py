"""The wall time of ``mcstn adapt`` with its defaults on 100 real scans (design §4.6).

Runs the whole chain (mine with the poses file, split by object, fine-tune the shipped
``synthetic-car``, validate every epoch on the held-out objects, the before / after table,
write the weights) on the first 100 scans of ``../shared/data/kitti_odometry_00`` and
prints the seconds of each part, the CPU and the table. The target: at most 10 minutes on
2 CPU cores. Nothing here is a test; the time depends on the machine, which it names.

Run: ``python benchmarks/adapt_speed.py [--scans N] [--threads T] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import machine_info, prepare_process  # noqa: E402

from mcstn.cli.adapt_cmd import format_table  # noqa: E402
from mcstn.experiments.adapt import adapt  # noqa: E402
from mcstn.progress import StageBars  # noqa: E402

ODOMETRY = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "kitti_odometry_00"


def first_scans(folder: Path, poses: Path, count: int, work: Path) -> tuple[Path, Path]:
    """A folder of links to the first ``count`` scans and their poses file."""
    scans = work / "scans"
    scans.mkdir(parents=True, exist_ok=True)
    for path in sorted(folder.iterdir())[:count]:
        link = scans / path.name
        if not link.exists():
            os.symlink(path.resolve(), link)
    lines = poses.read_text().splitlines()[:count]
    out = work / "poses.txt"
    out.write_text("\n".join(lines) + "\n")
    return scans, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=ODOMETRY)
    parser.add_argument("--scans", type=int, default=100)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", type=Path, default=None, help="keep the run here")
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)
    if not (args.root / "poses.txt").is_file():
        print(f"{args.root}: no KITTI odometry sequence (../shared absent); nothing to time")
        return 0
    work = args.out or Path(tempfile.mkdtemp(prefix="adapt_speed_"))
    scans, poses = first_scans(args.root / "scans", args.root / "poses.txt", args.scans, work)
    bars = StageBars("adapt")
    start = time.monotonic()
    result = adapt(
        scans, work / "adapted.pt", poses=poses, device=str(device), progress=bars,
        log=lambda msg: None,
    )  # fmt: skip
    bars.close()
    wall = time.monotonic() - start
    report = {
        "machine": machine_info(device),
        "scans": args.scans,
        "wall_s": round(wall, 1),
        "parts_s": {k: round(v, 1) for k, v in result.seconds.items()},
        "best_epoch": result.best_epoch,
        "held_out": result.rows,
        "objects": result.objects,
    }
    print(format_table(result))
    print(json.dumps(report, indent=1))
    (work / "adapt_speed.json").write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
