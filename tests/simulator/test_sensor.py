"""Ray casting: density falls with distance, occlusion, shapes inside their boxes."""

from __future__ import annotations

import numpy as np

from mcstn.geometry.boxes import points_in_box
from mcstn.simulator import CLASSES, LidarSensor, object_parts, render_scan, sample_size
from mcstn.simulator.shapes import PartList
from mcstn.simulator.world import scene_from_boxes

CAR = (1.6, 3.9, 1.5)


def _car(x, y, yaw=0.0):
    return np.array([x, y, -1.73 + CAR[2] / 2, *CAR, yaw])


def test_points_fall_with_distance_full_resolution():
    sensor = LidarSensor()  # full HDL-64E resolution
    dists = [5.0, 10.0, 20.0, 40.0, 70.0]
    angles = np.deg2rad([0.0, 40.0, 80.0, 120.0, 160.0])  # separate azimuths: no occlusion
    boxes = [_car(d * np.cos(a), d * np.sin(a), a + 0.3) for d, a in zip(dists, angles)]
    scene = scene_from_boxes([("Car", b) for b in boxes])
    scan = render_scan(scene, 0, sensor)
    counts = [int(points_in_box(scan.points, b).sum()) for b in boxes]
    assert counts == sorted(counts, reverse=True), counts
    assert counts[0] > 2000 and counts[1] > 800
    assert 5 <= counts[-1] < 150
    assert len(scan.points) > 50_000
    # nearly all of an object's returns lie inside its label box
    inside = points_in_box(scan.points, boxes[1])
    owned = scan.owner == 1
    assert (inside & owned).sum() >= 0.9 * owned.sum()


def test_occlusion_reduces_points_and_full_occlusion_gives_none():
    sensor = LidarSensor(n_azimuth=1000)
    target = _car(20.0, 0.0)
    alone = render_scan(scene_from_boxes([("Car", target)]), 0, sensor)
    n_alone = points_in_box(alone.points, target).sum()
    blocker = _car(10.0, 0.4)  # half across the line of sight (its windows let some rays by)
    both = render_scan(scene_from_boxes([("Car", target), ("Car", blocker)]), 0, sensor)
    n_behind = points_in_box(both.points, target).sum()
    assert n_alone > 100 and n_behind < 0.7 * n_alone
    # a wall between the sensor and the car hides it completely
    wall = PartList()
    wall.add((8.0, 0.0, 1.0), (0.3, 12.0, 6.0), 0.4)
    hidden = render_scan(scene_from_boxes([("Car", target)], static=wall.build(-1)), 0, sensor)
    assert points_in_box(hidden.points, target).sum() == 0
    assert (hidden.owner == 0).sum() == 0


def test_visibility_counts_match_occlusion():
    sensor = LidarSensor(n_azimuth=1000)
    target, blocker = _car(20.0, 0.0), _car(10.0, 0.0)
    scan = render_scan(scene_from_boxes([("Car", target), ("Car", blocker)]), 0, sensor)
    vis, occ = sensor.box_visibility(target, 0, scan)
    assert occ > vis
    scan = render_scan(scene_from_boxes([("Car", target)]), 0, sensor)
    vis, occ = sensor.box_visibility(target, 0, scan)
    assert vis > 0 and occ == 0


def test_shapes_fill_and_stay_inside_the_label_box():
    rng = np.random.default_rng(0)
    for cls in CLASSES:
        for phase in np.linspace(0, 2 * np.pi, 9):
            w, l, h = sample_size(cls, rng)
            parts = object_parts(cls, (w, l, h), phase)
            ext = np.einsum("mij,mj->mi", np.abs(parts.rot), parts.half)
            hi, lo = (parts.centres + ext).max(0), (parts.centres - ext).min(0)
            half = np.array([l, w, h]) / 2
            assert np.all(hi <= half + 1e-9) and np.all(lo >= -half - 1e-9), cls
            # the shape reaches the ground and (nearly) the top, and most of the length
            assert lo[2] < -half[2] + 0.05 and hi[2] > half[2] - 0.1
            if cls in ("Car", "Van", "Cyclist"):
                assert hi[0] - lo[0] > 0.85 * l


def test_sizes_are_kitti_like():
    rng = np.random.default_rng(1)
    car = np.array([sample_size("Car", rng) for _ in range(500)])
    assert abs(car[:, 1].mean() - 3.9) < 0.1 and abs(car[:, 0].mean() - 1.6) < 0.05
    ped = np.array([sample_size("Pedestrian", rng) for _ in range(500)])
    assert abs(ped[:, 2].mean() - 1.75) < 0.05
