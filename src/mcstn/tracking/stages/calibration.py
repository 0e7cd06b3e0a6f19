"""First-frame calibration (design §3.3): the network's systematic error on the very object it
is about to track, measured on the first scan, where the true box is known, and removed from
every later prediction.

At ``init`` the network runs once on a small batch built from the first scan alone: the
template is the given box's crop (first and previous template alike, as at the first tracking
step) and each search region is cut around a start box whose offset from the given box is
known: the given box itself and boxes displaced by the training sampler's first-candidate
offsets (:func:`mcstn.samples.pairs.draw_search_offset`). The error of each prediction is the
offset that moves the given box onto it, in the given box's frame; their mean is the bias.
Every later network box is moved back by the bias (in its own frame) before it becomes the
tracker's state, so the next step starts from the corrected box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.config import ModelConfig
from mcstn.geometry import CropSettings, apply_offset, crop_search_region
from mcstn.geometry.boxes import box_offset
from mcstn.samples.offsets import draw_search_offset
from mcstn.tracking.stages.base import NETWORK, Candidate, FirstScan, Stage, StepContext
from mcstn.tracking.state import StepInputs, TrackState, network_inputs


@dataclass(frozen=True)
class Calibration:
    """A constant error of the network in the box frame, removed from its predictions."""

    bias: np.ndarray  # (4,) dx (along), dy (across), dz (up) in metres, dyaw in radians
    starts: int  # network steps it was measured with

    def correct(self, boxes: np.ndarray) -> np.ndarray:
        """Boxes (..., 7) with the bias undone: the exact inverse of
        ``apply_offset(truth, bias)`` (yaw first, then the shift in the corrected frame)."""
        turned = np.array(boxes, dtype=np.float64)
        turned[..., 6] -= self.bias[3]
        return apply_offset(turned, np.concatenate([-self.bias[:3], [0.0]]))


def start_offsets(box: np.ndarray, count: int, sigma, rng: np.random.Generator) -> np.ndarray:
    """(count, 4) known start offsets (box frame, metres / radians): zero, then ``count - 1``
    draws of the training sampler's search offset with ``sigma`` = (x, y, z m, yaw °)."""
    offsets = np.zeros((count, 4))
    for k in range(1, count):
        offsets[k] = draw_search_offset(rng, box, sigma)
    return offsets


def calibration_inputs(
    state: TrackState,
    points: np.ndarray,
    settings: CropSettings,
    model_cfg: ModelConfig,
    offsets: np.ndarray,
    rng: np.random.Generator,
    min_points: int = 3,
) -> list[StepInputs]:
    """Network inputs on the first scan ``points`` from each start ``box + offset``, sampled
    from ``rng``; starts whose search region holds fewer than ``min_points`` points are left
    out."""
    box = state.first_box
    template_points = np.concatenate([state.first_template, state.previous_template], 0)
    inputs = []
    for reference in apply_offset(box, offsets):
        region = crop_search_region(points, reference, settings)
        if len(region) < min_points:
            continue
        inputs.append(
            network_inputs(region, template_points, reference, settings, model_cfg, rng, min_points)
        )
    return inputs


def fit_calibration(predicted: np.ndarray, truth: np.ndarray) -> Calibration | None:
    """The mean error of the predictions (K, 7) against the true box (7,), in its frame;
    None without predictions."""
    predicted = np.asarray(predicted, dtype=np.float64).reshape(-1, 7)
    if not len(predicted):
        return None
    errors = box_offset(predicted, np.broadcast_to(truth, predicted.shape))  # (K, 4)
    return Calibration(bias=errors.mean(axis=0), starts=len(predicted))


class CalibrationStage(Stage):
    """First-frame calibration (design §3.3): the network's mean error on the first scan,
    removed from each frame's network box. Objects with fewer than
    ``tracker.calibration.min_points`` first-box points are not calibrated."""

    name = "calibration"

    def __init__(self, calibration: Calibration) -> None:
        self.calibration = calibration

    @classmethod
    def start(cls, first: FirstScan) -> CalibrationStage | None:
        settings, state = first.tracker.calibration, first.state
        if settings.min_points > 0 and state.box_points < settings.min_points:
            return None
        rng = state.streams.stage(cls.name)
        sigma = np.asarray(first.cfg.samples.first_sigma, dtype=np.float64) * settings.spread
        offsets = start_offsets(first.box, settings.starts, sigma, rng)
        model_cfg, min_points = first.cfg.model, first.tracker.min_points
        inputs = calibration_inputs(
            state, first.points, first.settings, model_cfg, offsets, rng, min_points
        )
        if not inputs:
            return None
        clamp = state.streams.torch_generator(cls.name)  # legacy_clamp's noise
        boxes, _ = first.network.predict(inputs, [state.head] * len(inputs), clamp)
        calibration = fit_calibration(boxes, first.box)
        return None if calibration is None else cls(calibration)

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        if candidate.source != NETWORK:
            return candidate
        return candidate.replaced(box=self.calibration.correct(candidate.box))
