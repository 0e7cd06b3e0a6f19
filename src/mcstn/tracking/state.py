"""Per-object tracking state and the network inputs built from it (design §1, §3.2).

Everything here is numpy and model-agnostic: the network only ever sees points in the
canonical frame of a reference box (metres; x forward, y left, z up).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcstn.config import ModelConfig, TrackerConfig
from mcstn.data.poses import not_a_rotation
from mcstn.errors import TrackerInputError
from mcstn.geometry import (
    CropSettings,
    as_boxes,
    count_in_box,
    crop_search_region,
    crop_template,
    sample_points,
    size_scales,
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


def check_pose(pose) -> np.ndarray | None:
    """Validate a scan's sensor pose: None, or a finite (4, 4) (or (3, 4)) rigid transform
    (metres) -> (4, 4) float64."""
    if pose is None:
        return None
    try:
        matrix = np.asarray(pose, dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise TrackerInputError(f"pose must be a (4, 4) matrix: {exc}") from None
    if matrix.shape not in ((4, 4), (3, 4)):
        raise TrackerInputError(f"pose must have shape (4, 4) or (3, 4), got {matrix.shape}")
    if not np.isfinite(matrix).all():
        raise TrackerInputError("pose has non-finite values")
    if not_a_rotation(matrix[:3, :3]) is not None:
        raise TrackerInputError("pose's 3x3 part is not a rotation")
    out = np.eye(4)
    out[:3] = matrix[:3]
    return out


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


@dataclass
class TrackState:
    """What the tracker remembers about one object between frames (sensor frame, metres)."""

    first_box: np.ndarray  # (7,) the given first box; its size is kept for every prediction
    first_template: np.ndarray  # (M, 3) canonical points of the first box ×scale, as seen (§1.1)
    previous_box: np.ndarray  # (7,) last prediction
    previous_template: np.ndarray  # (K, 3) the same of the last prediction
    rng: np.random.Generator  # the network's point sampling (the object's own generator)
    box_points: int  # first-scan points strictly inside the given box (every gate reads it)
    history: list[np.ndarray] = field(default_factory=list)  # every box so far, first included
    timestamps: list[float | None] = field(default_factory=list)  # seconds, one per box
    # (4, 4) each box's scan pose (into the scene's first scan's frame; None: unknown)
    poses: list[np.ndarray | None] = field(default_factory=list)
    streams: Any = None  # mcstn.tracking.streams.ObjectStreams: one random stream per stage
    stages: list = field(default_factory=list)  # the object's started stages, design §3.2 order
    head: Any = None  # the object's own V2B head (first-frame adaptation); None: the shared one
    network_follows: bool = True  # False: a stage follows the object instead (§3.6)
    clamp_generator: Any = None  # torch.Generator of model.legacy_clamp's noise (per object)

    def stage(self, name: str):
        """The object's started stage called ``name``, or None."""
        return next((stage for stage in self.stages if stage.name == name), None)


def start_state(
    points: np.ndarray,
    box: np.ndarray,
    settings: CropSettings,
    rng: np.random.Generator,
    timestamp: float | None = None,
    pose: np.ndarray | None = None,
) -> TrackState:
    """State after the first frame: the first box is both the first and the previous box.
    ``points`` and ``box`` are checked (:func:`check_points`, :func:`check_box`);
    ``timestamp``: of the first scan (seconds, None: unknown); ``pose``: its sensor pose
    (:func:`check_pose`; None: unknown)."""
    points, box = check_points(points), check_box(box)
    template = crop_template(points, box, settings)
    return TrackState(
        first_box=box.copy(),
        first_template=template,
        previous_box=box.copy(),
        previous_template=template,
        rng=rng,
        box_points=count_in_box(points, box),
        history=[box.copy()],
        timestamps=[None if timestamp is None else float(timestamp)],
        poses=[check_pose(pose)],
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
    # how much larger the network sees the scene along length, width, up (§1.1); 1: off
    size_scales: tuple[float, float, float] = (1.0, 1.0, 1.0)


def network_inputs(
    region: np.ndarray,
    template_points: np.ndarray,
    reference: np.ndarray,
    settings: CropSettings,
    model_cfg: ModelConfig,
    rng: np.random.Generator,
    min_points: int = 3,
) -> StepInputs:
    """The network's inputs from a search region around ``reference`` and a template (their
    crops, as the network sees them): sampled to the model's point counts from ``rng``."""
    search, empty = sample_points(region, model_cfg.search_points, rng, min_points)
    template, _ = sample_points(template_points, model_cfg.template_points, rng, 3)
    return StepInputs(
        template=template,
        search=search,
        reference_box=reference,
        search_count=len(region),
        template_count=len(template_points),
        no_points=empty,
        size_scales=tuple(size_scales(reference, settings)),
    )


def step_inputs(
    state: TrackState,
    points: np.ndarray,
    reference: np.ndarray,
    settings: CropSettings,
    model_cfg: ModelConfig,
    min_points: int = 3,
) -> StepInputs:
    """Crop and sample the search region around ``reference`` (7,), the previous box or the
    motion prior's (:func:`mcstn.tracking.motion.search_reference`), and the template
    (first-box crop + previous-prediction crop), per design §1; draws from ``state.rng``."""
    window = tracking_window(points, reference, settings)  # one pass over the full scan
    region = crop_search_region(points, reference, settings, window)
    template_points = np.concatenate([state.first_template, state.previous_template], 0)
    inputs = network_inputs(
        region, template_points, reference, settings, model_cfg, state.rng, min_points
    )
    inputs.window = window
    return inputs


def advance(
    state: TrackState,
    points: np.ndarray,
    new_box: np.ndarray,
    settings,
    window: ScanWindow | None = None,
    timestamp: float | None = None,
    pose: np.ndarray | None = None,
) -> None:
    """Record the frame's final box: it becomes the previous box and its crop the previous
    template. ``window``: the step's :class:`ScanWindow` of ``points`` (same crop, fewer
    points read); ``timestamp``: of the scan (seconds, None: unknown); ``pose``: its sensor
    pose (checked, None: unknown)."""
    new_box = np.asarray(new_box, dtype=np.float64).copy()
    new_box[3:6] = state.first_box[3:6]  # size fixed to the first box
    state.previous_box = new_box
    state.previous_template = crop_template(points, new_box, settings, window)
    state.history.append(new_box)
    state.timestamps.append(None if timestamp is None else float(timestamp))
    state.poses.append(check_pose(pose))
