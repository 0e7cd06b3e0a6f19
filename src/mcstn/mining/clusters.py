"""Bird's-eye-view clusters: connected components of an occupancy grid, numpy only.

Coordinates are scan 0's sensor frame (x, y metres). A cell is occupied when it holds enough
points from enough different scans; 4-connected occupied cells form one cluster.
"""

from __future__ import annotations

import numpy as np


def grid_cells(xy: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """(flat cell index (N,), lower corner (2,) in cells, grid shape) of points (N, 2) m."""
    ij = np.floor(np.asarray(xy, dtype=np.float64) / cell).astype(np.int64)
    lo = ij.min(0) - 1
    ij -= lo
    shape = (int(ij[:, 0].max()) + 2, int(ij[:, 1].max()) + 2)
    return ij[:, 0] * shape[1] + ij[:, 1], lo, shape


def occupied_cells(
    flat: np.ndarray, scan: np.ndarray, n_cells: int, min_points: int, min_scans: int
) -> np.ndarray:
    """Boolean (n_cells,) of cells holding >= ``min_points`` points from >= ``min_scans``
    different scans (``flat`` cell and ``scan`` index per point)."""
    points = np.bincount(flat, minlength=n_cells)
    n_scans = int(scan.max()) + 1 if len(scan) else 1
    pairs = np.unique(flat.astype(np.int64) * n_scans + scan)
    scans = np.bincount(pairs // n_scans, minlength=n_cells)
    return (points >= min_points) & (scans >= min_scans)


def connected_components(mask: np.ndarray) -> np.ndarray:
    """Labels (same shape as the 2D ``mask``) of its 4-connected components: -1 outside the
    mask, 0..K-1 inside (numbered in order of their first cell). Min-label propagation over
    the edges with pointer jumping."""
    shape = mask.shape
    cells = np.flatnonzero(mask.ravel())
    out = np.full(mask.size, -1, dtype=np.int64)
    if not len(cells):
        return out.reshape(shape)
    index = np.full(mask.size, -1, dtype=np.int64)
    index[cells] = np.arange(len(cells))
    edges = []
    right = (cells % shape[1]) < shape[1] - 1
    for step, ok in ((1, right), (shape[1], cells < mask.size - shape[1])):
        a = cells[ok]
        b = a + step
        linked = index[b] >= 0
        edges.append(np.stack([index[a[linked]], index[b[linked]]]))
    a, b = np.concatenate(edges, axis=1)
    label = np.arange(len(cells))
    while True:
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        while True:  # pointer jumping: every label points at its root
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, label):
            break
        label = new
    _, dense = np.unique(label, return_inverse=True)
    out[cells] = dense
    return out.reshape(shape)


class PointIndex:
    """Points (N, 2) m sorted by grid cell, for fast window queries (:meth:`window`)."""

    def __init__(self, xy: np.ndarray, cell: float) -> None:
        self.cell = float(cell)
        self.flat, self.lo, self.shape = grid_cells(xy, cell)
        self.order = np.argsort(self.flat, kind="stable")
        self.sorted = self.flat[self.order]

    def window(self, x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
        """Indices of the points whose cell meets the window [x0, x1] x [y0, y1] (m)."""
        i0, j0 = np.floor(np.array([x0, y0]) / self.cell).astype(np.int64) - self.lo
        i1, j1 = np.floor(np.array([x1, y1]) / self.cell).astype(np.int64) - self.lo
        i0, i1 = max(int(i0), 0), min(int(i1), self.shape[0] - 1)
        j0, j1 = max(int(j0), 0), min(int(j1), self.shape[1] - 1)
        if i0 > i1 or j0 > j1:
            return np.zeros(0, dtype=np.int64)
        rows = np.arange(i0, i1 + 1) * self.shape[1]
        starts = np.searchsorted(self.sorted, rows + j0, side="left")
        ends = np.searchsorted(self.sorted, rows + j1, side="right")
        if not len(starts):
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([self.order[s:e] for s, e in zip(starts, ends)])


def _gap(position: np.ndarray, lo_keep: float, bin_size: float, gap_share: float) -> float | None:
    """The middle (m) of the emptiest ``bin_size`` bin of the positions (M,) at least
    ``lo_keep`` m inside both ends, when it holds at most ``gap_share`` of the median bin."""
    lo, hi = float(position.min()), float(position.max())
    if hi - lo < 2 * lo_keep + bin_size:
        return None
    edges = np.arange(lo, hi + bin_size, bin_size)
    counts = np.histogram(position, edges)[0]
    middle = (edges[:-1] + edges[1:]) / 2
    inner = (middle > lo + lo_keep) & (middle < hi - lo_keep)
    if not inner.any():
        return None
    typical = float(np.median(counts[counts > 0]))
    k = int(np.flatnonzero(inner)[np.argmin(counts[inner])])
    return float(middle[k]) if counts[k] <= gap_share * typical else None


def split_cluster(
    xy: np.ndarray,
    yaw_of,
    max_size: tuple[float, float] = (6.5, 2.6),
    min_part: float = 1.0,
    bin_size: float = 0.1,
    gap_share: float = 0.2,
    depth: int = 6,
    strict_share: float = 0.05,
) -> list[np.ndarray]:
    """Split a cluster's points (M, 2, m) at its emptiest gap along either axis of its
    rectangle (``yaw_of(xy)`` -> rad), recursively: neighbours parked bumper to bumper or side
    by side. Along an axis longer than its ``max_size`` (length, width) a gap holds at most
    ``gap_share`` of the median bin's points, otherwise at most ``strict_share``. Returns
    index arrays into ``xy`` (the whole cluster when there is no gap)."""
    idx = np.arange(len(xy))
    if depth <= 0 or len(xy) < 20:
        return [idx]
    yaw = yaw_of(xy)
    c, s = np.cos(yaw), np.sin(yaw)
    axes = np.stack([c * xy[:, 0] + s * xy[:, 1], -s * xy[:, 0] + c * xy[:, 1]], 1)
    extent = axes.max(0) - axes.min(0)
    order = np.argsort(-extent)  # the longer axis is the length
    for axis, limit in zip(order, max_size):
        share = gap_share if extent[axis] > limit else strict_share
        cut = _gap(axes[:, axis], min_part, bin_size, share)
        if cut is None:
            continue
        parts = []
        for side in (axes[:, axis] < cut, axes[:, axis] >= cut):
            sub = idx[side]
            args = (max_size, min_part, bin_size, gap_share, depth - 1, strict_share)
            parts += [sub[p] for p in split_cluster(xy[sub], yaw_of, *args)]
        return parts
    return [idx]
