"""Ground removal of one scan: a robust plane through the lowest point of each grid cell,
corrected cell by cell by the lowest points nearby (kerbs, gentle slopes).

Everything is in the scan's own sensor frame (x forward, y left, z up, metres). The result is
each point's height above the local ground, so that a point is ground when that height is
below a band (default 0.2 m).
"""

from __future__ import annotations

import numpy as np

CELL = 1.0  # m, grid cell of the local ground heights
PLANE_TRIM = (0.5, 0.3, 0.2)  # m, residual kept by each re-fit of the plane
LOCAL_TOL = 0.6  # m, a cell's lowest point this close to the plane corrects the plane there


def _cell_index(xy: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Integer cell coordinates (N, 2) from the grid's lower corner, and the grid's shape."""
    ij = np.floor(xy / cell).astype(np.int64)
    lo = ij.min(0)
    ij -= lo
    shape = (int(ij[:, 0].max()) + 1, int(ij[:, 1].max()) + 1)
    return ij, lo, shape


def fit_plane(xyz: np.ndarray, trims=PLANE_TRIM) -> np.ndarray:
    """Plane ``z = a x + b y + c`` (a, b, c) through points (M, 3), re-fitted on the points
    within each trim (m) of the previous fit; starts from the points near their median z."""
    pts = np.asarray(xyz, dtype=np.float64)
    keep = np.abs(pts[:, 2] - np.median(pts[:, 2])) < 1.0
    coef = np.array([0.0, 0.0, float(np.median(pts[:, 2]))])
    for trim in trims:
        if keep.sum() < 3:
            break
        a = np.column_stack([pts[keep, 0], pts[keep, 1], np.ones(int(keep.sum()))])
        coef = np.linalg.lstsq(a, pts[keep, 2], rcond=None)[0]
        resid = pts[:, 2] - (pts[:, 0] * coef[0] + pts[:, 1] * coef[1] + coef[2])
        keep = np.abs(resid) < trim
    return coef


def height_above_ground(points: np.ndarray, cell: float = CELL) -> np.ndarray:
    """Height (N,) float32 (m) of each point (N, >=3, sensor frame) above the local ground.

    The lowest point of every ``cell`` m cell gives a robust plane (:func:`fit_plane`); the
    local ground of a cell is the lowest of its 3 x 3 neighbourhood's lowest points that lie
    within ``LOCAL_TOL`` m of the plane, or the plane where there is none (under a car the
    cells beside it give the road)."""
    xyz = np.asarray(points, dtype=np.float64)[:, :3]
    if len(xyz) == 0:
        return np.zeros(0, dtype=np.float32)
    ij, lo, shape = _cell_index(xyz[:, :2], cell)
    flat = ij[:, 0] * shape[1] + ij[:, 1]
    low = np.full(shape[0] * shape[1], np.inf)
    np.minimum.at(low, flat, xyz[:, 2])
    occupied = np.flatnonzero(np.isfinite(low))
    centres = (np.column_stack(np.unravel_index(occupied, shape)) + lo + 0.5) * cell
    coef = fit_plane(np.column_stack([centres, low[occupied]]))
    gi, gj = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    plane = ((gi + lo[0] + 0.5) * cell) * coef[0] + ((gj + lo[1] + 0.5) * cell) * coef[1]
    plane = plane + coef[2]
    low = low.reshape(shape)
    near = np.where(np.abs(low - plane) < LOCAL_TOL, low, np.inf)
    padded = np.pad(near, 1, constant_values=np.inf)
    local = np.full(shape, np.inf)
    for di in range(3):
        for dj in range(3):
            local = np.minimum(local, padded[di : di + shape[0], dj : dj + shape[1]])
    local = np.where(np.isfinite(local), local, plane)
    height = xyz[:, 2] - local[ij[:, 0], ij[:, 1]]
    return (height - _surface_offset(flat, height, shape)).astype(np.float32)


def _surface_offset(flat: np.ndarray, height: np.ndarray, shape, band: float = 0.15):
    """Per point, the mean height (m) of its cell's ground points (height < ``band``) above
    the lowest ones: the lowest point lies below the road by the sensor's noise, the mean
    does not."""
    near = height < band
    n = shape[0] * shape[1]
    sums = np.bincount(flat[near], height[near], minlength=n)
    counts = np.bincount(flat[near], minlength=n)
    offset = np.where(counts >= 3, sums / np.maximum(counts, 1), 0.0)
    return offset[flat]
