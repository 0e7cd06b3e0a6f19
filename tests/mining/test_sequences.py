"""Mining a tiny simulated parked-rows world (known answers) and, when ../shared is present,
the first scans of the real KITTI odometry sequence 00."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mcstn.data.poses import read_poses
from mcstn.data.scans import list_scans, read_scan
from mcstn.mining import MiningSettings, accumulate, match_objects, mine
from mcstn.mining.score import visible_counts
from mcstn.simulator import LidarSensor, WorldSettings, generate_scene, generate_world

ODOMETRY = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "kitti_odometry_00"
CLASSES = ("Car", "Pedestrian", "Van", "Cyclist")
FRAMES = 25


def test_tiny_simulated_world(tmp_path):
    sensor, world = LidarSensor(n_azimuth=600), WorldSettings(parking="rows")
    generate_world(tmp_path, frames=FRAMES, seed=0, sensor=sensor, settings=world)
    scene = generate_scene(
        np.random.default_rng([0, 0]), FRAMES, CLASSES, replace(world, sensor_height=sensor.height)
    )
    rot, c = scene.world_to_sensor(0)
    truth = np.array([a.boxes[0] for a in scene.agents if a.kind == "parked"])
    truth[:, :3] = truth[:, :3] @ rot.T + c
    truth[:, 6] -= scene.ego[0, 3]
    poses = read_poses(tmp_path / "poses" / "0000.txt")
    scans = [read_scan(p) for p in list_scans(tmp_path / "velodyne" / "0000")]
    result = mine(accumulate(scans, poses), MiningSettings(min_scans=10))
    eligible = (visible_counts(truth, poses, scans) >= 50).sum(1) >= 10
    score = match_objects(np.array([o.box for o in result.objects]), truth, eligible)
    assert eligible.sum() >= 3
    # measured (25 frames): precision 1.0, recall 0.92, centre error 0.10 m, yaw 0.35 degrees
    assert score["precision"] >= 0.9 and score["recall"] >= 0.8, score
    assert score["centre_error_mean"] < 0.15 and score["yaw_error_mean"] < 2.0, score


@pytest.mark.skipif(
    not (ODOMETRY / "poses.txt").is_file(), reason="../shared/data/kitti_odometry_00 absent"
)
def test_first_scans_of_kitti_odometry_00():
    paths = list_scans(ODOMETRY / "scans")[:20]
    poses = read_poses(ODOMETRY / "poses.txt")[:20]
    acc = accumulate([lambda p=p: read_scan(p) for p in paths], poses)
    result = mine(acc, MiningSettings(min_scans=10, min_objects=5))
    assert result.alignment > 0.9
    assert len(result.objects) >= 5
    sizes = np.array([o.box[3:6] for o in result.objects])
    assert np.all((sizes[:, 1] > 3.0) & (sizes[:, 1] < 6.5) & (sizes[:, 2] > 1.1))
