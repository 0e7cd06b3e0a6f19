"""The hold for objects still in the world (design §3.11).

The tracker works in each scan's sensor frame. Behind a moving sensor a parked car moves a
metre a frame in that frame, so nothing in the sensor frame tells that it stands still; the
scans' sensor poses do. Where the object's last boxes, carried into the current scan by the
poses, lie together (:func:`mcstn.tracking.motion.still_centre`, computed once by the
pipeline), the object stands still, and a box more than ``tracker.hold.hold_m`` from where it
stands (a passing car that took the network's peak, a fit dragged onto a wall) is put back
there (x, y only). Later stages start from the held box; the jump checks expect the object
where it stands (:class:`~mcstn.tracking.stages.base.StepContext`). Without poses, or for an
object that moves, the stage changes nothing.
"""

from __future__ import annotations

import numpy as np

from mcstn.geometry import normalize_angle
from mcstn.geometry.crops import crop_box
from mcstn.tracking.stages.base import Candidate, FirstScan, Stage, StepContext

STANDING_M = 0.3  # metres above a box's bottom: higher points stand there, lower are road


class HoldStage(Stage):
    """Put a box more than ``hold_m`` (metres, BEV) from where a still object stands back
    there; after ``max_held`` frames held in a row (0: never), let go until the object has
    moved (a car that drove off from rest)."""

    name = "hold"

    def __init__(
        self, hold_m: float, max_held: int = 0, empty_below: int = 0, yaw_rad: float = 0.0
    ) -> None:
        self.hold_m, self.max_held, self.empty_below = hold_m, max_held, empty_below
        self.yaw_rad = yaw_rad
        self.held_in_a_row = 0
        self.let_go = False  # True: released until the carried boxes spread (it moved)
        self._holding = False  # this frame's decision, counted at commit

    @classmethod
    def reads_poses(cls, tracker) -> bool:
        return True

    @classmethod
    def start(cls, first: FirstScan) -> HoldStage:
        hold = first.tracker.hold
        return cls(hold.hold_m, hold.max_held, hold.empty_below, hold.yaw_rad)

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        still = context.still_centre
        self._holding = False
        if still is None or self.let_go:
            return candidate
        box = np.array(candidate.box, dtype=np.float64)
        moved = float(np.hypot(*(box[:2] - still))) > self.hold_m
        if moved:
            box[:2] = still
        yaw = context.still_yaw
        turned = (
            self.yaw_rad > 0
            and yaw is not None
            and abs(float(normalize_angle(box[6] - yaw))) > self.yaw_rad
        )
        if turned:
            box[6] = yaw
        if not (moved or turned):
            return candidate
        if self.empty_below and self._standing(box, context) < self.empty_below:
            return candidate  # nothing stands where it stood: it has left
        self._holding = True
        return candidate.replaced(box=box)

    @staticmethod
    def _standing(box: np.ndarray, context: StepContext) -> int:
        """Points of the scan inside ``box`` higher than 0.3 m above its bottom."""
        return len(crop_box(context.points, box, clearance=STANDING_M, window=context.window))

    def commit(self, box: np.ndarray, context: StepContext) -> None:
        if context.still_centre is None:  # the object moves (or no poses): the hold may serve
            self.let_go = False
        self.held_in_a_row = self.held_in_a_row + 1 if self._holding else 0
        if self.max_held and self.held_in_a_row >= self.max_held:
            self.let_go, self.held_in_a_row = True, 0

    def restart_from(self, box: np.ndarray) -> None:
        self.held_in_a_row, self.let_go = 0, False
