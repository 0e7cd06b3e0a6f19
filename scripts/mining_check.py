"""Measure static-object mining (docs/mining.md) on a simulated parked-rows world, where
the true boxes are known, and optionally on a real posed sequence (count only).

    python scripts/mining_check.py --out /tmp/mining_check [--frames 100] [--seed 0]
        [--kitti ../shared/data/kitti_odometry_00]

Simulator: ``mcstn synth``'s generator with ``--parking rows`` (moving ego, default sensor),
its ``poses/0000.txt``, then ``mcstn mine``; the true parked cars and vans (kind "parked")
that hold >= 50 points in >= 10 scans are the ones recall counts; a mined box within 1 m of
any vehicle that stays still through the sequence (parked, or waiting in the road the whole
time) is a true positive. Centre and yaw errors are over the matched counted cars. Prints
one JSON object per sequence.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mcstn.data.poses import read_poses
from mcstn.data.scans import list_scans, read_scan
from mcstn.geometry.boxes import boxes_to_box_frame
from mcstn.mining.mine import MiningSettings
from mcstn.mining.pipeline import mine_folder
from mcstn.mining.score import match_objects, visible_counts
from mcstn.simulator import LidarSensor, WorldSettings, generate_scene, generate_world

CLASSES = ("Car", "Pedestrian", "Van", "Cyclist")


def still_boxes(scene, still: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """(N, 7) boxes in scan 0's sensor frame of the scene's cars and vans that stay within
    ``still`` m through every frame, and (N,) whether each is parked (the others wait in the
    road the whole sequence, e.g. at a red light: still, so a mined box there is right)."""
    rot, c = scene.world_to_sensor(0)
    out, parked = [], []
    for agent in scene.agents:
        present = np.isfinite(agent.boxes[:, 0])
        if agent.cls not in ("Car", "Van") or not present.all():
            continue
        xy = agent.boxes[:, :2]
        if float(np.hypot(*(xy.max(0) - xy.min(0)))) > still:
            continue
        box = agent.boxes[0].copy()
        box[:3] = rot @ box[:3] + c
        box[6] = box[6] - scene.ego[0, 3]
        out.append(box)
        parked.append(agent.kind == "parked")
    return np.array(out).reshape(-1, 7), np.array(parked, dtype=bool)


def along_length_by_seen(mined, truth, seen, pairs, split: float = 3.3) -> dict:
    """Mean |centre error| (m) along the true box's length of the matched pairs whose mined
    object's points spanned less than / at least ``split`` m along its length (the box
    completed to the prior length, or its ends seen), with their counts."""
    out = {}
    for name, short in ((f"seen_under_{split}", True), (f"seen_{split}_or_more", False)):
        errors = [
            abs(float(boxes_to_box_frame(mined[i], truth[j])[0]))
            for i, j in pairs
            if (seen[i] < split) == short
        ]
        out[name] = {
            "objects": len(errors),
            "mean_m": round(float(np.mean(errors)), 3) if errors else None,
        }
    return out


def check_simulator(out: Path, frames: int, seed: int, columns: int, settings) -> dict:
    sensor = LidarSensor(n_azimuth=columns)
    world = WorldSettings(parking="rows")
    start = time.perf_counter()
    generate_world(out / "synth", frames=frames, seed=seed, sensor=sensor, settings=world)
    synth_s = time.perf_counter() - start
    cfg = replace(world, sensor_height=sensor.height)
    scene = generate_scene(np.random.default_rng([seed, 0]), frames, CLASSES, cfg)
    velo = out / "synth" / "velodyne" / "0000"
    poses_path = out / "synth" / "poses" / "0000.txt"
    start = time.perf_counter()
    summary, _, result = mine_folder(velo, out / "mined", poses_path, settings)
    mine_s = time.perf_counter() - start
    truth, parked = still_boxes(scene)
    poses = read_poses(poses_path)
    counts = visible_counts(truth, poses, [lambda p=p: read_scan(p) for p in list_scans(velo)])
    eligible = parked & ((counts >= 50).sum(1) >= 10)
    mined = np.array([o.box for o in result.objects]).reshape(-1, 7)
    score = match_objects(mined, truth, eligible, sensor_path=poses[:, :3, 3])
    seen = np.array([o.fit.observed[0] for o in result.objects])
    pairs = [(i, j) for i, j in score.pop("pairs") if eligible[j]]
    score["along_length_by_seen"] = along_length_by_seen(mined, truth, seen, pairs)
    return {
        "sequence": f"simulator parked rows, seed {seed}, {frames} frames, {columns} columns",
        "parked_vehicles": int(parked.sum()),
        "still_in_road": int((~parked).sum()),
        **score,
        "synth_seconds": round(synth_s, 1),
        "mine_seconds": round(mine_s, 1),
    }


def check_real(root: Path, out: Path, settings) -> dict:
    start = time.perf_counter()
    summary, _, result = mine_folder(
        root / "scans", out / "kitti", root / "poses.txt", settings, scan_files="link"
    )
    return {
        "sequence": str(root),
        "objects": len(result.objects),
        "classes": {c: sum(o.cls == c for o in result.objects) for c in ("Car", "Van")},
        "tracklets": summary["tracklets"],
        "label_rows": summary["label_rows"],
        "alignment": summary["alignment"],
        "mine_seconds": round(time.perf_counter() - start, 1),
        "figure": summary["figure"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, nargs="+")
    parser.add_argument("--columns", type=int, default=2000, help="LiDAR columns per turn")
    parser.add_argument("--kitti", type=Path, default=None, help="kitti_odometry_00 folder")
    parser.add_argument("--skip-sim", action="store_true")
    args = parser.parse_args()
    settings = MiningSettings()
    print(json.dumps({"machine": platform.processor() or platform.machine()}))
    seeds = args.seed if isinstance(args.seed, list) else [args.seed]
    for seed in [] if args.skip_sim else seeds:
        out = args.out / f"sim_{seed}"
        print(json.dumps(check_simulator(out, args.frames, seed, args.columns, settings)))
    if args.kitti is not None:
        print(json.dumps(check_real(args.kitti, args.out, settings)))


if __name__ == "__main__":
    main()
