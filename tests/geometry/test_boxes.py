"""Box type, canonical frames, offsets, corners and point-in-box tests."""

from __future__ import annotations

import numpy as np
import pytest

from mcstn.geometry.boxes import (
    apply_offset,
    as_boxes,
    bev_corners,
    box_corners,
    box_offset,
    boxes_from_box_frame,
    boxes_to_box_frame,
    center_distance,
    normalize_angle,
    points_from_box_frame,
    points_in_box,
    points_to_box_frame,
    rotation_z,
)


def _random_boxes(rng: np.random.Generator, n: int) -> np.ndarray:
    boxes = np.empty((n, 7))
    boxes[:, :3] = rng.uniform(-40, 40, (n, 3))
    boxes[:, 3:6] = rng.uniform(0.3, 6, (n, 3))
    boxes[:, 6] = rng.uniform(-np.pi, np.pi, n)
    return boxes


def test_as_boxes_checks_last_dimension():
    assert as_boxes([0, 0, 0, 1, 1, 1, 0]).dtype == np.float64
    with pytest.raises(ValueError):
        as_boxes(np.zeros((3, 6)))


def test_points_round_trip(rng):
    box = np.array([12.0, -3.0, 0.7, 1.6, 3.9, 1.5, 2.3])
    points = rng.uniform(-20, 20, (500, 3))
    local = points_to_box_frame(points, box)
    np.testing.assert_allclose(points_from_box_frame(local, box), points, atol=1e-12)
    # the distance to the centre is preserved
    np.testing.assert_allclose(
        np.linalg.norm(local, axis=1), np.linalg.norm(points - box[:3], axis=1), atol=1e-12
    )


def test_points_extra_columns_are_dropped(rng):
    box = np.array([1.0, 2.0, 0.0, 1.0, 2.0, 1.0, 0.3])
    points = rng.uniform(-5, 5, (10, 4))
    assert points_to_box_frame(points, box).shape == (10, 3)


def test_canonical_frame_axes():
    box = np.array([1.0, 2.0, 3.0, 2.0, 4.0, 1.0, np.pi / 2])  # heading = +y
    heading_point = np.array([[1.0, 3.0, 3.0]])  # 1 m ahead
    left_point = np.array([[0.0, 2.0, 4.0]])  # 1 m to the left (-x in sensor), 1 m up
    np.testing.assert_allclose(points_to_box_frame(heading_point, box), [[1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(points_to_box_frame(left_point, box), [[0, 1, 1]], atol=1e-12)


def test_boxes_round_trip(rng):
    boxes = _random_boxes(rng, 200)
    refs = _random_boxes(rng, 200)
    local = boxes_to_box_frame(boxes, refs)
    back = boxes_from_box_frame(local, refs)
    np.testing.assert_allclose(back[:, :6], boxes[:, :6], atol=1e-9)
    np.testing.assert_allclose(normalize_angle(back[:, 6] - boxes[:, 6]), 0.0, atol=1e-12)
    # a box in its own frame sits at the origin with yaw 0
    own = boxes_to_box_frame(boxes, boxes)
    np.testing.assert_allclose(own[:, [0, 1, 2, 6]], 0.0, atol=1e-12)
    np.testing.assert_allclose(own[:, 3:6], boxes[:, 3:6])


def test_boxes_frame_agrees_with_points_frame(rng):
    box = _random_boxes(rng, 1)[0]
    ref = _random_boxes(rng, 1)[0]
    local = boxes_to_box_frame(box, ref)
    np.testing.assert_allclose(local[:3], points_to_box_frame(box[None, :3], ref)[0], atol=1e-12)


def test_apply_offset_and_box_offset_are_inverse(rng):
    refs = _random_boxes(rng, 100)
    offsets = np.column_stack([rng.uniform(-2, 2, (100, 3)), rng.uniform(-1, 1, 100)])
    moved = apply_offset(refs, offsets)
    np.testing.assert_allclose(moved[:, 3:6], refs[:, 3:6])  # size unchanged
    np.testing.assert_allclose(box_offset(moved, refs), offsets, atol=1e-9)
    targets = _random_boxes(rng, 100)
    targets[:, 3:6] = refs[:, 3:6]
    again = apply_offset(refs, box_offset(targets, refs))
    np.testing.assert_allclose(again[:, :6], targets[:, :6], atol=1e-9)
    np.testing.assert_allclose(normalize_angle(again[:, 6] - targets[:, 6]), 0.0, atol=1e-12)


def test_apply_offset_moves_along_heading():
    box = np.array([0.0, 0.0, 0.0, 1.0, 2.0, 1.0, np.pi / 2])
    moved = apply_offset(box, [1.0, 0.0, 0.5, 0.1])
    np.testing.assert_allclose(moved, [0.0, 1.0, 0.5, 1.0, 2.0, 1.0, np.pi / 2 + 0.1], atol=1e-12)
    with pytest.raises(ValueError):
        apply_offset(box, [1.0, 0.0, 0.0])


def test_corners_axis_aligned():
    box = np.array([1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0])  # w=2 (y), l=4 (x), h=6
    expected_bev = [[3, 3], [-1, 3], [-1, 1], [3, 1]]  # FL, RL, RR, FR
    np.testing.assert_allclose(bev_corners(box), expected_bev, atol=1e-12)
    corners = box_corners(box)
    assert corners.shape == (8, 3)
    np.testing.assert_allclose(corners[:4, :2], expected_bev, atol=1e-12)
    np.testing.assert_allclose(corners[4:, :2], expected_bev, atol=1e-12)
    np.testing.assert_allclose(corners[:4, 2], 0.0)
    np.testing.assert_allclose(corners[4:, 2], 6.0)


def test_corners_turned_90_degrees():
    box = np.array([1.0, 2.0, 0.0, 2.0, 4.0, 1.0, np.pi / 2])  # heading +y, left = -x
    np.testing.assert_allclose(bev_corners(box), [[0, 4], [0, 0], [2, 0], [2, 4]], atol=1e-12)


def test_corners_counter_clockwise_and_batched(rng):
    boxes = _random_boxes(rng, 50).reshape(5, 10, 7)
    c = bev_corners(boxes)
    assert c.shape == (5, 10, 4, 2)
    x, y = c[..., 0], c[..., 1]
    area = 0.5 * np.sum(x * np.roll(y, -1, -1) - np.roll(x, -1, -1) * y, axis=-1)
    np.testing.assert_allclose(area, boxes[..., 3] * boxes[..., 4])  # positive = CCW
    assert box_corners(boxes).shape == (5, 10, 8, 3)


def test_rotation_z_matches_corners():
    r = rotation_z(np.pi / 2)
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    assert rotation_z(np.zeros((4, 2))).shape == (4, 2, 3, 3)
    yaws = np.array([-3.0, -0.4, 0.0, 1.2, np.pi])  # one angle: the same matrix as a batch
    for yaw, batched in zip(yaws, rotation_z(yaws)):
        assert np.array_equal(rotation_z(yaw), batched)


def test_points_in_box_is_strict():
    box = np.array([0.0, 0.0, 0.0, 2.0, 4.0, 1.0, 0.0])  # |x|<2, |y|<1, |z|<0.5
    pts = np.array(
        [
            [0.0, 0.0, 0.0],  # centre: in
            [2.0, 0.0, 0.0],  # on the front face: out
            [0.0, -1.0, 0.0],  # on the right face: out
            [0.0, 0.0, 0.5],  # on the top face: out
            [1.999, 0.999, 0.499],  # just inside: in
            [2.001, 0.0, 0.0],  # just outside: out
        ]
    )
    np.testing.assert_array_equal(points_in_box(pts, box), [1, 0, 0, 0, 1, 0])


def test_points_in_box_scale_and_margin():
    box = np.array([0.0, 0.0, 0.0, 2.0, 4.0, 1.0, 0.0])
    pts = np.array([[2.4, 0.0, 0.0], [2.6, 0.0, 0.0], [0.0, 1.9, 0.0], [0.0, 0.0, 0.8]])
    np.testing.assert_array_equal(points_in_box(pts, box, scale=1.25), [1, 0, 0, 0])
    np.testing.assert_array_equal(
        points_in_box(pts, box, scale=1.0, margin=(0.5, 1.0, 0.4)), [1, 0, 1, 1]
    )


def test_points_in_rotated_box():
    box = np.array([5.0, 5.0, 0.0, 1.0, 4.0, 1.0, np.pi / 4])
    along = np.array([[5 + 1.9 / np.sqrt(2), 5 + 1.9 / np.sqrt(2), 0.0]])
    across = np.array([[5 + 1.0 / np.sqrt(2), 5 - 1.0 / np.sqrt(2), 0.0]])
    assert points_in_box(along, box)[0]
    assert not points_in_box(across, box)[0]


def test_normalize_angle_range():
    angles = np.array([0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 7.0, -7.0, 100.0, -1e-17])
    angles = np.append(angles, np.nextafter(-np.pi, -4.0))
    out = normalize_angle(angles)
    assert np.all(out >= -np.pi) and np.all(out < np.pi)
    np.testing.assert_allclose(np.cos(out), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(out), np.sin(angles), atol=1e-12)
    assert normalize_angle(np.pi) == pytest.approx(-np.pi)
    assert normalize_angle(0.5) == pytest.approx(0.5)


def test_center_distance():
    a = np.array([0.0, 0.0, 0.0, 1, 1, 1, 0])
    b = np.array([[3.0, 4.0, 0.0, 2, 2, 2, 1.0], [0.0, 0.0, 2.0, 1, 1, 1, 0]])
    np.testing.assert_allclose(center_distance(a, b), [5.0, 2.0])


def test_carry_box_moves_the_box_with_its_points_and_back():
    """A box carried by a motion holds the same points carried by it (a known answer: a
    quarter turn and a shift), and the inverse motion brings it back."""
    from mcstn.geometry.boxes import carry_box

    c, s = np.cos(np.pi / 2), np.sin(np.pi / 2)
    motion = np.array([[c, -s, 0, 3.0], [s, c, 0, -1.0], [0, 0, 1, 0.5], [0, 0, 0, 1]])
    box = np.array([10.0, 2.0, -0.8, 1.8, 4.2, 1.5, 0.2])
    carried = carry_box(box, motion)
    np.testing.assert_allclose(carried, [1.0, 9.0, -0.3, 1.8, 4.2, 1.5, 0.2 + np.pi / 2])
    rng = np.random.default_rng(0)
    local = rng.uniform(-0.45, 0.45, (50, 3)) * box[[4, 3, 5]]
    moved = points_from_box_frame(local, box) @ motion[:3, :3].T + motion[:3, 3]
    np.testing.assert_allclose(points_to_box_frame(moved, carried), local, atol=1e-9)
    np.testing.assert_allclose(carry_box(carried, np.linalg.inv(motion)), box, atol=1e-12)
