"""The non-ground points of a posed sequence gathered in scan 0's sensor frame, and how well
the poses lay consecutive scans on each other.

Frames: each scan is read in its own sensor frame; ``poses[i]`` (4, 4) takes it into scan 0's
(x forward, y left, z up at scan 0, metres). Heights are above the local ground of the scan the
point came from (:mod:`mcstn.mining.ground`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mcstn.data.poses import transform_points
from mcstn.mining.ground import height_above_ground
from mcstn.mining.stillness import range_image

ALIGN_VOXEL = 0.2  # m, voxels of the alignment measure
ALIGN_RANGE = 30.0  # m, points used by the alignment measure (around the sensor)
_OFFSETS = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), -1).reshape(-1, 3)


@dataclass
class Accumulated:
    """Non-ground points of every scan in scan 0's frame: ``xyz`` (M, 3) float32 m,
    ``height`` (M,) m above the local ground, ``scan`` (M,) index of the scan. ``sensors``
    (T, 3) the sensor positions in scan 0's frame; ``alignment`` (T - 1,) the share of each
    scan's voxels that meet the previous scan's (:func:`alignment_share`)."""

    xyz: np.ndarray
    height: np.ndarray
    scan: np.ndarray
    sensors: np.ndarray
    alignment: np.ndarray
    points_per_scan: np.ndarray
    images: np.ndarray | None = None  # (T, N_AZ, N_EL) float16 range images, see stillness
    poses: np.ndarray | None = None  # (T, 4, 4) scan i's frame into scan 0's

    @property
    def n_scans(self) -> int:
        return len(self.sensors)


def _voxel_keys(xyz: np.ndarray, voxel: float) -> np.ndarray:
    """Sorted unique int64 keys of the voxels holding points (M, 3) (metres)."""
    ijk = np.floor(np.asarray(xyz) / voxel).astype(np.int64) + (1 << 20)
    return np.unique((ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2])


def alignment_share(previous: np.ndarray, current: np.ndarray) -> float:
    """Share of the voxel keys ``current`` (sorted unique) that lie next to (within one voxel
    of, 3 x 3 x 3) a key of ``previous``: about 0.9 for well-posed neighbouring scans."""
    if not len(current) or not len(previous):
        return 0.0
    shifts = (_OFFSETS[:, 0] << 42) + (_OFFSETS[:, 1] << 21) + _OFFSETS[:, 2]
    queries = current[:, None] + shifts[None, :]
    pos = np.clip(np.searchsorted(previous, queries), 0, len(previous) - 1)
    return float(np.mean(np.any(previous[pos] == queries, axis=1)))


def accumulate(
    scans: Sequence[Callable[[], np.ndarray]] | Sequence[np.ndarray],
    poses: np.ndarray,
    min_range: float = 2.5,
    max_range: float = 40.0,
    ground_band: float = 0.2,
    max_height: float = 3.5,
    progress: Callable[[int], None] | None = None,
) -> Accumulated:
    """Gather the points of ``scans`` (arrays (N, >=3) or callables returning them, each in
    its sensor frame) with heights above the ground in [``ground_band``, ``max_height``] m and
    horizontal range in [``min_range``, ``max_range``] m, moved by ``poses`` (T, 4, 4) into
    scan 0's frame. ``progress(i)`` after each scan. Each whole scan is also kept as a
    range image (:func:`~mcstn.mining.stillness.range_image`) for the stillness test."""
    xyz_parts, h_parts, scan_parts, shares, counts, images = [], [], [], [], [], []
    previous = None
    for i, scan in enumerate(scans):
        pts = np.asarray(scan() if callable(scan) else scan)[:, :3]
        images.append(range_image(pts))
        rng = np.hypot(pts[:, 0], pts[:, 1])
        pts = pts[(rng >= min_range) & (rng <= max_range)]
        height = height_above_ground(pts)
        keep = (height >= ground_band) & (height <= max_height)
        moved = transform_points(poses[i], pts[keep])
        near = np.hypot(pts[keep, 0], pts[keep, 1]) <= ALIGN_RANGE
        keys = _voxel_keys(moved[near], ALIGN_VOXEL)
        if previous is not None:
            shares.append(alignment_share(previous, keys))
        previous = keys
        xyz_parts.append(moved.astype(np.float32))
        h_parts.append(height[keep])
        scan_parts.append(np.full(len(moved), i, dtype=np.int32))
        counts.append(len(moved))
        if progress is not None:
            progress(i)
    return Accumulated(
        xyz=np.concatenate(xyz_parts) if xyz_parts else np.zeros((0, 3), np.float32),
        height=np.concatenate(h_parts) if h_parts else np.zeros(0, np.float32),
        scan=np.concatenate(scan_parts) if scan_parts else np.zeros(0, np.int32),
        sensors=np.asarray(poses)[: len(counts), :3, 3].copy(),
        alignment=np.asarray(shares, dtype=np.float64),
        points_per_scan=np.asarray(counts, dtype=np.int64),
        images=np.stack(images) if images else None,
        poses=np.asarray(poses, dtype=np.float64)[: len(counts)].copy(),
    )
