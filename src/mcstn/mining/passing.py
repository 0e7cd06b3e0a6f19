"""Traffic driven past mined parked cars (design §4.8): a real car's points, seen once, moved
along the lane beside each parked car of a posed sequence, with the scan points it hides
taken out. It makes a validation world of real points in which a parked car gets passed close
by, which the sequences themselves rarely show: the case the jump checks (design §3.6, §3.7)
are for.

Frames: scan points and boxes in each scan's sensor frame (sensor at the origin); paths in
the first scan's frame ("world"), carried into each scan by its pose (scan -> first scan).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mcstn.geometry.boxes import (
    H,
    W,
    as_boxes,
    bev_corners,
    box_half_extent,
    boxes_from_box_frame,
    boxes_to_box_frame,
    points_from_box_frame,
    points_in_box,
    points_to_box_frame,
)

FRAME_PERIOD_S = 0.1  # 10 Hz scans


@dataclass(frozen=True)
class PassingSettings:
    """How a passer drives by (metres, m/s, frames of 0.1 s)."""

    gap: tuple[float, float] = (0.4, 1.2)  # side-to-side clearance to the parked car, U(lo, hi)
    speed: tuple[float, float] = (5.0, 9.0)  # U(lo, hi)
    first_frame_clear_m: float = 8.0  # BEV centre distance at the tracklet's first frame
    reach_m: float = 30.0  # drawn only within this distance along the lane of the parked car
    clearance_m: float = 0.2  # the passer keeps this far from every labelled box (BEV)


@dataclass(frozen=True)
class CarShape:
    """A real car's points as seen once: ``points`` (M, 4) x, y, z in its box's frame and
    intensity; ``size`` (w, l, h) metres, in the box order; ``sensor_side`` the signs (x, y)
    of the sensor's position in that frame when seen (which faces have points)."""

    points: np.ndarray
    size: np.ndarray
    sensor_side: tuple[float, float]

    @classmethod
    def from_scan(cls, scan: np.ndarray, box: np.ndarray, ground_m: float = 0.2) -> CarShape:
        """The points of ``box`` (7,) in ``scan`` (N, >=4), less those within ``ground_m`` of
        its bottom (the road)."""
        box = as_boxes(box)
        inside = points_in_box(scan[:, :3], box, margin=(0.1, 0.1, 0.0))
        local = points_to_box_frame(scan[inside], box)
        keep = local[:, 2] > -box[H] / 2 + ground_m
        intensity = scan[inside][keep, 3] if scan.shape[1] > 3 else np.zeros(int(keep.sum()))
        points = np.column_stack([local[keep], intensity]).astype(np.float32)
        sensor = points_to_box_frame(np.zeros((1, 3)), box)[0]
        side = (float(np.sign(sensor[0]) or 1.0), float(np.sign(sensor[1]) or 1.0))
        return cls(points, box[3:6].copy(), side)

    def placed(self, box: np.ndarray) -> np.ndarray:
        """The points (M, 4) in the sensor frame of a scan where the car is at ``box`` (7,),
        mirrored so that its seen faces face the sensor at the origin."""
        sensor = points_to_box_frame(np.zeros((1, 3)), box)[0]
        local = self.points.copy()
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
    start = points_to_box_frame(np.zeros((1, 3)), box)[0].astype(np.float64)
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


def with_passers(scan: np.ndarray, passers: list[tuple[np.ndarray, CarShape]]) -> np.ndarray:
    """``scan`` (N, 4) with each passer (its box (7,) in this scan's frame, its shape) drawn
    in, farthest first, and the points each hides (passers drawn before it included) left
    out."""
    order = sorted(passers, key=lambda p: -float(np.hypot(*as_boxes(p[0])[:2])))
    out = np.asarray(scan, dtype=np.float32)[:, :4]
    for box, shape in order:
        kept = out[~hidden_by(out, box)]
        out = np.concatenate([kept, shape.placed(box).astype(np.float32)])
    return out


def passing_path(
    parked: np.ndarray,
    sensor_xy: np.ndarray,
    frames: np.ndarray,
    shape: CarShape,
    others: np.ndarray,
    rng: np.random.Generator,
    settings: PassingSettings | None = None,
    free: Callable[[dict[int, np.ndarray]], bool] | None = None,
) -> dict[int, np.ndarray] | None:
    """A passer's world boxes {frame: (7,)} driving by the ``parked`` car (world box (7,)) in
    the lane on the side of the sensor (``sensor_xy`` (T, 2), world, at the tracklet's
    ``frames`` (T,)): level with it at a frame drawn from the tracklet's, never within
    ``first_frame_clear_m`` at its first frame, clear of every box of ``others`` (K, 7;
    world) and, where given, ``free(path)`` (no wall or unlabelled car in the way). None where
    no draw of 10 fits (a tracklet too short to be passed after its first frame, or no free
    lane)."""
    cfg = settings or PassingSettings()
    parked = as_boxes(parked)
    frames = np.asarray(frames, dtype=int)
    sensor_local = boxes_to_box_frame(
        np.column_stack([sensor_xy, np.zeros((len(sensor_xy), 5))]), parked
    )
    side = 1.0 if np.mean(sensor_local[:, 1]) >= 0 else -1.0
    for _ in range(10):
        speed = rng.uniform(*cfg.speed) * (1.0 if rng.random() < 0.5 else -1.0)
        lateral = side * (parked[W] / 2 + rng.uniform(*cfg.gap) + shape.size[0] / 2)
        level = int(rng.choice(frames))
        lead = (frames[0] - level) * FRAME_PERIOD_S * speed  # along the lane, at the first frame
        if np.hypot(lead, lateral) < cfg.first_frame_clear_m:
            continue
        span = np.arange(frames[0], frames[-1] + 1)
        along = (span - level) * FRAME_PERIOD_S * speed
        near = np.abs(along) <= cfg.reach_m
        local = np.zeros((int(near.sum()), 7))
        local[:, 0], local[:, 1] = along[near], lateral
        local[:, 2] = (shape.size[2] - parked[H]) / 2  # on the parked car's road
        local[:, 3:6] = shape.size
        local[:, 6] = 0.0 if speed > 0 else np.pi
        boxes = boxes_from_box_frame(local, parked)
        if not _clear(boxes, others, cfg.clearance_m):
            continue
        path = {int(f): b for f, b in zip(span[near], boxes, strict=True)}
        if free is None or free(path):
            return path
    return None


def _clear(boxes: np.ndarray, others: np.ndarray, margin: float) -> bool:
    """No box of ``boxes`` (T, 7) within ``margin`` of one of ``others`` (K, 7): no corner
    or centre of either inside the other grown by ``margin`` (BEV; enough for boxes of cars'
    shapes, which seldom cross without one holding a corner or centre of the other)."""
    boxes = as_boxes(boxes).reshape(-1, 7)
    mine = np.concatenate([bev_corners(boxes).reshape(-1, 2), boxes[:, :2]])
    for other in as_boxes(others).reshape(-1, 7):
        grown = other.copy()
        grown[3:5] += 2 * margin
        flat = np.column_stack([mine, np.full(len(mine), grown[2])])
        if points_in_box(flat, grown).any():
            return False
        theirs = np.concatenate([bev_corners(grown), grown[None, :2]])
        for box in boxes:
            if points_in_box(np.column_stack([theirs, np.full(5, box[2])]), box).any():
                return False
    return True


__all__ = ["CarShape", "PassingSettings", "hidden_by", "passing_path", "with_passers"]
