"""The held-out (or the training) objects of a mined tree as a tree of their own, for
``mcstn eval`` (design §4.5): the same split by object that ``real_pairs`` makes in training.

``label_02/`` keeps only the chosen objects' rows; ``velodyne/``, ``calib/`` and ``poses/`` are
links to the mined tree's. ``--move M`` moves every box of each object by one draw of
U(-M, M) m along its own length and width (one draw per object, from ``--move-seed``): the
same cars labelled with another convention, which a tracker that follows its first box keeps
and one that learnt the miner's convention loses (design §4.7); ``--move-z M`` likewise moves
them up or down by one draw of U(-M, M) m (a convention's box height on the points).
``--min-observed-length L`` keeps only the objects whose points spanned at least L m along
their length before mining completed the box (their ends seen, so their centre is not a
guess; design §4.5). Run:

    python scripts/held_out_tree.py data/mined_kitti00 data/mined_kitti00_val \
        [--val-objects 0.3] [--seed 0] [--category Car] [--side held_out|train] \
        [--move 0.3] [--move-z 0.2] [--move-seed 0] [--min-observed-length 3.3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from mcstn.data.calibration import KittiCalibration
from mcstn.data.kitti import KittiTracking
from mcstn.data.labels import KittiLabel, label_from_box, read_labels, write_labels
from mcstn.data.mined import observed_lengths, split_by_object, track_objects
from mcstn.samples.pairs import shift_boxes


def moved_labels(
    rows: list[KittiLabel],
    calib: KittiCalibration,
    objects: dict[int, int],
    move: float,
    seed: int,
    move_z: float = 0.0,
) -> list[KittiLabel]:
    """``rows`` with every box of an object moved by that object's one draw (:func:`shift_boxes`
    of U(-move, move) m along the box's length and width and U(-move_z, move_z) m up or down;
    the generator of (seed, object))."""
    out = []
    for lb in rows:
        rng = np.random.default_rng([seed, objects[lb.track_id]])
        box = shift_boxes(lb.to_box(calib)[None], rng, move, move_z)[0]
        out.append(
            label_from_box(
                box,
                calib,
                lb.frame,
                lb.track_id,
                lb.type,
                truncated=lb.truncated,
                occluded=lb.occluded,
                score=lb.score,
            )
        )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tree", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--val-objects", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--category", default="Car")
    parser.add_argument("--side", choices=("held_out", "train"), default="held_out")
    parser.add_argument("--move", type=float, default=0.0, help="m, see above (0: unmoved)")
    parser.add_argument("--move-z", type=float, default=0.0, help="m, see above (0: unmoved)")
    parser.add_argument("--move-seed", type=int, default=0)
    parser.add_argument("--min-observed-length", type=float, default=0.0, help="m (0: all)")
    args = parser.parse_args(argv)
    data = KittiTracking(args.tree, split="all", category=args.category)
    tracklets = [t for t in data.tracklets if len(t.frames) >= 2]
    mapping = track_objects(args.tree)
    train, val = split_by_object(tracklets, mapping, args.val_objects, args.seed)
    chosen = val if args.side == "held_out" else train
    if args.min_observed_length > 0:
        seen = observed_lengths(args.tree)
        chosen = [t for t in chosen if seen[mapping[int(t.track_id)]] >= args.min_observed_length]
    keep = {(int(t.scene), int(t.track_id)) for t in chosen}
    args.out.mkdir(parents=True, exist_ok=True)
    for name in ("velodyne", "calib", "poses"):
        link = args.out / name
        if not link.exists():
            os.symlink((args.tree / name).resolve(), link)
    for path in sorted((args.tree / "label_02").glob("*.txt")):
        scene = int(path.stem)
        rows = [lb for lb in read_labels(path) if (scene, lb.track_id) in keep]
        if args.move > 0 or args.move_z > 0:
            calib = KittiCalibration.read(args.tree / "calib" / path.name)
            rows = moved_labels(rows, calib, mapping, args.move, args.move_seed, args.move_z)
        write_labels(args.out / "label_02" / path.name, rows)
    summary = {"from": str(args.tree), "side": args.side, "seed": args.seed,
               "move_m": args.move, "move_z_m": args.move_z, "move_seed": args.move_seed,
               "min_observed_length": args.min_observed_length,
               "track_objects": {str(t): mapping[t] for _, t in sorted(keep)}}  # fmt: skip
    (args.out / "mined.json").write_text(json.dumps(summary, indent=1) + "\n")
    frames = sum(len(t.frames) for t in chosen)
    objects = len({mapping[t] for _, t in keep})
    print(
        f"{args.out}: {len(chosen)} {args.category} tracklets, {frames} frames, {objects} objects"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
