"""Hypothesis property tests of IoU and the canonical-frame transforms."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mcstn.geometry.boxes import (
    boxes_from_box_frame,
    boxes_to_box_frame,
    normalize_angle,
    points_from_box_frame,
    points_to_box_frame,
)
from mcstn.geometry.iou import bev_iou, iou3d

SETTINGS = settings(max_examples=150, deadline=None)

coord = st.floats(-50.0, 50.0, allow_nan=False)
height = st.floats(-3.0, 3.0, allow_nan=False)
size = st.floats(0.1, 10.0, allow_nan=False)
angle = st.floats(-10.0, 10.0, allow_nan=False)


@st.composite
def boxes(draw):
    return np.array(
        [draw(coord), draw(coord), draw(height), draw(size), draw(size), draw(size), draw(angle)]
    )


@st.composite
def nearby_pair(draw):
    """Two boxes close enough to overlap often."""
    a = draw(boxes())
    b = draw(boxes())
    b[:3] = a[:3] + np.array([draw(st.floats(-3, 3)) for _ in range(3)])
    return a, b


@st.composite
def rigid_motion(draw):
    """A rigid motion as a 'reference box' (only x, y, z, yaw matter)."""
    return np.array([draw(coord), draw(coord), draw(height), 1.0, 1.0, 1.0, draw(angle)])


@SETTINGS
@given(nearby_pair(), st.sampled_from(["exact", "legacy"]))
def test_iou_symmetric_and_bounded(pair, mode):
    a, b = pair
    ab, ba = iou3d(a, b, mode), iou3d(b, a, mode)
    assert 0.0 <= ab <= 1.0 and np.isfinite(ab)
    assert abs(ab - ba) < 1e-9
    bab, bba = bev_iou(a, b), bev_iou(b, a)
    assert 0.0 <= bab <= 1.0 and abs(bab - bba) < 1e-9


@SETTINGS
@given(boxes(), st.sampled_from(["exact", "legacy"]))
def test_iou_of_identical_boxes_is_one(box, mode):
    assert abs(iou3d(box, box, mode) - 1.0) < 1e-9
    assert abs(bev_iou(box, box) - 1.0) < 1e-9


@SETTINGS
@given(nearby_pair(), rigid_motion())
def test_iou_invariant_to_common_rigid_motion(pair, motion):
    a, b = pair
    ma, mb = boxes_from_box_frame(a, motion), boxes_from_box_frame(b, motion)
    assert abs(iou3d(ma, mb) - iou3d(a, b)) < 1e-8
    assert abs(iou3d(ma, mb, "legacy") - iou3d(a, b, "legacy")) < 1e-8
    assert abs(bev_iou(ma, mb) - bev_iou(a, b)) < 1e-8


@SETTINGS
@given(boxes(), st.lists(st.tuples(coord, coord, height), min_size=1, max_size=20))
def test_point_transforms_invertible(box, pts):
    pts = np.asarray(pts, dtype=np.float64)
    back = points_from_box_frame(points_to_box_frame(pts, box), box)
    np.testing.assert_allclose(back, pts, atol=1e-9)


@SETTINGS
@given(boxes(), boxes())
def test_box_transforms_invertible(box, ref):
    back = boxes_from_box_frame(boxes_to_box_frame(box, ref), ref)
    np.testing.assert_allclose(back[:6], box[:6], atol=1e-9)
    assert abs(normalize_angle(back[6] - box[6])) < 1e-9
    there = boxes_to_box_frame(boxes_from_box_frame(box, ref), ref)
    np.testing.assert_allclose(there[:6], box[:6], atol=1e-9)


@SETTINGS
@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_normalize_angle_range(a):
    out = normalize_angle(a)
    assert -np.pi <= out < np.pi
    assert abs(np.sin(out) - np.sin(a)) < 1e-9 and abs(np.cos(out) - np.cos(a)) < 1e-9
