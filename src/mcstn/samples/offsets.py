"""The random offsets of design §4 that jitter a training sample's boxes (metres, radians).

The search offset moves the current GT box to the *reference box* the search region is cut
around; the previous offset moves the previous-frame box of candidates 1.. before its
template crop. Both are drawn in the box's own canonical frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mcstn.geometry.boxes import as_boxes


def max_search_shift(box: np.ndarray) -> np.ndarray:
    """Largest |dx|, |dy|, |dz| (metres) a search offset can have for ``box`` after the
    replacement rule: max(min(l, 2), 1), max(min(w, 2), 1), max(min(h, 0.5), 0.5)."""
    box = as_boxes(box)
    return np.array(
        [max(min(box[4], 2.0), 1.0), max(min(box[3], 2.0), 1.0), max(min(box[5], 0.5), 0.5)]
    )


def draw_search_offset(
    rng: np.random.Generator, box: np.ndarray, sigma: Sequence[float]
) -> np.ndarray:
    """Offset (4,) = (dx, dy, dz m, dyaw rad) in ``box``'s canonical frame: Gaussian with
    ``sigma`` = (x, y, z m, yaw °); a component with |x| > min(l, 2), |y| > min(w, 2) or
    |z| > min(h, 0.5) is replaced by U(±1), U(±1), U(±0.5) m respectively (as the release)."""
    box = as_boxes(box)
    sigma = np.asarray(sigma, dtype=np.float64)
    draw = rng.normal(0.0, 1.0, size=4) * sigma
    limits = (min(box[4], 2.0), min(box[3], 2.0), min(box[5], 0.5))
    replacement = (1.0, 1.0, 0.5)
    for k in range(3):
        if abs(draw[k]) > limits[k]:
            draw[k] = rng.uniform(-replacement[k], replacement[k])
    draw[3] = np.deg2rad(draw[3])
    return draw


def draw_previous_offset(rng: np.random.Generator, shift: Sequence[float]) -> np.ndarray:
    """Offset (4,) of the previous box for candidates 1..: U(±shift[0] m) in x, y, z and
    U(±shift[1] °) yaw (returned in radians)."""
    m, deg = float(shift[0]), float(shift[1])
    out = np.empty(4)
    out[:3] = rng.uniform(-m, m, size=3)
    out[3] = np.deg2rad(rng.uniform(-deg, deg))
    return out
