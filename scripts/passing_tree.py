"""A held-out mined tree with traffic driven past its parked cars (design §4.8): for each
held-out tracklet long enough, a real car of the training side (its densest view) drives by it
in the lane on the sensor's side, 0.4-1.2 m clear, at 5-9 m/s, level with it at a drawn frame
and at least 8 m away at the tracklet's first frame; the points each passer hides are taken
out. The labels are the held-out tree's rows of the passed tracklets (the passers are unlabelled
traffic); ``velodyne/``
holds the new scans (``.bin``), ``calib/`` and ``poses/`` are links; ``--copies`` scenes,
each scene 0 again with its own passers (more passes to measure). Run:

    python scripts/passing_tree.py data/mined_kitti00_val data/mined_kitti00_val_passed \
        --source data/mined_kitti00 [--seed 0] [--copies 6] [--shapes 3]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.data.labels import read_labels, write_labels
from mcstn.data.mined import split_by_object, track_objects
from mcstn.data.poses import read_poses
from mcstn.data.scans import list_scans, read_scan, write_bin
from mcstn.geometry.occlusion import solid_points_in, with_shapes
from mcstn.mining.mine import box_in_scan
from mcstn.mining.passing import passing_path
from mcstn.progress import Progress
from mcstn.samples.distractors import densest_views


def world_box(box: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """A box (7,) of a scan's frame in scan 0's frame (``pose``: that scan into scan 0's)."""
    return box_in_scan(box, np.linalg.inv(pose))


def free_of_points(scans: dict[int, np.ndarray], poses: np.ndarray, most: int = 50):
    """A test of a passer's path {frame: world box}: no scan it meets (every third) holds more
    than ``most`` points inside its box above 0.3 m (a wall, a hedge, a car not mined; a pole
    or a sign holds fewer)."""

    def free(path: dict[int, np.ndarray]) -> bool:
        return all(
            solid_points_in(scans[frame], box_in_scan(path[frame], poses[frame])) <= most
            for frame in list(path)[::3]
        )

    return free


def draw_passers(held, shapes, poses, others, free, rng) -> tuple[dict[int, list], list[str]]:
    """{frame: [(world box, shape)]} of one copy's passers, and the tracklets passed."""
    by_frame: dict[int, list] = {}
    passed = []
    for t in held.tracklets:
        frames = np.asarray(t.frames)
        shape = shapes[int(rng.integers(len(shapes)))]
        path = passing_path(
            world_box(t.boxes[0], poses[frames[0]]), poses[frames, :2, 3], frames, shape,
            others, rng, free=free,
        )  # fmt: skip
        if path is None:
            continue
        passed.append(t.id)
        for frame, box in path.items():
            by_frame.setdefault(frame, []).append((box, shape))
    return by_frame, passed


def write_copy(out: Path, tree: Path, scene: int, scans, poses, by_frame, passed) -> None:
    """Scene ``scene`` of ``out``: the scans with the passers drawn in, the labels of the
    ``passed`` track ids of ``tree``'s scene 0 and links to its calibration and poses."""
    bar = Progress(len(scans), f"scene {scene:04d}", unit="scans")
    for frame, scan in scans.items():
        here = [(box_in_scan(b, poses[frame]), s) for b, s in by_frame.get(frame, [])]
        points = with_shapes(scan, here) if here else scan
        write_bin(out / "velodyne" / f"{scene:04d}" / f"{frame:06d}.bin", points)
        bar.update()
    bar.close()
    for name in ("calib", "poses", "label_02"):
        (out / name).mkdir(parents=True, exist_ok=True)
        target = out / name / f"{scene:04d}.txt"
        if name == "label_02":  # the passed tracklets only
            rows = [lb for lb in read_labels(tree / name / "0000.txt") if lb.track_id in passed]
            write_labels(target, rows)
        elif not target.exists():
            os.symlink((tree / name / "0000.txt").resolve(), target)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tree", type=Path, help="the held-out tree (scripts/held_out_tree.py)")
    parser.add_argument("out", type=Path)
    parser.add_argument("--source", type=Path, required=True, help="the whole mined tree")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--copies", type=int, default=6, help="scenes, each with its passers")
    parser.add_argument("--shapes", type=int, default=3, help="densest training cars used")
    parser.add_argument("--val-objects", type=float, default=0.3)
    parser.add_argument("--split-seed", type=int, default=0)
    args = parser.parse_args(argv)
    held = KittiTracking(args.tree, split=[0], category="Car")
    source = KittiTracking(args.source, split="all", category="all")
    mapping = track_objects(args.source)
    cars = [t for t in source.tracklets if t.category == "Car" and len(t) >= 2]
    train, _ = split_by_object(cars, mapping, args.val_objects, args.split_seed)
    shapes = densest_views(source, train, args.shapes)
    poses = read_poses(args.source / "poses" / "0000.txt")
    others = np.array([world_box(t.boxes[0], poses[t.frames[0]]) for t in source.tracklets])
    scans = {int(p.stem): read_scan(p) for p in list_scans(args.source / "velodyne" / "0000")}
    free = free_of_points(scans, poses)
    summary = json.loads((args.tree / "mined.json").read_text())
    summary |= {"passed_from": str(args.tree), "passing_seed": args.seed, "copies": {}}
    for scene in range(args.copies):
        rng = np.random.default_rng([args.seed, scene])
        by_frame, passed = draw_passers(held, shapes, poses, others, free, rng)
        ids = {int(t.split("-")[1]) for t in passed}
        write_copy(args.out, args.tree, scene, scans, poses, by_frame, ids)
        summary["copies"][f"{scene:04d}"] = {
            "passed": passed,
            "passer_frames": sum(len(v) for v in by_frame.values()),
        }
        print(f"scene {scene:04d}: {len(passed)} of {len(held.tracklets)} tracklets passed")
    (args.out / "mined.json").write_text(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
