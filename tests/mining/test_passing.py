"""Traffic driven past mined parked cars: the passer's path, and a passed tree end to end."""

from __future__ import annotations

import json

import numpy as np

from mcstn.geometry.boxes import boxes_to_box_frame
from mcstn.mining.passing import PassingSettings, passing_path


def test_a_passer_drives_by_in_the_sensors_lane_and_clear_of_the_first_frame(rng, seen_car):
    parked = np.array([20.0, 5.0, -0.8, 1.8, 4.4, 1.5, 0.1])
    frames = np.arange(10, 70)
    sensor_xy = np.column_stack([np.linspace(0, 30, 60), np.zeros(60)])  # driving along y = 0
    others = np.array([parked, [26.0, 5.6, -0.8, 1.8, 4.4, 1.5, 0.1]])  # its neighbour in the row
    settings = PassingSettings()
    shape = seen_car
    for _ in range(10):
        path = passing_path(parked, sensor_xy, frames, shape, others, rng, settings)
        assert path is not None
        boxes = np.array(list(path.values()))
        local = boxes_to_box_frame(boxes, parked)
        assert np.all(local[:, 1] < 0)  # the sensor's side of the parked car
        gap = -local[:, 1] - parked[3] / 2 - shape.size[0] / 2
        assert np.allclose(gap, gap[0]) and settings.gap[0] <= gap[0] <= settings.gap[1]
        step = np.diff(local[:, 0])
        assert np.allclose(np.abs(step), np.abs(step[0]))
        assert settings.speed[0] * 0.1 - 1e-9 <= abs(step[0]) <= settings.speed[1] * 0.1 + 1e-9
        assert np.abs(local[:, 0]).min() <= abs(step[0])  # level with it at some frame
        if frames[0] in path:
            first = path[frames[0]]
            assert np.hypot(*(first[:2] - parked[:2])) >= settings.first_frame_clear_m
        assert np.allclose(boxes[:, 2] - boxes[:, 5] / 2, parked[2] - parked[5] / 2)


def test_no_path_where_the_tracklet_is_too_short_or_the_lane_blocked(rng, seen_car):
    parked = np.array([20.0, 5.0, -0.8, 1.8, 4.4, 1.5, 0.0])
    shape = seen_car
    short = np.arange(3)
    sensor = np.zeros((3, 2))
    assert passing_path(parked, sensor, short, shape, parked[None], rng) is None
    frames = np.arange(60)
    sensor = np.zeros((60, 2))
    blocker = np.array([[20.0, 2.0, -0.8, 1.8, 4.4, 1.5, 0.0]])  # a car in the lane
    assert passing_path(parked, sensor, frames, shape, blocker, rng) is None
    assert (
        passing_path(parked, sensor, frames, shape, parked[None], rng, free=lambda p: False) is None
    )


def _posed_tree(root, n_frames: int = 40):
    """A mined tree of four parked cars (solid boxes of points) and a road, the sensor
    driving 0.5 m a scan along x; scans, poses, calibration, labels and mined.json."""
    from mcstn.data.calibration import KittiCalibration
    from mcstn.data.labels import label_from_box, write_labels
    from mcstn.data.poses import write_poses
    from mcstn.data.scans import write_bin
    from mcstn.geometry.boxes import points_from_box_frame

    rng = np.random.default_rng(3)
    cars = np.array(
        [[20.0, 5.0, -0.95, 1.8, 4.4, 1.5, 0.0], [4.0, -6.0, -0.95, 1.8, 4.2, 1.5, 0.0],
         [32.0, -6.0, -0.95, 1.8, 4.6, 1.5, 0.0], [44.0, 6.5, -0.95, 1.9, 4.4, 1.5, 0.0]]
    )  # fmt: skip
    body = [points_from_box_frame(rng.uniform(-0.5, 0.5, (600, 3)) * c[[4, 3, 5]], c) for c in cars]
    body = [b[b[:, 2] > -1.4] for b in body]
    gx, gy = np.meshgrid(np.arange(-10, 60, 0.5), np.arange(-10, 10, 0.5))
    road = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, -1.7)])
    world = np.vstack([*body, road])
    poses = np.tile(np.eye(4), (n_frames, 1, 1))
    poses[:, 0, 3] = 0.5 * np.arange(n_frames)
    calib = KittiCalibration.default()
    rows = []
    for f in range(n_frames):
        local = world - poses[f, :3, 3]
        write_bin(
            root / "velodyne" / "0000" / f"{f:06d}.bin",
            np.column_stack([local, np.ones(len(local))]),
        )
        for tid, car in enumerate(cars):
            box = car.copy()
            box[:3] -= poses[f, :3, 3]
            rows.append(label_from_box(box, calib, f, tid, "Car"))
    write_labels(root / "label_02" / "0000.txt", rows)
    calib.write(root / "calib" / "0000.txt", spelling="tracking")
    write_poses(root / "poses" / "0000.txt", poses)
    (root / "mined.json").write_text(json.dumps({"track_objects": {str(t): t for t in range(4)}}))
    return cars, poses


def test_passing_tree_draws_traffic_past_the_held_out_cars_of_a_mined_tree(tmp_path, repo_script):
    """scripts/passing_tree.py end to end: each copy labels only the passed tracklets, its
    scans gain a car's points in the lane beside the held-out car, far from it in the first
    frame."""
    from mcstn.data.kitti import KittiTracking
    from mcstn.data.scans import read_scan

    tree, held, out = tmp_path / "mined", tmp_path / "held", tmp_path / "passed"
    cars, poses = _posed_tree(tree)
    assert repo_script("held_out_tree").main([str(tree), str(held), "--val-objects", "0.3"]) == 0
    (held_track,) = KittiTracking(held, split="all", category="Car").tracklets
    parked = cars[int(held_track.track_id)]
    args = [str(held), str(out), "--source", str(tree), "--copies", "2", "--shapes", "2"]
    assert repo_script("passing_tree").main(args) == 0
    summary = json.loads((out / "mined.json").read_text())
    passed = KittiTracking(out, split="all", category="Car").tracklets
    assert len(passed) == sum(len(c["passed"]) for c in summary["copies"].values()) >= 1
    for t in passed:
        np.testing.assert_allclose(t.boxes, held_track.boxes, atol=1e-5)
        scene = f"{int(t.scene):04d}"
        added = 0
        for f in t.frames:
            before = read_scan(tree / "velodyne" / "0000" / f"{f:06d}.bin")
            after = read_scan(out / "velodyne" / scene / f"{f:06d}.bin")
            new = after[~np.isin(after[:, 0], before[:, 0])]  # the passer's points
            if f == t.frames[0]:  # the passer far from the parked car (8 m between centres)
                gap = np.hypot(*(new[:, :2] - (parked[:2] - poses[f, :2, 3])).T)
                assert len(new) == 0 or gap.min() > 8.0 - 2.5
            if len(new):
                added += 1
                lane = boxes_to_box_frame(
                    np.column_stack([new[:, :3], np.zeros((len(new), 4))]),
                    parked - np.r_[poses[f, :3, 3], 0, 0, 0, 0],
                )
                side = -np.sign(parked[1])  # towards the sensor's path, y = 0
                assert np.all(side * lane[:, 1] > parked[3] / 2 + 0.4 - 0.05)
                assert np.all(side * lane[:, 1] < parked[3] / 2 + 1.2 + 2.0)
        assert added >= 3
