"""The search-region and template crops of design §1, and point sampling.

All crops return points in the canonical frame of their reference box (metres): x forward
(length), y left (width), z up. Every crop is additionally capped by the fixed cube
|x| < 4.8, |y| < 4.8, |z| < 2.4 m that the pillar grid covers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.geometry.boxes import as_boxes, box_half_extent, points_to_box_frame

DEFAULT_CUBE = (4.8, 4.8, 2.4)  # metres, half-extents of the network's input cube


@dataclass(frozen=True)
class CropSettings:
    """Numbers of design §1 (metres). ``cube`` are half-extents of the input cube."""

    scale: float = 1.25
    search_margin_xy: float = 2.0
    search_margin_z: float = 1.0
    cube: tuple[float, float, float] = DEFAULT_CUBE
    # metres; > 0: size normalisation (design §1.1): each crop is the crop of a scene scaled
    # about its box's centre by reference_length / the box's length (0: off, the paper)
    reference_length: float = 0.0
    # size normalisation scales the height too (True, as stage 2b-3 trained) or leaves it in
    # the scan's metres (False: design §1.1)
    scale_height: bool = True
    # metres; > 0: the height is scaled by reference_height / the box's height instead, every
    # box seen this tall (design §1.1)
    reference_height: float = 0.0
    # metres; > 0 with scale_height False: a box taller than this is seen this tall (§1.1)
    max_height: float = 0.0


def size_factor(box: np.ndarray, settings: CropSettings = CropSettings()) -> float:
    """How much larger than in the scan ``box`` (7,) and its points are in what the network
    sees (design §1.1): ``reference_length / l``; 1 where size normalisation is off."""
    if settings.reference_length <= 0:
        return 1.0
    return float(settings.reference_length) / float(as_boxes(box)[4])


def size_scales(box: np.ndarray, settings: CropSettings = CropSettings()) -> np.ndarray:
    """(3,) how much larger than in the scan ``box`` (7,) and its points are along its
    canonical axes (length, width, up) in what the network sees (design §1.1):
    :func:`size_factor` on all three, on the two horizontal ones only where
    ``settings.scale_height`` is False (then up by ``max_height`` / the box's height for a box
    taller than a set ``max_height``), and up by ``reference_height`` / the box's height where
    that is set."""
    factor = size_factor(box, settings)
    height = float(as_boxes(box)[5])
    if settings.reference_height > 0:
        up = float(settings.reference_height) / height
    elif settings.scale_height:
        up = factor
    elif settings.reference_length > 0 and 0 < settings.max_height < height:
        up = float(settings.max_height) / height
    else:
        up = 1.0
    return np.array([factor, factor, up])


def _seen(points: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Canonical-frame points (M, 3) as the network sees them (scaled by ``scales`` (3,))."""
    if np.all(scales == 1.0):
        return points
    return (points * scales.astype(points.dtype)).astype(points.dtype)


_WINDOW_MARGIN = 1e-3  # metres between a prefilter region and a window edge (>> rounding)


@dataclass(frozen=True)
class ScanWindow:
    """The scan points strictly inside the sensor-frame box ``lo < xyz < hi`` (axis-aligned),
    in scan order, held as contiguous coordinate rows. A crop whose prefilter region lies
    inside the window reads the window instead of the full scan and returns exactly the same
    points (same points, same order, same arithmetic per point); any other crop falls back to
    the full scan."""

    columns: np.ndarray  # (3, K) x, y, z of the window's points (metres, sensor frame)
    lo: np.ndarray  # (3,) float64
    hi: np.ndarray  # (3,) float64

    def __len__(self) -> int:
        return self.columns.shape[1]

    def covers(self, lo: np.ndarray, hi: np.ndarray) -> bool:
        margin = _WINDOW_MARGIN + 1e-9 * float(np.abs(lo).max(initial=0) + np.abs(hi).max())
        return bool(np.all(self.lo <= lo - margin) and np.all(hi + margin <= self.hi))


def _float32_bounds(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float32 bounds no tighter than (lo, hi)."""
    lo32 = lo.astype(np.float32)
    hi32 = hi.astype(np.float32)
    lo32 = np.where(lo32.astype(np.float64) > lo, np.nextafter(lo32, np.float32(-np.inf)), lo32)
    hi32 = np.where(hi32.astype(np.float64) < hi, np.nextafter(hi32, np.float32(np.inf)), hi32)
    return lo32, hi32


def scan_window(points: np.ndarray, centre: np.ndarray, half: np.ndarray) -> ScanWindow:
    """The window of ``points`` (N, >=3) with |xyz − centre| < half per sensor axis (one pass
    over the scan on contiguous coordinate rows; the window may be slightly larger, never
    smaller)."""
    points = np.asarray(points)
    centre = np.asarray(centre, dtype=np.float64)[:3]
    lo, hi = centre - half, centre + half
    xyz = points[:, :3]
    if xyz.dtype == np.float32:
        lo, hi = _float32_bounds(lo, hi)  # compare in float32: no upcast of the scan
        cols = np.ascontiguousarray(xyz.T)  # (3, N): row-wise compares are ~10x faster
    else:
        cols = np.ascontiguousarray(xyz.T, dtype=np.float64)
    x = cols[0]
    index = np.flatnonzero((x > lo[0]) & (x < hi[0]))
    y, z = cols[1, index], cols[2, index]
    index = index[(y > lo[1]) & (y < hi[1]) & (z > lo[2]) & (z < hi[2])]
    return ScanWindow(cols[:, index], np.asarray(lo, np.float64), np.asarray(hi, np.float64))


def _prefilter_bounds(box: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sensor-frame box that :func:`_prefilter` selects from."""
    radius = float(np.hypot(half[0], half[1]))
    extent = np.array([radius, radius, float(half[2])])
    return box[:3] - extent, box[:3] + extent


def _prefilter(x: np.ndarray, y: np.ndarray, z: np.ndarray, box: np.ndarray, half: np.ndarray):
    """Cheap axis-aligned pre-selection in the sensor frame (a superset of the exact crop):
    the (M, 3) candidate points, in order, from the coordinate arrays x, y, z (N,)."""
    radius = float(np.hypot(half[0], half[1]))
    index = np.flatnonzero(np.abs(x - box[0]) < radius)  # most points fail here: test once
    keep = (np.abs(y[index] - box[1]) < radius) & (np.abs(z[index] - box[2]) < half[2])
    index = index[keep]
    return np.stack([x[index], y[index], z[index]], axis=1)


def crop_in_box_frame(
    points: np.ndarray,
    box: np.ndarray,
    half_extent: np.ndarray,
    window: ScanWindow | None = None,
) -> np.ndarray:
    """Points (N, >=3) of the sensor frame strictly inside the axis-aligned region
    |x|,|y|,|z| < ``half_extent`` of ``box``'s canonical frame; returned in that frame (M, 3).

    ``window``: a :class:`ScanWindow` of the same ``points``; used instead of the full scan
    when it covers the region (same result, fewer points to test, contiguous coordinates)."""
    box = as_boxes(box)
    half = np.asarray(half_extent, dtype=np.float64)
    if window is not None and window.covers(*_prefilter_bounds(box, half)):
        x, y, z = window.columns
    else:
        xyz = np.asarray(points)[:, :3]
        x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    local = points_to_box_frame(_prefilter(x, y, z, box, half), box)
    # = np.all(np.abs(local) < half, axis=1), without the slow reduction over a short axis
    inside = np.abs(local[:, 0]) < half[0]
    inside &= np.abs(local[:, 1]) < half[1]
    inside &= np.abs(local[:, 2]) < half[2]
    return local[inside]


def crop_box(
    points: np.ndarray,
    box: np.ndarray,
    scale: float = 1.0,
    margin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    clearance: float | None = None,
    window: ScanWindow | None = None,
) -> np.ndarray:
    """The points (M, 3) of ``points`` (N, >=3, sensor frame) strictly inside ``box`` ×``scale``
    grown by ``margin`` = (mx, my, mz) metres per side, in the box's canonical frame: the one
    point-in-box crop of the trackers (first-box counts, object points, ICP targets, the
    Kalman gate). ``clearance``: only points higher than this many metres above the box's
    bottom (the road cut off). ``window``: a :class:`ScanWindow` of the same ``points``."""
    box = as_boxes(box)
    local = crop_in_box_frame(points, box, box_half_extent(box, scale, margin), window)
    if clearance is None:
        return local
    return local[local[:, 2] > -box[5] / 2 + clearance]


def count_in_box(points: np.ndarray, box: np.ndarray) -> int:
    """How many of ``points`` (N, >=3) lie strictly inside ``box`` (7,)."""
    return len(crop_box(points, box))


def search_half_extent(box: np.ndarray, settings: CropSettings = CropSettings()) -> np.ndarray:
    """Half-extents (3,) of the search region around ``box`` in its canonical frame (metres of
    the scan)."""
    box = as_boxes(box)
    scales = size_scales(box, settings)  # the margins and the cube are the network's metres
    half = scales * np.array([box[4], box[3], box[5]]) * settings.scale / 2 + np.array(
        [settings.search_margin_xy, settings.search_margin_xy, settings.search_margin_z]
    )
    return np.minimum(half, np.asarray(settings.cube)) / scales


def template_half_extent(box: np.ndarray, settings: CropSettings = CropSettings()) -> np.ndarray:
    """Half-extents (3,) of the template crop of ``box`` (box ×scale, capped by the cube; metres
    of the scan)."""
    box = as_boxes(box)
    half = np.array([box[4], box[3], box[5]]) * settings.scale / 2
    return np.minimum(half, np.asarray(settings.cube) / size_scales(box, settings))


def crop_search_region(
    points: np.ndarray,
    reference_box: np.ndarray,
    settings: CropSettings = CropSettings(),
    window: ScanWindow | None = None,
) -> np.ndarray:
    """Search region (M, 3): scan points around ``reference_box`` in its canonical frame, as
    the network sees them (design §1.1)."""
    half = search_half_extent(reference_box, settings)
    local = crop_in_box_frame(points, reference_box, half, window)
    return _seen(local, size_scales(reference_box, settings))


def crop_template(
    points: np.ndarray,
    box: np.ndarray,
    settings: CropSettings = CropSettings(),
    window: ScanWindow | None = None,
) -> np.ndarray:
    """Template part (M, 3): points inside ``box`` ×scale, in ``box``'s canonical frame, as the
    network sees them (design §1.1)."""
    local = crop_in_box_frame(points, box, template_half_extent(box, settings), window)
    return _seen(local, size_scales(box, settings))


def tracking_window(
    points: np.ndarray, reference_box: np.ndarray, settings: CropSettings = CropSettings()
) -> ScanWindow:
    """One window of the scan for a tracking step around ``reference_box``: it covers the
    search region's prefilter and the template crop of any new box whose centre stays within
    that region (+1 m), so both crops of the step read it instead of the full scan."""
    box = as_boxes(reference_box)
    lo, hi = _prefilter_bounds(box, search_half_extent(box, settings))
    t_lo, t_hi = _prefilter_bounds(box, template_half_extent(box, settings))
    reach = (hi - lo) / 2 + (t_hi - t_lo) / 2 + 1.0
    return scan_window(points, box[:3], reach)


def sample_points(
    points: np.ndarray, count: int, rng: np.random.Generator, min_points: int = 3
) -> tuple[np.ndarray, bool]:
    """Draw exactly ``count`` points uniformly with replacement -> ((count, 3) float32, empty).

    A region with fewer than ``min_points`` points (i.e. ≤ 2 by default) becomes all-zero
    points and ``empty`` is True, as in the release; the caller must flag such a frame.
    """
    points = np.asarray(points)
    if len(points) < min_points:
        return np.zeros((count, 3), dtype=np.float32), True
    index = rng.integers(0, len(points), size=count)
    return np.ascontiguousarray(points[index, :3], dtype=np.float32), False
