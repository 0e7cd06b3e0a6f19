"""A car driven past the object in a training pair's search scan (design §4.9): the case of a
passing vehicle taking the network's peak, which the mined real pairs rarely show.

With ``samples.passers`` > 0 (``real_pairs.passers`` for the real pairs), that share of the
samples has one of :class:`~mcstn.samples.settings.SampleSettings`' ``passer_shapes`` (a real
car as seen once) drawn into the current frame's scan beside the object, on the sensor's side,
0.3-1.2 m clear side to side, from 6 m behind it to 6 m ahead, the points it hides taken out
(:func:`mcstn.geometry.occlusion.with_shapes`). Template frames are left as they are.

Frames: the scan and boxes in the sensor frame of the scan (sensor at the origin).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mcstn.geometry.boxes import as_boxes, points_in_box
from mcstn.geometry.occlusion import (
    SeenShape,
    boxes_beside,
    sensor_in_box_frame,
    solid_points_in,
    with_shapes,
)

GAP_M = (0.3, 1.2)  # side-to-side clearance to the object, U(lo, hi)
ALONG_M = 6.0  # the passer's centre U(-ALONG_M, ALONG_M) along the object's length
BLOCKED_POINTS = 50  # more scan points than this inside the passer's box: a wall, try again


def passer_beside(box: np.ndarray, shape: SeenShape, rng: np.random.Generator) -> np.ndarray:
    """A passer's box (7,) beside ``box`` (7,) on the sensor's side, on its road, along its
    length or the other way round."""
    box = as_boxes(box)
    side = 1.0 if sensor_in_box_frame(box)[1] >= 0 else -1.0
    along = rng.uniform(-ALONG_M, ALONG_M)
    gap = rng.uniform(*GAP_M)
    reverse = rng.random() >= 0.5
    return boxes_beside(box, shape.size, along, gap, side, reverse)[0]


def with_passer_beside(
    scan: np.ndarray,
    box: np.ndarray,
    shapes: Sequence[SeenShape],
    rng: np.random.Generator,
    tries: int = 3,
) -> np.ndarray:
    """``scan`` (N, >=3) with one of ``shapes`` drawn in beside ``box`` (7,), thinned by range
    where farther than it was seen, or the scan as it is when ``tries`` draws all
    land on something solid (more than ``BLOCKED_POINTS`` points above 0.3 m in the passer's
    box)."""
    shape = shapes[int(rng.integers(len(shapes)))]
    points = np.asarray(scan, dtype=np.float32)
    if points.shape[1] < 4:
        points = np.column_stack([points[:, :3], np.zeros(len(points), np.float32)])
    for _ in range(tries):
        passer = passer_beside(box, shape, rng)
        if solid_points_in(points, passer) <= BLOCKED_POINTS:
            return with_shapes(points, [(passer, shape)], rng)
    return points


def densest_views(dataset: Any, tracklets: Sequence[Any], count: int) -> tuple[SeenShape, ...]:
    """The seen shapes of the ``count`` tracklets (cars) with the most points in one box,
    looking at up to 8 evenly spread frames of each."""
    views = []
    for t in tracklets:
        picks = np.unique(np.linspace(0, len(t) - 1, min(8, len(t))).round().astype(int))
        held = [(int(points_in_box(dataset.load_points(t, i)[:, :3], t.boxes[i]).sum()), i)
                for i in picks]  # fmt: skip
        n, i = max(held)
        views.append((n, t, i))
    views.sort(key=lambda v: -v[0])
    return tuple(
        SeenShape.from_scan(dataset.load_points(t, i), t.boxes[i]) for _, t, i in views[:count]
    )


__all__ = ["densest_views", "passer_beside", "with_passer_beside"]
