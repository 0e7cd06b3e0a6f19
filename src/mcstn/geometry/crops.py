"""The search-region and template crops of SPEC §1, and point sampling.

All crops return points in the canonical frame of their reference box (metres): x forward
(length), y left (width), z up. Every crop is additionally capped by the fixed cube
|x| < 4.8, |y| < 4.8, |z| < 2.4 m that the pillar grid covers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.geometry.boxes import as_boxes, points_to_box_frame

DEFAULT_CUBE = (4.8, 4.8, 2.4)  # metres, half-extents of the network's input cube


@dataclass(frozen=True)
class CropSettings:
    """Numbers of SPEC §1 (metres). ``cube`` are half-extents of the input cube."""

    scale: float = 1.25
    search_margin_xy: float = 2.0
    search_margin_z: float = 1.0
    cube: tuple[float, float, float] = DEFAULT_CUBE


def _prefilter(points: np.ndarray, box: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Cheap axis-aligned pre-selection in the sensor frame (a superset of the exact crop)."""
    radius = float(np.hypot(half[0], half[1]))
    xyz = points[:, :3]
    keep = (
        (np.abs(xyz[:, 0] - box[0]) < radius)
        & (np.abs(xyz[:, 1] - box[1]) < radius)
        & (np.abs(xyz[:, 2] - box[2]) < half[2])
    )
    return points[keep]


def crop_in_box_frame(points: np.ndarray, box: np.ndarray, half_extent: np.ndarray) -> np.ndarray:
    """Points (N, >=3) of the sensor frame strictly inside the axis-aligned region
    |x|,|y|,|z| < ``half_extent`` of ``box``'s canonical frame; returned in that frame (M, 3)."""
    box = as_boxes(box)
    half = np.asarray(half_extent, dtype=np.float64)
    candidates = _prefilter(np.asarray(points), box, half)
    local = points_to_box_frame(candidates, box)
    return local[np.all(np.abs(local) < half, axis=1)]


def search_half_extent(box: np.ndarray, settings: CropSettings = CropSettings()) -> np.ndarray:
    """Half-extents (3,) of the search region around ``box`` in its canonical frame (metres)."""
    box = as_boxes(box)
    half = np.array(
        [
            box[4] * settings.scale / 2 + settings.search_margin_xy,
            box[3] * settings.scale / 2 + settings.search_margin_xy,
            box[5] * settings.scale / 2 + settings.search_margin_z,
        ]
    )
    return np.minimum(half, np.asarray(settings.cube))


def template_half_extent(box: np.ndarray, settings: CropSettings = CropSettings()) -> np.ndarray:
    """Half-extents (3,) of the template crop of ``box`` (box ×scale, capped by the cube)."""
    box = as_boxes(box)
    half = np.array([box[4], box[3], box[5]]) * settings.scale / 2
    return np.minimum(half, np.asarray(settings.cube))


def crop_search_region(
    points: np.ndarray, reference_box: np.ndarray, settings: CropSettings = CropSettings()
) -> np.ndarray:
    """Search region (M, 3): scan points around ``reference_box`` in its canonical frame."""
    return crop_in_box_frame(points, reference_box, search_half_extent(reference_box, settings))


def crop_template(
    points: np.ndarray, box: np.ndarray, settings: CropSettings = CropSettings()
) -> np.ndarray:
    """Template part (M, 3): points inside ``box`` ×scale, in ``box``'s canonical frame."""
    return crop_in_box_frame(points, box, template_half_extent(box, settings))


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
