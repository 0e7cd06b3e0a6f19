"""The registration tracker: an object's points registered onto each new scan by a robust
yaw + translation ICP (:mod:`mcstn.tracking.registration`). A baseline (it learns nothing), and
the tracker of objects too sparse for the network (design §3.6)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.geometry import boxes_from_box_frame, boxes_to_box_frame, crop_box, normalize_angle
from mcstn.tracking.registration import IcpSettings, fits_of_poses, register_points, voxel_thin
from mcstn.tracking.result import TrackResult
from mcstn.tracking.state import check_box, check_points


@dataclass
class FitComparison:
    """A registration step beside another tracker's box (``track_compared``)."""

    result: TrackResult  # the registration tracker's step
    own_fit: int  # object points within the final ICP gate of a scan point, at its box
    other_fit: int  # ... at the other tracker's box


@dataclass
class RegistrationSnapshot:
    """The state of a :class:`RegistrationTracker` between steps."""

    box: np.ndarray  # (7,) the last box
    velocity: np.ndarray  # (4,) x, y, z (m), yaw (rad) per frame
    template: np.ndarray  # (M, 3) the object's points, box frame
    steps: int
    rng_state: dict  # the point-thinning generator's state


class RegistrationTracker:
    """Point registration: the last box's points (ground removed) registered onto the new scan
    by a robust yaw + translation ICP (:mod:`mcstn.tracking.registration`) from a
    constant-velocity guess, and the box carried along. Size is fixed to the first box.

    Object points: inside the box grown by ``template_margin`` metres per side, higher than
    ``ground_clearance`` metres above its bottom, thinned to one per ``source_voxel`` cell and
    at most ``max_source_points``. Scan points: inside the guessed box grown by
    ``search_margin`` metres per side in x/y (``template_margin`` in z) above the same
    clearance, thinned to one per ``target_voxel`` cell. The ICP starts from the guess; at
    the first step (no velocity yet) also from the box shifted by ``first_shifts`` metres
    along its heading; later, with ``try_still``, when the object moves faster than
    ``still_speed`` m/frame, also from the last box. The result with most inliers wins.
    Fewer than ``min_points`` points on either side: the guess is kept (with
    ``lost_keeps_still``, the last box: too few points to tell a motion) and the frame is
    flagged lost. Defaults chosen on a synthetic validation world (``mcstn synth --seed
    4242``, 4 scenes x 60 frames), never on real scans.
    """

    name = "Registration (ICP)"

    def __init__(
        self,
        template_margin: float = 0.15,
        search_margin: float = 1.0,
        ground_clearance: float = 0.25,
        source_voxel: float = 0.15,
        target_voxel: float = 0.1,
        max_source_points: int = 200,
        min_points: int = 8,
        try_still: bool = True,
        still_speed: float = 0.1,
        first_shifts: tuple[float, ...] = (1.0, 2.0, -1.0),
        icp: IcpSettings | None = None,
        lost_keeps_still: bool = False,
    ) -> None:
        self.template_margin = template_margin
        self.search_margin = search_margin
        self.ground_clearance = ground_clearance
        self.source_voxel = source_voxel
        self.target_voxel = target_voxel
        self.max_source_points = max_source_points
        self.min_points = min_points
        self.try_still = try_still
        self.still_speed = still_speed
        self.first_shifts = tuple(first_shifts)
        self.icp = icp or IcpSettings()
        self.lost_keeps_still = lost_keeps_still

    def init(self, points: np.ndarray, box: np.ndarray, seed=None) -> None:
        points = check_points(points)
        self.box = check_box(box).copy()
        self.velocity = np.zeros(4)  # x, y, z (m), yaw (rad) per frame
        self.steps = 0  # tracking steps since init (the first has no velocity yet)
        self.rng = np.random.default_rng(seed)
        self.template = self._object_points(points, self.box)

    def restart_from(self, box: np.ndarray) -> None:
        """Take ``box`` as the last prediction, as at a fresh start (the object's points
        stay): no velocity yet."""
        self.box = check_box(box).copy()
        self.velocity = np.zeros(4)
        self.steps = 0

    def _crop(self, points, box: np.ndarray, margin_xy: float, window=None) -> np.ndarray:
        """Points near ``box`` in its canonical frame, ground cut off (M, 3)."""
        margin = (margin_xy, margin_xy, self.template_margin)
        return crop_box(points, box, margin=margin, clearance=self.ground_clearance, window=window)

    def _object_points(self, points: np.ndarray, box: np.ndarray, window=None) -> np.ndarray:
        local = self._crop(points, box, self.template_margin, window)
        local = voxel_thin(local, self.source_voxel)
        if len(local) > self.max_source_points:
            local = local[self.rng.choice(len(local), self.max_source_points, replace=False)]
        return local

    def _register(self, target: np.ndarray, frame: np.ndarray, start: np.ndarray):
        """ICP from ``start`` (a box) with ``target`` in the canonical frame of ``frame``."""
        initial = boxes_to_box_frame(start, frame)[[0, 1, 2, 6]]
        return register_points(self.template, target, initial, self.icp)

    def _starts(self, guess: np.ndarray) -> list[np.ndarray]:
        """Boxes the ICP starts from: the guess; at the first step also the guess shifted by
        ``first_shifts`` metres along the heading; later the last box if the object moves."""
        starts = [guess]
        if self.steps == 0:
            heading = np.array([np.cos(guess[6]), np.sin(guess[6])])
            for shift in self.first_shifts:
                start = guess.copy()
                start[:2] += shift * heading
                starts.append(start)
        elif self.try_still and np.hypot(*self.velocity[:2]) > self.still_speed:
            starts.append(self.box.copy())
        return starts

    def track(self, points: np.ndarray, window=None, still_box=None) -> TrackResult:
        """One step on ``points`` (N, >=3); ``window``: a ScanWindow of them (same result).
        ``still_box`` (7,): where the object would stand in this scan if it stood still (the
        last box carried by the sensor's motion), kept by a lost step with
        ``lost_keeps_still``; the last box as it is when not given."""
        return self._step(check_points(points), window=window, still_box=still_box)[0]

    def track_compared(self, points: np.ndarray, other_box: np.ndarray, window=None):
        """One step as :meth:`track`, and how well the object's points (those of the last box)
        fit this scan at the registered box and at ``other_box`` (7,), another tracker's
        answer: the count within the ICP's final gate of a scan point (a FitComparison)."""
        result, target, guess, template = self._step(check_points(points), other_box, window)
        poses = [boxes_to_box_frame(box, guess) for box in (result.box, other_box)]
        own_fit, other_fit = fits_of_poses(template, target, poses, self.icp.gate_end)
        return FitComparison(result, own_fit, other_fit)

    def _step(
        self, points: np.ndarray, other_box: np.ndarray | None = None, window=None, still_box=None
    ):
        """Register, carry the box on, and return (result, the scan's object-region points in
        the guess's frame, the guess, the object's points before the step). The region
        reaches ``other_box`` too, when given."""
        guess = self.box.copy()
        guess[[0, 1, 2, 6]] += self.velocity
        starts = self._starts(guess)
        reached = starts if other_box is None else [*starts, np.asarray(other_box)]
        reach = max(np.hypot(*(s[:2] - guess[:2])) for s in reached)
        crop = self._crop(points, guess, self.search_margin + reach, window)
        target = voxel_thin(crop, self.target_voxel)
        template = self.template
        self.steps += 1
        lost_box = guess
        if self.lost_keeps_still:
            lost_box = self.box.copy() if still_box is None else np.asarray(still_box, float)
        if len(template) < self.min_points or len(target) < self.min_points:
            result = self._carry(lost_box, points, len(target), lost=True, window=window)
            return result, target, guess, template
        results = [self._register(target, guess, start) for start in starts]
        best = max(results, key=lambda r: (r.inliers, -r.residual))  # first wins ties
        if best.matches < self.min_points:
            result = self._carry(lost_box, points, len(target), lost=True, window=window)
            return result, target, guess, template
        local = np.zeros(7)
        local[[0, 1, 2, 6]] = best.pose
        local[3:6] = self.box[3:6]
        new_box = boxes_from_box_frame(local, guess)
        result = self._carry(new_box, points, len(target), lost=False, window=window)
        return result, target, guess, template

    def snapshot(self) -> RegistrationSnapshot:
        """What a step changes, to undo it with :meth:`restore`."""
        return RegistrationSnapshot(
            self.box.copy(),
            self.velocity.copy(),
            self.template,
            self.steps,
            self.rng.bit_generator.state,
        )

    def restore(self, snapshot: RegistrationSnapshot) -> None:
        """Undo the steps since ``snapshot``, the generator's draws included."""
        self.box, self.velocity = snapshot.box.copy(), snapshot.velocity.copy()
        self.template, self.steps = snapshot.template, snapshot.steps
        self.rng.bit_generator.state = snapshot.rng_state

    def follow(self, box: np.ndarray, points: np.ndarray, window=None) -> None:
        """Take ``box`` (7,), found in ``points`` by another tracker, as this step's result:
        the next guess moves on from it and the object's points are cut around it."""
        self.steps += 1
        self._carry(box, points, 0, lost=False, window=window)

    def _carry(self, new_box, points: np.ndarray, count: int, lost: bool, window=None):
        """Make ``new_box`` the last box: velocity, object points and the result."""
        new_box = np.asarray(new_box, dtype=np.float64).copy()
        new_box[3:6] = self.box[3:6]
        new_box[6] = float(normalize_angle(new_box[6]))
        motion = new_box - self.box
        self.velocity = np.array([*motion[:3], float(normalize_angle(motion[6]))])
        self.box = new_box
        template = self._object_points(points, new_box, window)
        if len(template) >= self.min_points:
            self.template = template
        return TrackResult(new_box.copy(), 0.0, count, lost)
