"""Where a tree's labels put the road: the height of the ground beside each box above the box's
bottom (metres; negative: the road lies below the box, design §4.11). Datasets differ: the
road lies 0-6 cm below KITTI's boxes on its real scan, the mined and simulated boxes once
started 8 cm above it."""

from __future__ import annotations

import numpy as np

from mcstn.errors import ScanError
from mcstn.geometry.boxes import points_to_box_frame


def road_above_bottom(
    points: np.ndarray, box: np.ndarray, ring: float = 1.0, clear: float = 0.2
) -> float | None:
    """Median height (m) of the points beside ``box`` (7,) above its bottom: those in a ring
    ``ring`` metres wide, ``clear`` metres outside its footprint (its own side faces and
    mirrors left out), within 0.5 m of its bottom; None with fewer than 10."""
    local = points_to_box_frame(np.asarray(points)[:, :3], box)
    half = np.array([box[4], box[3]]) / 2 + clear
    reach = np.abs(local[:, :2])
    inside = np.all(reach < half, axis=1)
    near = np.all(reach < half + ring, axis=1) & ~inside
    height = local[:, 2] + box[5] / 2
    beside = near & (np.abs(height) < 0.5)
    return float(np.median(height[beside])) if beside.sum() >= 10 else None


def road_heights(dataset, steps: int = 4) -> tuple[np.ndarray, int]:
    """:func:`road_above_bottom` (m) at the true boxes of up to ``steps`` frames a tracklet of
    ``dataset`` (``tracklets``, ``load_points``), and the number of frames skipped because
    their scan could not be read (a labels-only tree with a few scans)."""
    heights, skipped = [], 0
    for tracklet in dataset.tracklets:
        for k in range(0, len(tracklet), max(1, len(tracklet) // steps)):
            try:
                points = dataset.load_points(tracklet, k)
            except ScanError:
                skipped += 1
                continue
            value = road_above_bottom(points, tracklet.boxes[k])
            if value is not None:
                heights.append(value)
    return np.asarray(heights), skipped
