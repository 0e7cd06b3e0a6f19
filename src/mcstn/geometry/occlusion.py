"""What a solid object hides from the sensor, and an object's seen points drawn into a scan
elsewhere (design §4.8): the pieces with which traffic is driven past mined cars and a passing
car is drawn into a training pair.

Frames: scan points and boxes in the scan's sensor frame, the sensor at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.geometry.boxes import (
    H,
    W,
    as_boxes,
    box_half_extent,
    boxes_from_box_frame,
    points_from_box_frame,
    points_in_box,
    points_to_box_frame,
)


def sensor_in_box_frame(box: np.ndarray) -> np.ndarray:
    """(3,) the sensor (the origin) in the frame of ``box`` (7,), metres."""
    return points_to_box_frame(np.zeros((1, 3)), box)[0]


def boxes_beside(
    reference: np.ndarray,
    size: np.ndarray,
    along: np.ndarray,
    gap: float,
    side: float,
    reverse: bool = False,
) -> np.ndarray:
    """Boxes (T, 7) of ``size`` (w, l, h) beside ``reference`` (7,): centres ``along`` (T,)
    metres along its length, on its ``side`` (+1 its left, -1 its right) with ``gap`` metres
    between their sides, bottoms level with its bottom, headed as it (``reverse``: the other
    way)."""
    reference = as_boxes(reference)
    along = np.atleast_1d(np.asarray(along, dtype=np.float64))
    local = np.zeros((len(along), 7))
    local[:, 0] = along
    local[:, 1] = side * (reference[W] / 2 + gap + size[0] / 2)
    local[:, 2] = (size[2] - reference[H]) / 2  # the bottoms level
    local[:, 3:6] = size
    local[:, 6] = np.pi if reverse else 0.0
    return boxes_from_box_frame(local, reference)


def solid_points_in(points: np.ndarray, box: np.ndarray, above_m: float = 0.3) -> int:
    """How many of ``points`` (N, >=3) lie inside ``box`` (7,) higher than ``above_m`` over
    its bottom: something standing there (a wall, a hedge, a car), the road left out."""
    box = as_boxes(box)
    xyz = np.asarray(points)[:, :3]
    inside = points_in_box(xyz, box)
    return int((inside & (xyz[:, 2] > box[2] - box[H] / 2 + above_m)).sum())


@dataclass(frozen=True)
class SeenShape:
    """An object's points as seen once: ``points`` (M, 4) x, y, z in its box's frame and
    intensity; ``size`` (w, l, h) metres, in the box order; ``sensor_side`` the signs (x, y)
    of the sensor's position in that frame when seen (which faces have points)."""

    points: np.ndarray
    size: np.ndarray
    sensor_side: tuple[float, float]
    seen_range: float = 0.0  # metres, BEV, from the sensor to the box centre when seen

    @classmethod
    def from_scan(cls, scan: np.ndarray, box: np.ndarray, ground_m: float = 0.2) -> SeenShape:
        """The points of ``box`` (7,) in ``scan`` (N, >=4), less those within ``ground_m`` of
        its bottom (the road)."""
        box = as_boxes(box)
        inside = points_in_box(scan[:, :3], box, margin=(0.1, 0.1, 0.0))
        local = points_to_box_frame(scan[inside], box)
        keep = local[:, 2] > -box[H] / 2 + ground_m
        intensity = scan[inside][keep, 3] if scan.shape[1] > 3 else np.zeros(int(keep.sum()))
        points = np.column_stack([local[keep], intensity]).astype(np.float32)
        sensor = sensor_in_box_frame(box)
        side = (float(np.sign(sensor[0]) or 1.0), float(np.sign(sensor[1]) or 1.0))
        return cls(points, box[3:6].copy(), side, float(np.hypot(box[0], box[1])))

    def placed(self, box: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The points (M, 4) in the sensor frame of a scan where the object is at ``box`` (7,),
        mirrored so that its seen faces face the sensor at the origin. With ``rng``, farther
        than it was seen, each point is kept with chance (seen range / range)^2, as a scanning
        sensor's points thin out with range (nearer, all are kept: none can be added)."""
        sensor = sensor_in_box_frame(box)
        local = self.points.copy()
        distance = float(np.hypot(box[0], box[1]))
        if rng is not None and self.seen_range > 0 and distance > self.seen_range:
            local = local[rng.random(len(local)) < (self.seen_range / distance) ** 2]
        for axis in (0, 1):
            if np.sign(sensor[axis]) * self.sensor_side[axis] < 0:
                local[:, axis] = -local[:, axis]
        return np.column_stack([points_from_box_frame(local, box), local[:, 3]])


def hidden_by(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Boolean mask (N,) of the points (N, >=3; sensor at the origin) inside ``box`` (7,) or
    whose ray from the sensor passes through it (a slab test in the box's frame)."""
    box = as_boxes(box)
    half = box_half_extent(box)
    end = points_to_box_frame(points, box).astype(np.float64)  # (N, 3)
    start = sensor_in_box_frame(box).astype(np.float64)
    step = end - start  # the ray start + t * step, t in [0, 1]
    t_lo, t_hi = np.zeros(len(end)), np.ones(len(end))
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(3):
            a = (-half[axis] - start[axis]) / step[:, axis]
            b = (half[axis] - start[axis]) / step[:, axis]
            near, far = np.minimum(a, b), np.maximum(a, b)
            parallel = np.abs(step[:, axis]) < 1e-12
            outside = parallel & (np.abs(start[axis]) > half[axis])
            near = np.where(parallel, -np.inf, near)
            far = np.where(parallel, np.where(outside, -np.inf, np.inf), far)
            t_lo, t_hi = np.maximum(t_lo, near), np.minimum(t_hi, far)
    return t_lo <= t_hi


def with_shapes(
    scan: np.ndarray,
    shapes: list[tuple[np.ndarray, SeenShape]],
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """``scan`` (N, 4) with each shape (its box (7,) in this scan's frame, its shape) drawn
    in, farthest first, and the points each hides (shapes drawn before it included) left
    out; with ``rng`` thinned by range (:meth:`SeenShape.placed`)."""
    order = sorted(shapes, key=lambda p: -float(np.hypot(*as_boxes(p[0])[:2])))
    out = np.asarray(scan, dtype=np.float32)[:, :4]
    for box, shape in order:
        kept = out[~hidden_by(out, box)]
        out = np.concatenate([kept, shape.placed(box, rng).astype(np.float32)])
    return out


__all__ = [
    "SeenShape",
    "boxes_beside",
    "hidden_by",
    "sensor_in_box_frame",
    "solid_points_in",
    "with_shapes",
]
