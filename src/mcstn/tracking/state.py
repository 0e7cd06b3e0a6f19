"""Per-tracklet tracking state and the network inputs built from it (design §1).

Everything here is numpy and model-agnostic: the network only ever sees points in the
canonical frame of a reference box (metres; x forward, y left, z up).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcstn.config import ModelConfig, TrackerConfig
from mcstn.errors import TrackerInputError
from mcstn.geometry import (
    CropSettings,
    as_boxes,
    crop_search_region,
    crop_template,
    points_in_box,
    sample_points,
)
from mcstn.geometry.crops import ScanWindow, tracking_window


def crop_settings(tracker_cfg: TrackerConfig, model_cfg: ModelConfig) -> CropSettings:
    """The crop numbers of design §1 as configured (the same as the training samples')."""
    from mcstn.samples.settings import crop_settings as configured_crops

    return configured_crops(tracker_cfg, model_cfg)


def check_points(points: np.ndarray) -> np.ndarray:
    """Validate a scan given to a tracker: (N, >=3) numeric; non-finite rows are dropped."""
    if not isinstance(points, np.ndarray):
        try:
            points = np.asarray(points)
        except Exception as exc:  # noqa: BLE001 - anything unconvertible is bad input
            raise TrackerInputError(f"points must be an (N, >=3) array: {exc}") from None
    if points.ndim != 2 or points.shape[1] < 3:
        raise TrackerInputError(f"points must have shape (N, >=3), got {points.shape}")
    if not np.issubdtype(points.dtype, np.number) or np.issubdtype(
        points.dtype, np.complexfloating
    ):
        raise TrackerInputError(f"points must be real numbers, got dtype {points.dtype}")
    xyz = points[:, :3]
    if not _all_finite(xyz):
        xyz = xyz[np.isfinite(xyz).all(axis=1)]
    return np.asarray(xyz, dtype=np.float32)


def _all_finite(xyz: np.ndarray) -> bool:
    """Whether every value of ``xyz`` (N, 3) is finite. Fast path: one BLAS pass (row sums);
    NaN and ±inf make a row sum non-finite, so a finite result proves all values finite; a
    non-finite one (also an overflow of huge finite values) falls back to the exact test."""
    if not np.issubdtype(xyz.dtype, np.floating):
        return True
    if xyz.dtype in (np.float32, np.float64) and len(xyz):
        with np.errstate(over="ignore", invalid="ignore"):
            if np.isfinite(xyz @ np.ones(3, dtype=xyz.dtype)).all():
                return True
    return bool(np.isfinite(xyz).all())


def check_box(box: np.ndarray) -> np.ndarray:
    """Validate an initial box (7,) = x, y, z, w, l, h, yaw: finite, positive size."""
    try:
        box = as_boxes(box)
    except (ValueError, TypeError) as exc:
        raise TrackerInputError(str(exc)) from None
    if box.shape != (7,):
        raise TrackerInputError(f"box must have shape (7,), got {box.shape}")
    if not np.isfinite(box).all():
        raise TrackerInputError(f"box has non-finite values: {box.tolist()}")
    if (box[3:6] <= 0).any():
        raise TrackerInputError(f"box size (w, l, h) must be positive, got {box[3:6].tolist()}")
    return box


def fewer_points_in_box(points: np.ndarray, box: np.ndarray, threshold: int) -> bool:
    """Whether ``box`` (7,) holds fewer than ``threshold`` of ``points`` (N, >=3); a threshold
    of 0 or less is off (False). The gate of the first-frame methods on the given box."""
    return threshold > 0 and int(points_in_box(points, box).sum()) < threshold


@dataclass
class TrackState:
    """What a tracker remembers about one object between frames (sensor frame, metres)."""

    first_box: np.ndarray  # (7,) the given first box; its size is kept for every prediction
    first_template: np.ndarray  # (M, 3) canonical points of the first box ×scale
    previous_box: np.ndarray  # (7,) last prediction
    previous_template: np.ndarray  # (K, 3) canonical points of the last prediction ×scale
    rng: np.random.Generator
    history: list[np.ndarray] = field(default_factory=list)  # every box so far, first included
    calibration: Any = None  # mcstn.tracking.calibration.Calibration, when calibrated
    timestamps: list[float] = field(default_factory=list)  # seconds, one per box; or empty
    head: Any = None  # the object's own V2B head (first-frame adaptation); None: the shared one
    # a RegistrationTracker following this object beside the network or alone (design §3.6)
    registration: Any = None
    network_follows: bool = True  # False: registration alone follows the object
    registration_compares: bool = False  # its box is weighed against the network's each frame
    refiner: Any = None  # a FirstScanRefiner moving the network's boxes (design §3.7), or None

    @property
    def velocity(self) -> np.ndarray:
        """Per-frame motion (x, y, z, yaw) of the last two boxes (zeros with one box)."""
        if len(self.history) < 2:
            return np.zeros(4)
        a, b = self.history[-2], self.history[-1]
        return np.array([b[0] - a[0], b[1] - a[1], b[2] - a[2], b[6] - a[6]])


def start_state(
    points: np.ndarray, box: np.ndarray, settings: CropSettings, rng: np.random.Generator
) -> TrackState:
    """State after the first frame: the first box is both the first and the previous box."""
    points, box = check_points(points), check_box(box)
    template = crop_template(points, box, settings)
    return TrackState(
        first_box=box.copy(),
        first_template=template,
        previous_box=box.copy(),
        previous_template=template,
        rng=rng,
        history=[box.copy()],
    )


@dataclass
class StepInputs:
    """Network inputs of one tracking step (canonical frame of ``reference_box``)."""

    template: np.ndarray  # (Nt, 3) float32
    search: np.ndarray  # (Ns, 3) float32
    reference_box: np.ndarray  # (7,)
    search_count: int  # points in the search region before sampling
    template_count: int
    no_points: bool  # search region had too few points (network saw all-zero points)
    window: ScanWindow | None = None  # scan rows around the reference box (for advance)
    timestamp: float | None = None  # seconds, of the scan (None: unknown)


def search_reference(
    state: TrackState, timestamp: float | None, frame_interval_s: float = 0.1
) -> np.ndarray:
    """The box the search region is centred on (design §3.4): the previous box, moved on by
    the constant-velocity prediction for the part of the gap since the last scan beyond one
    nominal frame ``frame_interval_s`` (the network follows one frame's motion itself). Only
    with timestamps on the last two boxes and this scan, and a gap over 1.5 frames."""
    previous = state.previous_box
    if timestamp is None or len(state.timestamps) < 2 or len(state.history) < 2:
        return previous
    gap = float(timestamp) - state.timestamps[-1]
    before = state.timestamps[-1] - state.timestamps[-2]
    if gap <= 1.5 * frame_interval_s or before <= 0:
        return previous
    velocity = (state.history[-1][:2] - state.history[-2][:2]) / before  # (2,) m/s
    reference = previous.copy()
    reference[:2] += velocity * (gap - frame_interval_s)
    return reference


def step_inputs(
    state: TrackState,
    points: np.ndarray,
    settings: CropSettings,
    model_cfg: ModelConfig,
    min_points: int = 3,
    timestamp: float | None = None,
    frame_interval_s: float = 0.1,
) -> StepInputs:
    """Crop and sample the search region around the previous prediction (moved on by the
    motion prior over a long gap, :func:`search_reference`) and the template (first-box crop
    + previous-prediction crop), per design §1."""
    reference = search_reference(state, timestamp, frame_interval_s)
    window = tracking_window(points, reference, settings)  # one pass over the full scan
    region = crop_search_region(points, reference, settings, window)
    template_points = np.concatenate([state.first_template, state.previous_template], 0)
    search, empty = sample_points(region, model_cfg.search_points, state.rng, min_points)
    template, _ = sample_points(template_points, model_cfg.template_points, state.rng, 3)
    return StepInputs(
        template=template,
        search=search,
        reference_box=reference,
        search_count=len(region),
        template_count=len(template_points),
        no_points=empty,
        window=window,
        timestamp=timestamp,
    )


def advance(
    state: TrackState,
    points: np.ndarray,
    new_box: np.ndarray,
    settings,
    window: ScanWindow | None = None,
    timestamp: float | None = None,
) -> None:
    """Record a prediction: it becomes the previous box and its crop the previous template.
    ``window``: the step's :class:`ScanWindow` of ``points`` (same crop, fewer points read);
    ``timestamp``: of the scan (seconds), kept while every scan so far had one."""
    new_box = np.asarray(new_box, dtype=np.float64).copy()
    new_box[3:6] = state.first_box[3:6]  # size fixed to the first box
    state.previous_box = new_box
    state.previous_template = crop_template(points, new_box, settings, window)
    state.history.append(new_box)
    if timestamp is not None and len(state.timestamps) == len(state.history) - 1:
        state.timestamps.append(float(timestamp))


def frames_since(state: TrackState, timestamp: float | None, frame_interval_s: float) -> float:
    """Nominal frames since the object's last box: 1 unless every scan so far had a time."""
    if timestamp is None or len(state.timestamps) != len(state.history):
        return 1.0
    return (float(timestamp) - state.timestamps[-1]) / frame_interval_s


def motion_deviation(
    state: TrackState, box: np.ndarray, timestamp: float | None, frame_interval_s: float
) -> float:
    """How far (metres, BEV, per nominal frame) ``box`` lies from the constant-velocity
    prediction of the last two boxes; 0 with fewer than two boxes."""
    if len(state.history) < 2:
        return 0.0
    a, b = state.history[-2], state.history[-1]
    frames = 1.0
    if timestamp is not None and len(state.timestamps) >= 2:
        before = state.timestamps[-1] - state.timestamps[-2]
        gap = float(timestamp) - state.timestamps[-1]
        frames = gap / before if before > 0 else 1.0
    predicted = b[:2] + (b[:2] - a[:2]) * frames
    return float(np.hypot(*(np.asarray(box[:2]) - predicted))) / max(frames, 1.0)
