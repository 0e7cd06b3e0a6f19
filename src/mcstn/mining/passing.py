"""Traffic driven past mined parked cars (design §4.8): a real car's points, seen once, moved
along the lane beside each parked car of a posed sequence (the path here; the drawing, with
the scan points it hides taken out, in :mod:`mcstn.geometry.occlusion`). It makes a
validation world of real points in which a parked car gets passed close by, which the
sequences themselves rarely show: the case the jump checks (design §3.6, §3.7) are for.

Frames: scan points and boxes in each scan's sensor frame (sensor at the origin); paths in
the first scan's frame ("world"), carried into each scan by its pose (scan -> first scan).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mcstn.geometry.boxes import as_boxes, bev_corners, boxes_to_box_frame, points_in_box
from mcstn.geometry.occlusion import SeenShape, boxes_beside

FRAME_PERIOD_S = 0.1  # 10 Hz scans


@dataclass(frozen=True)
class PassingSettings:
    """How a passer drives by (metres, m/s, frames of 0.1 s)."""

    gap: tuple[float, float] = (0.4, 1.2)  # side-to-side clearance to the parked car, U(lo, hi)
    speed: tuple[float, float] = (5.0, 9.0)  # U(lo, hi)
    first_frame_clear_m: float = 8.0  # BEV centre distance at the tracklet's first frame
    reach_m: float = 30.0  # drawn only within this distance along the lane of the parked car
    clearance_m: float = 0.2  # the passer keeps this far from every labelled box (BEV)


def passing_path(
    parked: np.ndarray,
    sensor_xy: np.ndarray,
    frames: np.ndarray,
    shape: SeenShape,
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
        gap = rng.uniform(*cfg.gap)
        level = int(rng.choice(frames))
        lead = (frames[0] - level) * FRAME_PERIOD_S * speed  # along the lane, at the first frame
        first = boxes_beside(parked, shape.size, lead, gap, side)[0]
        if np.hypot(*(first[:2] - parked[:2])) < cfg.first_frame_clear_m:
            continue
        span = np.arange(frames[0], frames[-1] + 1)
        along = (span - level) * FRAME_PERIOD_S * speed
        near = np.abs(along) <= cfg.reach_m
        boxes = boxes_beside(parked, shape.size, along[near], gap, side, reverse=speed < 0)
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


__all__ = ["PassingSettings", "passing_path"]
