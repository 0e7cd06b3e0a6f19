"""mcstn.data.label_heights: where a tree's labels put the road, known answers on built scenes
and on the real KITTI scan (design §4.11)."""

import numpy as np
import pytest

from mcstn.data.kitti import KittiTracking
from mcstn.data.label_heights import road_above_bottom, road_heights
from mcstn.data.tracklets import Tracklet
from mcstn.errors import ScanError

BOX = np.array([10.0, 2.0, -0.9, 1.8, 4.0, 1.5, 0.4])  # bottom at -1.65 m


def _street(road_z: float, rng: np.random.Generator) -> np.ndarray:
    """A flat road at ``road_z`` (m, sensor frame) 10 m around the box, the car's own points
    (inside its footprint, from 5 cm above its bottom to its roof) and a wall 2.4 m beside its
    centre line (0-2 m above the road, outside the ring): only the road is read."""
    road = np.c_[rng.uniform(-10, 10, (4000, 2)), np.full(4000, road_z)]
    bottom = BOX[2] - BOX[5] / 2
    car = np.c_[
        rng.uniform(-1.9, 1.9, (500, 1)),
        rng.uniform(-0.8, 0.8, (500, 1)),
        rng.uniform(bottom + 0.05, bottom + 1.5, (500, 1)),
    ]
    wall = np.c_[rng.uniform(-3, 3, 300), np.full(300, 2.4), road_z + rng.uniform(0, 2, 300)]
    local = np.concatenate([road[np.abs(road[:, 1]) > 1.0], car, wall])
    c, s = np.cos(BOX[6]), np.sin(BOX[6])
    local[:, :2] = local[:, :2] @ np.array([[c, s], [-s, c]]) + BOX[:2]
    return local.astype(np.float32)


@pytest.mark.parametrize("depth", [0.0, 0.03, 0.08, -0.04])
def test_the_road_beside_a_box_reads_its_depth_below_the_bottom(depth, rng):
    bottom = BOX[2] - BOX[5] / 2
    points = _street(bottom - depth, rng)
    assert road_above_bottom(points, BOX) == pytest.approx(-depth, abs=1e-5)


def test_nothing_beside_the_box_reads_none():
    assert road_above_bottom(np.zeros((3, 3)), BOX) is None
    far_below = np.c_[np.full((50, 2), [10.0, 4.0]), np.full(50, -3.0)]  # 1.35 m below
    assert road_above_bottom(far_below, BOX) is None


class TwoFrames:
    """Two frames of one box; the second frame's scan is missing."""

    def __init__(self, points):
        boxes = np.stack([BOX, BOX])
        self.tracklets = [Tracklet("toy", 0, 0, "Car", [0, 1], boxes)]
        self.points = points

    def load_points(self, tracklet, index):
        if index == 1:
            raise ScanError("frame 1: scan file not found")
        return self.points


def test_frames_without_a_scan_are_counted_not_measured(rng):
    heights, skipped = road_heights(TwoFrames(_street(-1.7, rng)), steps=4)
    np.testing.assert_allclose(heights, [-0.05], atol=1e-5)
    assert skipped == 1


def test_kittis_real_labels_start_at_the_road(kitti_shared_root):
    """Frame 0 of sequence 0000, the one real scan: the road lies 6 cm below the Van's box,
    2 cm below the Cyclist's and 1 cm above the Pedestrian's (the convention of §4.11)."""
    found = {}
    for category in ("Van", "Cyclist", "Pedestrian"):
        data = KittiTracking(kitti_shared_root, split="0", category=category)
        heights, skipped = road_heights(data, steps=4)
        assert len(heights) == 1 and skipped > 0
        found[category] = float(heights[0])
    assert found == pytest.approx(
        {"Van": -0.059, "Cyclist": -0.018, "Pedestrian": 0.010}, abs=0.005
    )
