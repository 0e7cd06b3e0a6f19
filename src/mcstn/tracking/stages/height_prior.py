"""The height prior (design §3.9): road users do not fly.

Between two scans an object's box may rise or fall by at most ``tracker.height_prior.step_m``
per nominal frame plus ``tracker.height_prior.grade`` times how far it moved over the ground.
The network's height is its least certain output where an object shows few points (a
pedestrian seen only from the shoulders up, a car behind a parked one): unchecked, its box
climbs by tens of centimetres a frame, and the next search region and template climb with it.
Roads rise slowly, so a small step and a road's grade bound the true motion.
"""

from __future__ import annotations

import numpy as np

from mcstn.tracking.stages.base import FALLBACK, Candidate, FirstScan, Stage, StepContext


def limit_climb(
    box: np.ndarray, previous: np.ndarray, step_m: float, grade: float, frames: float = 1.0
) -> np.ndarray:
    """``box`` (7,) with its height change from ``previous`` (7,) bounded by ``step_m`` per
    frame (``frames`` since the previous box) plus ``grade`` times the ground distance moved
    (metres, sensor frame)."""
    moved = float(np.hypot(box[0] - previous[0], box[1] - previous[1]))
    limit = step_m * max(frames, 1.0) + grade * moved
    climb = float(box[2] - previous[2])
    if abs(climb) <= limit:
        return box
    box = np.array(box, dtype=np.float64, copy=True)
    box[2] = previous[2] + np.copysign(limit, climb)
    return box


class HeightPriorStage(Stage):
    """The height prior (design §3.9) on every box but a fallback's: the height change from the
    last box bounded by ``step_m`` per elapsed frame plus ``grade`` times the ground distance."""

    name = "height_prior"

    def __init__(self, step_m: float, grade: float) -> None:
        self.step_m, self.grade = step_m, grade

    @classmethod
    def start(cls, first: FirstScan) -> HeightPriorStage:
        prior = first.tracker.height_prior
        return cls(prior.step_m, prior.grade)

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        if candidate.source == FALLBACK:
            return candidate
        box = limit_climb(
            candidate.box, context.previous_box, self.step_m, self.grade, context.elapsed
        )
        return candidate if box is candidate.box else candidate.replaced(box=box)
