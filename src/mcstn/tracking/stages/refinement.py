"""Refinement by the first scan's points (design §3.7): the given box's own points, a real and
exactly labelled view of the object, laid onto each new scan by ICP from the network's box.

The first scan's object points never change, so unlike frame-to-frame registration
(:mod:`mcstn.tracking.registration_tracker`) an error made once is not carried on: every
frame is aligned to the labelled first view. The network finds the object; the refinement
only moves its box when the aligned first-scan points fit the scan clearly better there
(more of them within the ICP's final gate of a scan point) and the move stays small.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mcstn.geometry import apply_offset, box_offset, boxes_from_box_frame, crop_box
from mcstn.tracking.registration import IcpSettings, fits_of_poses, register_points, voxel_thin
from mcstn.tracking.stages.base import NETWORK, Candidate, FirstScan, Stage, StepContext


@dataclass(frozen=True)
class RefinementSettings:
    """Crops and the acceptance test of :class:`FirstScanRefiner` (metres, radians)."""

    object_margin: float = 0.15  # the given box grown by this per side: the object's points
    ground_clearance: float = 0.25  # points lower than this above the box bottom are road
    object_voxel: float = 0.1  # one object point per cell
    max_object_points: int = 400
    search_margin: float = 0.6  # the scan points around the network's box, per side (x, y)
    scan_voxel: float = 0.1
    min_points: int = 10  # fewer object or scan points: the box stays as it is
    max_shift: float = 0.6  # m, a larger move is refused (the ICP slid)
    max_turn: float = 0.35  # rad, likewise
    fit_margin: int = 0  # the refined box must fit more than this many more object points
    icp: IcpSettings = field(
        default_factory=lambda: IcpSettings(
            gate_start=0.5, gate_end=0.2, gate_decay=0.7, max_iterations=12, tolerance=1e-3
        )
    )


class FirstScanRefiner:
    """The object's first-scan points (box frame) and the ICP that lays them onto a scan."""

    def __init__(self, points: np.ndarray, box: np.ndarray, settings: RefinementSettings):
        self.settings = settings
        self.object_points = self._object_points(points, box)  # (M, 3) box frame

    def _crop(self, points, box: np.ndarray, margin_xy: float, window=None) -> np.ndarray:
        s = self.settings
        margin = (margin_xy, margin_xy, s.object_margin)
        return crop_box(points, box, margin=margin, clearance=s.ground_clearance, window=window)

    def _object_points(self, points: np.ndarray, box: np.ndarray) -> np.ndarray:
        s = self.settings
        local = voxel_thin(self._crop(points, box, s.object_margin), s.object_voxel)
        if len(local) > s.max_object_points:  # an even stride: no random draw
            keep = np.linspace(0, len(local) - 1, s.max_object_points).round().astype(int)
            local = local[keep]
        return local

    @property
    def usable(self) -> bool:
        return len(self.object_points) >= self.settings.min_points

    def refine(
        self, points: np.ndarray, box: np.ndarray, window=None, starts: np.ndarray | None = None
    ) -> np.ndarray:
        """``box`` (7,), moved (x, y, z, yaw) to where the first-scan points fit ``points``
        (N, 3) better, or unchanged when they do not fit clearly better or moved too far.
        ``window``: a :class:`~mcstn.geometry.crops.ScanWindow` of ``points`` (same result).
        ``starts`` (K, 7): more boxes to start from (the symmetric views' own answers, design
        §3.10), over the same scan crop: the result of the start whose first-scan points fit
        the scan best (ties: the earliest, ``box`` first)."""
        return self.refine_scored(points, box, window, starts, scored=False)[0]

    def refine_scored(
        self, points, box: np.ndarray, window=None, starts=None, scored: bool = True
    ) -> tuple[np.ndarray, int]:
        """:meth:`refine`, and how many first-scan points fit the scan at the result (within
        the ICP's final gate; 0 where there is nothing to fit; -1 where not ``scored``)."""
        s = self.settings
        if not self.usable:
            return box, 0 if scored else -1
        target = voxel_thin(self._crop(points, box, s.search_margin, window), s.scan_voxel)
        if len(target) < s.min_points:
            return box, 0 if scored else -1
        if starts is None or len(starts) == 0:
            pose, fit = self._from(target, np.zeros(4), scored)
            return self._box(pose, box), fit
        inits = [np.zeros(4), *box_offset(np.asarray(starts), box)]  # (x, y, z, yaw), box frame
        results = [self._from(target, init, scored=True) for init in inits]
        best = max(range(len(results)), key=lambda k: (results[k][1], -k))
        return self._box(results[best][0], box), results[best][1]

    def _from(self, target: np.ndarray, init: np.ndarray, scored: bool) -> tuple[np.ndarray, int]:
        """The pose (x, y, z m, yaw rad; frame of the crop's box) ICP reaches from ``init``, or
        ``init`` where it moved too far or does not fit more first-scan points, and how many
        fit there (-1 unless ``scored``, or where the pose was refused unscored)."""
        s = self.settings
        pose = register_points(self.object_points, target, init, s.icp).pose
        moved = pose - init
        gate = s.icp.gate_end
        if np.hypot(moved[0], moved[1]) > s.max_shift or abs(moved[3]) > s.max_turn:
            fit = fits_of_poses(self.object_points, target, [init], gate)[0] if scored else -1
            return init, fit
        before, after = fits_of_poses(self.object_points, target, [init, pose], gate)
        if after <= before + s.fit_margin:
            return init, before
        return pose, after

    @staticmethod
    def _box(pose: np.ndarray, box: np.ndarray) -> np.ndarray:
        if not np.any(pose):
            return box
        local = np.zeros(7)
        local[[0, 1, 2, 6]] = pose
        local[3:6] = box[3:6]
        return boxes_from_box_frame(local, box)


class RefinementStage(Stage):
    """Refinement by the first scan's points (design §3.7) of dense objects (at least
    ``tracker.dense_points`` first-box points): each frame's network box, moved where the
    first-scan points fit the scan better."""

    name = "refinement"

    def __init__(
        self,
        refiner: FirstScanRefiner,
        from_views: bool = False,
        jump_m: float = 0.0,
        jump_ratio: float = 1.2,
    ) -> None:
        self.refiner = refiner
        self.from_views = from_views  # start from each view's own box too (design §3.10)
        self.jump_m, self.jump_ratio = jump_m, jump_ratio  # the jump check (0 m: off)

    @classmethod
    def start(cls, first: FirstScan) -> RefinementStage | None:
        if not first.dense:
            return None
        config = first.tracker.refinement
        settings = RefinementSettings(
            fit_margin=config.fit_margin,
            max_shift=config.max_shift_m,
            ground_clearance=config.clearance_m,
        )
        refiner = FirstScanRefiner(first.points, first.box, settings)
        if not refiner.usable:
            return None
        views = first.tracker.views.refine_each
        return cls(refiner, views, config.jump_m, config.jump_ratio)

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        if candidate.source != NETWORK:
            return candidate
        scored = self.jump_m > 0
        points, window = context.points, context.window
        if self.from_views and candidate.view_offsets is not None:
            own, *others = apply_offset(candidate.box, candidate.view_offsets)
            box, fit = self.refiner.refine_scored(points, own, window, others, scored)
        else:
            box, fit = self.refiner.refine_scored(points, candidate.box, window, scored=scored)
        if scored:
            box = self._checked_jump(box, fit, context)
        return candidate.replaced(box=box)

    def _checked_jump(self, box: np.ndarray, fit: int, context: StepContext) -> np.ndarray:
        """The jump check (design §3.7): a box farther than ``jump_m`` (BEV) from where the
        object is expected (design §3.4) is replaced by that prediction, refined, where the
        first-scan points fit there more than ``jump_ratio`` times as many (a passing vehicle
        or a neighbour took the network's peak; the object is where it was heading)."""
        predicted = np.array(context.previous_box, dtype=np.float64)
        predicted[:2] = context.expected_centre
        if np.hypot(*(box[:2] - predicted[:2])) <= self.jump_m:
            return box
        held, held_fit = self.refiner.refine_scored(context.points, predicted)  # whole scan
        enough = held_fit >= self.refiner.settings.min_points
        return held if enough and held_fit > self.jump_ratio * max(fit, 0) else box
