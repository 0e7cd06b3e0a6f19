"""Training samples of design §4: one (template, search) pair cut from a tracklet's frames.

A sample is built from three frames of one tracklet: the first frame 0, the previous annotated
frame i-1 and the current frame i (i >= 1). The current GT box moved by a random offset (in its
own canonical frame, :mod:`.offsets`) is the *reference box*: the search points are the search
region of that box (its canonical frame) and the target is the GT box expressed in that frame.
The template is the first-frame GT crop plus the previous-frame crop (each in its own box's
canonical frame).

Randomness: every sample draws from its own ``numpy.random.Generator`` seeded by
``SeedSequence([seed, stream, epoch, index])``, so a sample depends only on these four numbers
(not on worker count, order, or whether the crops come from the cache or the full scans).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from mcstn.geometry.boxes import apply_offset, boxes_to_box_frame
from mcstn.geometry.crops import (
    CropSettings,
    crop_search_region,
    crop_template,
    sample_points,
    size_scales,
)
from mcstn.samples.augment import (
    augment_points,
    draw_augmentation,
    shift_ground,
    thin_to_few,
    view_sample,
)
from mcstn.samples.distractors import with_passer_beside
from mcstn.samples.offsets import draw_previous_offset, draw_search_offset
from mcstn.samples.settings import SampleSettings

# ----------------------------------------------------------------------------- frame sources


class FrameSource(Protocol):
    """Points of one tracklet, frame by frame (position index into ``tracklet.frames``)."""

    boxes: np.ndarray  # (T, 7)

    def points(self, index: int) -> np.ndarray:  # (N, >=3) float32, sensor frame
        ...


class ScanFrames:
    """Frames read from the full scans of a dataset (no cache)."""

    def __init__(self, dataset: Any, tracklet: Any) -> None:
        self.dataset, self.tracklet = dataset, tracklet
        self.boxes = np.asarray(tracklet.boxes, dtype=np.float64)

    def points(self, index: int) -> np.ndarray:
        return self.dataset.load_points(self.tracklet, index)


# ----------------------------------------------------------------------------- one sample


@dataclass
class Sample:
    """One training pair. ``gt`` = (x, y, z m, yaw rad) of the GT in the search (reference
    box) frame; ``box_size`` = (w, l, h) m; ``reference`` = the shifted box (sensor frame)."""

    template: np.ndarray  # (template_points, 3) float32, template canonical frames
    search: np.ndarray  # (search_points, 3) float32, reference box canonical frame
    gt: np.ndarray  # (4,) float32
    box_size: np.ndarray  # (3,) float32
    reference: np.ndarray  # (7,) float64
    attempts: int


def shift_boxes(
    boxes: np.ndarray, rng: np.random.Generator, limit: float, limit_z: float = 0.0
) -> np.ndarray:
    """``boxes`` (T, 7) each moved by one draw (dl, dw) of U(-limit, limit) m along its own
    length and width axes and one draw dz of U(-limit_z, limit_z) m up or down (design §4.7):
    the object is rigid, so every frame's label keeps the same place on it, and only the
    template shows where that is. A limit of 0: no move and no draw along those axes (both
    0: the boxes themselves)."""
    if limit <= 0 and limit_z <= 0:
        return boxes
    out = boxes.copy()
    if limit > 0:
        dl, dw = rng.uniform(-limit, limit, size=2)
        cos, sin = np.cos(boxes[:, 6]), np.sin(boxes[:, 6])
        out[:, 0] += cos * dl - sin * dw
        out[:, 1] += sin * dl + cos * dw
    if limit_z > 0:
        out[:, 2] += rng.uniform(-limit_z, limit_z)
    return out


def pair_target(
    gt: np.ndarray, reference: np.ndarray, crop: CropSettings
) -> tuple[np.ndarray, np.ndarray]:
    """What a pair teaches: the box ``gt`` (7,) in ``reference``'s canonical frame as
    (x, y, z m, yaw rad) and its size (w, l, h m), both float32 and in the network's metres
    (x, y, z and the size scaled by the reference's size scales, design §1.1)."""
    local = boxes_to_box_frame(gt, reference)
    target = np.array([local[0], local[1], local[2], local[6]], dtype=np.float32)
    size = np.array([gt[3], gt[4], gt[5]], dtype=np.float32)
    scales = size_scales(reference, crop).astype(np.float32)  # along length, width, up
    target[:3] *= scales
    size *= scales[[1, 0, 2]]  # (w, l, h)
    return target, size


def make_sample(
    frames: FrameSource,
    index: int,
    candidate: int,
    rng: np.random.Generator,
    settings: SampleSettings,
) -> tuple[Sample | None, int]:
    """Build candidate ``candidate`` of annotated frame ``index`` -> (sample, attempts).
    Frame 0 (``samples.first_frame_samples``, the release) is its own previous frame.

    Redraws the offsets while the template or the search region has <= ``min_points`` points,
    at most ``max_redraws`` times; returns ``(None, attempts)`` when every draw failed.
    """
    if index < 0:
        raise ValueError(f"frame position must be >= 0, got {index}")
    cfg = settings.samples
    boxes = np.asarray(frames.boxes, dtype=np.float64)
    boxes = shift_boxes(boxes, rng, cfg.box_shift, cfg.box_shift_z)
    previous = max(index - 1, 0)
    gt, prev_gt, first_gt = boxes[index], boxes[previous], boxes[0]
    sigma = cfg.first_sigma if candidate == 0 else cfg.other_sigma
    scan, prev_scan = frames.points(index), frames.points(previous)
    if cfg.passers > 0 and settings.passer_shapes and rng.random() < cfg.passers:
        scan = with_passer_beside(scan, gt, settings.passer_shapes, rng)  # design §4.9
    first_part = crop_template(frames.points(0), first_gt, settings.crop)
    prev_part = crop_template(prev_scan, prev_gt, settings.crop) if candidate == 0 else None
    attempts = 0
    for _ in range(cfg.max_redraws + 1):
        attempts += 1
        reference = apply_offset(gt, draw_search_offset(rng, gt, sigma))
        search = crop_search_region(scan, reference, settings.crop)
        if candidate == 0:
            part = prev_part
        else:
            prev_box = apply_offset(prev_gt, draw_previous_offset(rng, cfg.previous_shift))
            part = crop_template(prev_scan, prev_box, settings.crop)
        n_template = len(first_part) + len(part)
        if len(search) <= cfg.min_points or n_template <= cfg.min_points:
            continue
        template = np.concatenate([first_part, part], axis=0)
        target, size = pair_target(gt, reference, settings.crop)
        if cfg.augment.enabled:
            aug = draw_augmentation(rng, cfg.augment)
            # the box bottoms: the GT's in the search frame, each crop's own in the template
            search = shift_ground(search, float(target[2] - size[2] / 2), aug.ground_dz)
            template = shift_ground(template, float(-size[2] / 2), aug.ground_dz)
            search = augment_points(search, aug.keep_search, aug, rng)
            template = augment_points(template, aug.keep_template, aug, rng)
            target[:3] *= aug.scale
            size *= aug.scale
            template, search, target = view_sample(template, search, target, aug)
        if cfg.sparse_search > 0 and rng.random() < cfg.sparse_search:
            search = thin_to_few(search, rng, cfg.min_points)  # design §4.10
        if cfg.sparse_template > 0 and rng.random() < cfg.sparse_template:
            template = thin_to_few(template, rng, cfg.min_points)
        search_xyz, _ = sample_points(search, settings.search_points, rng)
        template_xyz, _ = sample_points(template, settings.template_points, rng)
        return Sample(template_xyz, search_xyz, target, size, reference, attempts), attempts
    return None, attempts


def sample_rng(seed: int, stream: int, epoch: int, index: int) -> np.random.Generator:
    """The generator of one sample: a function of (seed, stream, epoch, index) only."""
    return np.random.default_rng(np.random.SeedSequence([seed, stream, epoch, index]))
