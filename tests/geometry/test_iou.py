"""BEV and 3D IoU against shapely (an independent polygon library) and known answers."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Polygon

from mcstn.geometry.boxes import bev_corners
from mcstn.geometry.iou import bev_iou, iou3d, vertical_span


def _random_pairs(rng: np.random.Generator, n: int, offset: float = 0.0):
    def boxes():
        b = np.empty((n, 7))
        b[:, :2] = rng.uniform(-2.0, 2.0, (n, 2)) + offset
        b[:, 2] = rng.uniform(-1.0, 1.0, n)
        b[:, 3:6] = rng.uniform(0.2, 5.0, (n, 3))
        b[:, 6] = rng.uniform(-2 * np.pi, 2 * np.pi, n)
        return b

    a, b = boxes(), boxes()
    # edge cases: same centre and yaw turned by multiples of 90°, identical footprints
    k = n // 10
    b[:k, :2] = a[:k, :2]
    b[:k, 6] = a[:k, 6] + rng.integers(0, 4, k) * np.pi / 2
    b[k : 2 * k, [0, 1, 3, 4, 6]] = a[k : 2 * k, [0, 1, 3, 4, 6]]
    return a, b


def _shapely_reference(a: np.ndarray, b: np.ndarray):
    ca, cb = bev_corners(a), bev_corners(b)
    bev, vol = np.empty(len(a)), np.empty(len(a))
    for i in range(len(a)):
        pa, pb = Polygon(ca[i]), Polygon(cb[i])
        inter = pa.intersection(pb).area
        bev[i] = inter / (pa.area + pb.area - inter)
        top = min(a[i, 2] + a[i, 5] / 2, b[i, 2] + b[i, 5] / 2)
        bottom = max(a[i, 2] - a[i, 5] / 2, b[i, 2] - b[i, 5] / 2)
        inter_vol = inter * max(top - bottom, 0.0)
        union = pa.area * a[i, 5] + pb.area * b[i, 5] - inter_vol
        vol[i] = inter_vol / union
    return bev, vol


@pytest.mark.parametrize("offset", [0.0, 60.0])
def test_matches_shapely_on_random_pairs(offset):
    rng = np.random.default_rng(1234 + int(offset))
    a, b = _random_pairs(rng, 1500, offset)
    ref_bev, ref_3d = _shapely_reference(a, b)
    assert (ref_bev > 0).mean() > 0.6  # most pairs overlap
    np.testing.assert_allclose(bev_iou(a, b), ref_bev, rtol=0, atol=1e-9)
    np.testing.assert_allclose(iou3d(a, b), ref_3d, rtol=0, atol=1e-9)
    np.testing.assert_allclose(iou3d(b, a), ref_3d, rtol=0, atol=1e-9)


def test_identical_and_disjoint():
    box = np.array([3.0, -2.0, 0.5, 1.6, 3.9, 1.5, 0.4])
    assert bev_iou(box, box) == pytest.approx(1.0, abs=1e-12)
    assert iou3d(box, box) == pytest.approx(1.0, abs=1e-12)
    assert iou3d(box, box, mode="legacy") == pytest.approx(1.0, abs=1e-12)
    far = box.copy()
    far[0] += 10.0
    assert bev_iou(box, far) == 0.0 and iou3d(box, far) == 0.0
    above = box.copy()
    above[2] += 2.0  # same footprint, no vertical overlap
    assert bev_iou(box, above) == pytest.approx(1.0) and iou3d(box, above) == 0.0


def test_touching_boxes_give_zero():
    a = np.array([0.0, 0.0, 0.0, 2.0, 4.0, 1.0, 0.0])
    b = np.array([4.0, 0.0, 0.0, 2.0, 4.0, 1.0, 0.0])  # shares the face x = 2
    assert bev_iou(a, b) == pytest.approx(0.0, abs=1e-12)
    assert iou3d(a, b) == pytest.approx(0.0, abs=1e-12)


def test_short_box_at_the_top_and_bottom_exact_vs_legacy():
    tall = np.array([0.0, 0.0, 0.0, 2.0, 4.0, 2.0, 0.3])  # spans z in [-1, 1]
    top = np.array([0.0, 0.0, 0.75, 2.0, 4.0, 0.5, 0.3])  # spans [0.5, 1]: touches the top
    bottom = np.array([0.0, 0.0, -0.75, 2.0, 4.0, 0.5, 0.3])  # spans [-1, -0.5]
    # legacy spans (z up): tall [0, 2], top [0.75, 1.25] (overlap 0.5), bottom [-0.75, -0.25]
    assert iou3d(tall, top, mode="exact") == pytest.approx(0.25, abs=1e-12)
    assert iou3d(tall, top, mode="legacy") == pytest.approx(0.25, abs=1e-12)
    assert iou3d(tall, bottom, mode="exact") == pytest.approx(0.25, abs=1e-12)
    assert iou3d(tall, bottom, mode="legacy") == pytest.approx(0.0, abs=1e-12)
    assert bev_iou(tall, top) == pytest.approx(1.0, abs=1e-12)


def test_legacy_overlap_of_the_issue_example():
    # heights 1.5 and 1.0 m, centres 0.3 m apart, same footprint (area 8 m²)
    a = np.array([0.0, 0.0, 0.0, 2.0, 4.0, 1.5, 0.0])
    b = np.array([0.0, 0.0, 0.3, 2.0, 4.0, 1.0, 0.0])
    # legacy overlap 1.0 m ([0, 1.5] ∩ [0.3, 1.3]); exact 0.95 m ([-0.75, 0.75] ∩ [-0.2, 0.8])
    assert iou3d(a, b, "legacy") == pytest.approx(1.0 / (1.5 + 1.0 - 1.0), abs=1e-12)
    assert iou3d(a, b, "exact") == pytest.approx(0.95 / (1.5 + 1.0 - 0.95), abs=1e-12)


def _camera_frame_legacy_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Direct transcription of the common code's rule in camera coordinates: the centre's
    camera y is −z (y points down) and each box spans [y − h, y] there."""
    y_a, y_b = -a[:, 2], -b[:, 2]
    y_max = np.minimum(y_a, y_b)
    y_min = np.maximum(y_a - a[:, 5], y_b - b[:, 5])
    return np.maximum(y_max - y_min, 0.0)


def test_legacy_matches_the_camera_frame_rule_on_random_pairs():
    rng = np.random.default_rng(11)
    a, b = _random_pairs(rng, 400)
    b[:, [0, 1, 3, 4, 6]] = a[:, [0, 1, 3, 4, 6]]  # same footprint: IoU = overlap / union of h
    b[:, 5] = a[:, 5] * rng.uniform(0.3, 1.8, len(a))  # unequal heights
    b[:, 2] = a[:, 2] + rng.uniform(-1.5, 1.5, len(a))
    overlap = _camera_frame_legacy_overlap(a, b)
    expected = overlap / (a[:, 5] + b[:, 5] - overlap)
    assert (overlap > 0).sum() > 100 and (overlap == 0).sum() > 10  # both cases are exercised
    np.testing.assert_allclose(iou3d(a, b, "legacy"), expected, atol=1e-9)
    assert np.abs(iou3d(a, b, "legacy") - iou3d(a, b, "exact")).max() > 0.1


def test_box_turned_by_90_degrees():
    a = np.array([1.0, 2.0, 0.0, 2.0, 4.0, 1.5, 0.0])
    b = a.copy()
    b[6] = np.pi / 2
    # intersection 2 × 2 = 4, union 8 + 8 − 4 = 12
    assert bev_iou(a, b) == pytest.approx(1 / 3, abs=1e-12)
    assert iou3d(a, b) == pytest.approx(1 / 3, abs=1e-12)
    assert iou3d(a, b, mode="legacy") == pytest.approx(1 / 3, abs=1e-12)


def test_contained_box():
    big = np.array([0.0, 0.0, 0.0, 4.0, 4.0, 2.0, 0.0])
    small = np.array([0.5, -0.3, 0.2, 1.0, 1.0, 1.0, 0.7])  # fully inside (radius 0.71)
    assert bev_iou(big, small) == pytest.approx(1 / 16, abs=1e-12)
    assert iou3d(big, small) == pytest.approx(1 / 32, abs=1e-12)


def test_legacy_equals_exact_for_equal_heights():
    rng = np.random.default_rng(5)
    a, b = _random_pairs(rng, 500)
    b[:, 5] = a[:, 5]
    np.testing.assert_allclose(iou3d(a, b, "legacy"), iou3d(a, b, "exact"), atol=1e-12)


def test_legacy_vertical_span():
    box = np.array([0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 0.0])
    assert vertical_span(box, "exact") == (0.0, 2.0)
    assert vertical_span(box, "legacy") == (1.0, 3.0)
    with pytest.raises(ValueError):
        iou3d(box, box, mode="bogus")


def test_degenerate_boxes_are_zero_not_nan():
    box = np.array([0.0, 0.0, 0.0, 2.0, 4.0, 1.5, 0.0])
    flat = box.copy()
    flat[5] = 0.0
    thin = box.copy()
    thin[3] = 0.0
    zero = np.zeros(7)
    for other, expected_bev in ((flat, 1.0), (thin, 0.0), (zero, 0.0)):
        v_bev, v_3d = bev_iou(box, other), iou3d(box, other)
        assert np.isfinite(v_bev) and np.isfinite(v_3d)
        assert v_bev == pytest.approx(expected_bev, abs=1e-12)
        assert v_3d == 0.0
    assert iou3d(zero, zero) == 0.0 and bev_iou(zero, zero) == 0.0


def test_broadcasting_shapes():
    rng = np.random.default_rng(3)
    a, b = _random_pairs(rng, 12)
    grid = iou3d(a[:, None, :], b[None, :, :])
    assert grid.shape == (12, 12)
    np.testing.assert_allclose(np.diagonal(grid), iou3d(a, b), atol=1e-12)
    assert bev_iou(a[0], b).shape == (12,)
    assert iou3d(a[0], b[0]).shape == ()
    assert iou3d(np.zeros((0, 7)), np.zeros((0, 7))).shape == (0,)
    assert iou3d(a.reshape(3, 4, 7), b.reshape(3, 4, 7)).shape == (3, 4)
