"""What a box hides from the sensor, and an object's seen points drawn into a scan."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.geometry.boxes import points_from_box_frame, points_in_box, points_to_box_frame
from mcstn.geometry.occlusion import SeenShape, hidden_by, with_shapes


def _wall(x: float, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
    """Points (N, 4) of a wall at ``x`` m ahead of the sensor, intensity 0.5."""
    yy, zz = np.meshgrid(ys, zs)
    return np.column_stack([np.full(yy.size, x), yy.ravel(), zz.ravel(), np.full(yy.size, 0.5)])


def test_a_box_hides_the_wall_behind_it_and_nothing_beside_or_before_it():
    wall = _wall(20.0, np.linspace(-6, 6, 61), np.linspace(-1.5, 1.0, 11))
    front = _wall(5.0, np.array([0.0]), np.array([0.0]))  # a point nearer than the box
    box = np.array([10.0, 0.0, -0.5, 2.0, 4.0, 1.5, 0.0])  # x 8 to 12, y -1 to 1, z -1.25 to 0.25
    hidden = hidden_by(np.vstack([wall, front]), box)
    assert not hidden[-1]
    ys, zs = wall[:, 1], wall[:, 2]
    # the ray to (20, y, z) crosses the box's x span 8-12 m at y * 8/20 .. y * 12/20
    surely = (np.abs(ys) < 1.0 / 0.6 - 0.1) & (zs < 0.25 / 0.6 - 0.05) & (zs > -1.25 / 0.4 + 0.1)
    surely_not = np.abs(ys) > 1.0 / 0.4 + 0.1
    assert hidden[:-1][surely].all() and surely.sum() > 50
    assert not hidden[:-1][surely_not].any()
    inside = points_to_box_frame(np.array([[10.5, 0.2, -0.5]]), box)
    assert hidden_by(np.array([[10.5, 0.2, -0.5]]), box)[0] and np.abs(inside).max() < 1


def test_a_passer_is_drawn_in_its_box_with_its_seen_faces_towards_the_sensor(seen_car):
    shape = seen_car
    scan = _wall(30.0, np.linspace(-20, 20, 201), np.linspace(-1.5, 1.0, 6)).astype(np.float32)
    for y, yaw in ((6.0, 0.0), (-6.0, 0.0), (6.0, np.pi)):
        box = np.array([12.0, y, -0.9, 1.8, 4.2, 1.5, yaw])
        out = with_shapes(scan, [(box, shape)])
        drawn = out[len(out) - len(shape.points) :]
        assert points_in_box(drawn[:, :3], box, margin=(0.01, 0.01, 0.01)).all()
        local = points_to_box_frame(drawn, box)
        toward = np.sign(points_to_box_frame(np.zeros((1, 3)), box)[0, 1])
        side_face = np.abs(local[:, 1]) > 0.8
        assert np.all(np.sign(local[side_face, 1]) == toward)  # mirrored to face the sensor
        assert np.allclose(drawn[:, 3], 0.2)
        assert len(out) - len(drawn) < len(scan)  # the wall behind it lost points
        assert len(out) - len(drawn) > 0.8 * len(scan)


def test_the_farther_passer_is_drawn_first_and_hidden_by_the_nearer(seen_car):
    shape = seen_car
    near = np.array([8.0, 0.0, -0.9, 1.8, 4.2, 1.5, np.pi / 2])  # across the line of sight
    far = np.array([16.0, 0.0, -0.9, 1.8, 4.2, 1.5, np.pi / 2])
    out = with_shapes(np.zeros((0, 4), np.float32), [(near, shape), (far, shape)])
    in_far = points_in_box(out[:, :3], far, margin=(0.01, 0.01, 0.01))
    in_near = points_in_box(out[:, :3], near, margin=(0.01, 0.01, 0.01))
    assert in_near.sum() == len(shape.points)
    assert in_far.sum() < len(shape.points)  # the near one hides part of the far one


def test_a_shape_from_a_scan_keeps_the_car_less_the_road(rng):
    box = np.array([10.0, 3.0, -0.9, 1.8, 4.0, 1.5, 0.3])
    body = rng.uniform(-0.5, 0.5, (400, 3)) * [4.0, 1.8, 1.5]
    road = np.column_stack(
        [rng.uniform(-2, 2, 100), rng.uniform(-0.9, 0.9, 100), np.full(100, -0.74)]
    )

    scan = np.column_stack([points_from_box_frame(np.vstack([body, road]), box), np.ones(500)])
    shape = SeenShape.from_scan(scan, box)
    assert len(shape.points) == int((body[:, 2] > -0.75 + 0.2).sum())
    assert shape.sensor_side == (-1.0, 1.0)  # the sensor at (-10.4, +0.1) m in its frame
    np.testing.assert_allclose(shape.size, box[3:6])


def test_a_shape_placed_farther_than_seen_thins_out_by_the_square_of_the_range(seen_car, rng):
    from dataclasses import replace

    shape = replace(seen_car, points=np.repeat(seen_car.points, 20, axis=0), seen_range=10.0)
    far = np.array([20.0, 0.0, -0.9, 1.8, 4.2, 1.5, 0.0])
    near = np.array([6.0, 0.0, -0.9, 1.8, 4.2, 1.5, 0.0])
    n = len(shape.points)
    assert len(shape.placed(far)) == n  # no generator: every point
    assert len(shape.placed(far, rng)) == pytest.approx(n / 4, rel=0.1)
    assert len(shape.placed(near, rng)) == n  # nearer than seen: none can be added
