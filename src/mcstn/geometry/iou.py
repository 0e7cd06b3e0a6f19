"""Bird's-eye-view and 3D IoU of rotated boxes (design §7), vectorised numpy.

Boxes are ``(x, y, z, w, l, h, yaw)`` (metres, radians, sensor frame), shape (..., 7); both
functions are element-wise over the broadcast leading dimensions and return shape (...).

The BEV intersection is computed exactly (up to rounding) by Sutherland–Hodgman clipping of
box A's ground rectangle against the four half-planes of box B, done in B's canonical frame
(where B is the axis-aligned rectangle |x| <= l/2, |y| <= w/2) with padded fixed-size arrays:
no Python loop over pairs, only over the 4 clip edges. Degenerate boxes (zero area or zero
volume) give IoU 0, never NaN.
"""

from __future__ import annotations

import numpy as np

from mcstn.geometry.boxes import H, L, W, Z, as_boxes, bev_corners, boxes_to_box_frame

IOU_MODES = ("exact", "legacy")


def _polygon_area(poly: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Shoelace area (B,) of padded polygons ``poly`` (B, C, 2) with ``count`` (B,) vertices."""
    cap = poly.shape[1]
    slots = np.arange(cap)
    nxt = np.where(slots[None, :] + 1 < count[:, None], slots[None, :] + 1, 0)
    valid = slots[None, :] < count[:, None]
    p_next = np.take_along_axis(poly, nxt[..., None], axis=1)
    cross = poly[..., 0] * p_next[..., 1] - poly[..., 1] * p_next[..., 0]
    return 0.5 * np.abs(np.sum(np.where(valid, cross, 0.0), axis=1))


def _clip(poly: np.ndarray, count: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One Sutherland–Hodgman step: keep the part of each polygon where the signed distance is
    >= 0. ``dist`` (B, C) holds the signed distance of every vertex slot."""
    batch, cap = dist.shape
    slots = np.arange(cap)
    valid = slots[None, :] < count[:, None]
    nxt = np.where(slots[None, :] + 1 < count[:, None], slots[None, :] + 1, 0)
    p_next = np.take_along_axis(poly, nxt[..., None], axis=1)
    d_next = np.take_along_axis(dist, nxt, axis=1)
    inside = dist >= 0.0
    inside_next = d_next >= 0.0
    crossing = valid & (inside != inside_next)
    denom = np.where(crossing, dist - d_next, 1.0)
    t = np.where(crossing, dist / denom, 0.0)
    cut = poly + t[..., None] * (p_next - poly)
    # Each slot emits [vertex if inside, intersection if the edge crosses], in order.
    cand = np.stack([poly, cut], axis=2).reshape(batch, 2 * cap, 2)
    keep = np.stack([valid & inside, crossing], axis=2).reshape(batch, 2 * cap)
    new_count = keep.sum(axis=1)
    order = np.argsort(~keep, axis=1, kind="stable")
    new_cap = max(int(new_count.max(initial=0)), 1)
    order = order[:, :new_cap]
    return np.take_along_axis(cand, order[..., None], axis=1), new_count


def _intersection_area(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """BEV intersection area (B,) m² of flat box arrays ``a``, ``b`` (B, 7)."""
    local = boxes_to_box_frame(a, b)  # A in B's canonical frame: B is axis-aligned at 0
    poly = bev_corners(local)  # (B, 4, 2), counter-clockwise
    count = np.full(len(a), 4, dtype=np.int64)
    half_l, half_w = b[:, L, None] / 2.0, b[:, W, None] / 2.0
    for axis, sign, half in (
        (0, 1.0, half_l),
        (0, -1.0, half_l),
        (1, 1.0, half_w),
        (1, -1.0, half_w),
    ):
        dist = half - sign * poly[..., axis]
        poly, count = _clip(poly, count, dist)
    return _polygon_area(poly, count)


def _pairs(boxes_a: np.ndarray, boxes_b: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple]:
    a, b = as_boxes(boxes_a), as_boxes(boxes_b)
    shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    a = np.broadcast_to(a, shape + (7,)).reshape(-1, 7)
    b = np.broadcast_to(b, shape + (7,)).reshape(-1, 7)
    return a, b, shape


def _safe_ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    ok = den > 0.0
    out = np.where(ok, num / np.where(ok, den, 1.0), 0.0)
    return np.clip(out, 0.0, 1.0)


def bev_iou(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """Ground-plane IoU of rotated rectangles (x, y, w, l, yaw), element-wise -> shape (...)."""
    a, b, shape = _pairs(boxes_a, boxes_b)
    if len(a) == 0:
        return np.zeros(shape)
    inter = _intersection_area(a, b)
    area_a = np.abs(a[:, W] * a[:, L])
    area_b = np.abs(b[:, W] * b[:, L])
    return _safe_ratio(inter, area_a + area_b - inter).reshape(shape)


def vertical_span(boxes: np.ndarray, mode: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """(bottom, top) z of each box in metres (z up): [z - h/2, z + h/2] (``exact``) or the
    common code's [z, z + h] (``legacy``: its [c - h, c] on the camera's downward y axis, c the
    geometric centre, design §7)."""
    boxes = as_boxes(boxes)
    if mode == "exact":
        return boxes[..., Z] - boxes[..., H] / 2.0, boxes[..., Z] + boxes[..., H] / 2.0
    if mode == "legacy":
        return boxes[..., Z], boxes[..., Z] + boxes[..., H]
    raise ValueError(f"unknown IoU mode {mode!r}; expected one of {IOU_MODES}")


def iou3d(boxes_a: np.ndarray, boxes_b: np.ndarray, mode: str = "exact") -> np.ndarray:
    """3D IoU = BEV intersection × vertical overlap / union of volumes -> shape (...).

    ``mode="exact"`` uses each box's true vertical span [z - h/2, z + h/2]; ``mode="legacy"``
    the span of the field's common code (Open3DSOT), [c - h, c] on the camera's y axis, which
    points down: [z, z + h] here. Both agree when the heights of the two boxes are equal.
    """
    if mode not in IOU_MODES:
        raise ValueError(f"unknown IoU mode {mode!r}; expected one of {IOU_MODES}")
    a, b, shape = _pairs(boxes_a, boxes_b)
    if len(a) == 0:
        return np.zeros(shape)
    bottom_a, top_a = vertical_span(a, mode)
    bottom_b, top_b = vertical_span(b, mode)
    overlap = np.maximum(np.minimum(top_a, top_b) - np.maximum(bottom_a, bottom_b), 0.0)
    inter = _intersection_area(a, b) * overlap
    vol_a = np.abs(a[:, W] * a[:, L] * a[:, H])
    vol_b = np.abs(b[:, W] * b[:, L] * b[:, H])
    return _safe_ratio(inter, vol_a + vol_b - inter).reshape(shape)


__all__ = ["IOU_MODES", "bev_iou", "iou3d", "vertical_span"]
