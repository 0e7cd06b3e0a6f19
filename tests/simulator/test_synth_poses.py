"""``mcstn synth`` writes the ego's poses (poses/SSSS.txt, scan i's sensor frame into scan
0's): they carry a parked car's true labelled boxes onto one place in scan 0's frame."""

from __future__ import annotations

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.data.poses import path_length, read_poses
from mcstn.geometry.boxes import normalize_angle
from mcstn.mining.mine import box_in_scan
from mcstn.simulator import LidarSensor, WorldSettings, generate_world


def test_poses_hold_parked_boxes_still(tmp_path):
    generate_world(
        tmp_path,
        frames=25,
        seed=3,
        sensor=LidarSensor(n_azimuth=200),
        settings=WorldSettings(parking="rows"),
    )
    poses = read_poses(tmp_path / "poses" / "0000.txt", n_scans=25)
    assert path_length(poses) > 10.0  # the ego drives
    ds = KittiTracking(tmp_path, split="all", category="Car,Van")
    still = 0
    for tracklet in ds.tracklets:
        if len(tracklet.frames) < 5:
            continue
        in_0 = np.stack(
            [
                box_in_scan(b, np.linalg.inv(poses[f]))
                for f, b in zip(tracklet.frames, tracklet.boxes)
            ]
        )
        spread = np.ptp(in_0[:, :3], axis=0).max()
        if spread < 0.05:  # parked: the poses keep it at one place, to the millimetre
            still += 1
            assert spread < 1e-3
            assert np.abs(normalize_angle(in_0[:, 6] - in_0[0, 6])).max() < 1e-6
            raw = np.ptp(tracklet.boxes[:, 0])  # in the moving sensor's own frames it moves
            assert raw > 1.0
    assert still >= 2
