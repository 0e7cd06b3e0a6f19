"""One-pass-evaluation Success and Precision (design §7), as the field's common code computes them.

* Success: fraction of frames with IoU >= t for t = 0, 0.05, …, 1 (21 points); area under
  that curve by the trapezoid rule × 100 (the t range is [0, 1], so no further division).
* Precision: fraction of frames with centre distance <= d for d = 0, 0.1, …, 2 m (21 points);
  trapezoid area × 100 / 2 (divided by the 2 m range).

Empty input gives (0.0, 0.0), never NaN. A NaN IoU or distance counts as a failed frame.
"""

from __future__ import annotations

import numpy as np

SUCCESS_THRESHOLDS = np.linspace(0.0, 1.0, 21)  # IoU thresholds
PRECISION_THRESHOLDS = np.linspace(0.0, 2.0, 21)  # metres
MAX_OVERLAP = 1.0
MAX_DISTANCE = 2.0  # metres


def _trapezoid(y: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum((y[1:] + y[:-1]) * np.diff(x)) / 2.0)


def success_curve(ious: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(thresholds (21,), fraction of frames with IoU >= threshold (21,)); zeros if empty."""
    ious = np.asarray(ious, dtype=np.float64).reshape(-1)
    if ious.size == 0:
        return SUCCESS_THRESHOLDS.copy(), np.zeros_like(SUCCESS_THRESHOLDS)
    frac = (ious[None, :] >= SUCCESS_THRESHOLDS[:, None]).mean(axis=1)
    return SUCCESS_THRESHOLDS.copy(), frac


def precision_curve(distances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(thresholds (21,) m, fraction of frames with distance <= threshold (21,)); zeros if empty."""
    distances = np.asarray(distances, dtype=np.float64).reshape(-1)
    if distances.size == 0:
        return PRECISION_THRESHOLDS.copy(), np.zeros_like(PRECISION_THRESHOLDS)
    frac = (distances[None, :] <= PRECISION_THRESHOLDS[:, None]).mean(axis=1)
    return PRECISION_THRESHOLDS.copy(), frac


def success(ious: np.ndarray) -> float:
    """Success (0–100) of the pooled per-frame 3D IoUs."""
    x, y = success_curve(ious)
    return _trapezoid(y, x) * 100.0 / MAX_OVERLAP


def precision(distances: np.ndarray) -> float:
    """Precision (0–100) of the pooled per-frame centre distances (metres)."""
    x, y = precision_curve(distances)
    return _trapezoid(y, x) * 100.0 / MAX_DISTANCE


def success_precision(ious: np.ndarray, distances: np.ndarray) -> tuple[float, float]:
    """(Success, Precision), both 0–100, of pooled frames; (0.0, 0.0) for empty input."""
    ious = np.asarray(ious, dtype=np.float64).reshape(-1)
    distances = np.asarray(distances, dtype=np.float64).reshape(-1)
    if ious.shape != distances.shape:
        raise ValueError(f"need one IoU per distance, got {ious.shape} and {distances.shape}")
    return success(ious), precision(distances)


__all__ = [
    "MAX_DISTANCE",
    "MAX_OVERLAP",
    "PRECISION_THRESHOLDS",
    "SUCCESS_THRESHOLDS",
    "precision",
    "precision_curve",
    "success",
    "success_curve",
    "success_precision",
]
