"""The registration tracker beside the network (design §3.6).

Registration is precise where an object shows enough rigid points, and keeps an object where
it is when it shows none; the network finds an object again after a poor frame and follows
sparse, moving ones. With ``tracker.registration`` enabled a registration tracker follows an
object beside the network, fed with the frame's final box, and answers instead of it:

- on a frame whose network box scores below ``below_score`` (heatmap peak);
- for sparse objects (fewer first-box points than ``tracker.dense_points``, with
  ``compare_sparse``) on every frame where registration's box leaves the object (almost)
  still and clearly more of the object's points fit the scan there than at the network's.

Each frame the stage works out registration's answer on a copy of its state (``adjust``) and
keeps that state only when its box is the frame's final box (``commit``); any other final box
(the network's, or registration's moved by a later stage) is what it follows next.
"""

from __future__ import annotations

import numpy as np

from mcstn.geometry import carry_box
from mcstn.tracking.registration_tracker import RegistrationSnapshot, RegistrationTracker
from mcstn.tracking.stages.base import (
    NETWORK,
    REGISTRATION,
    Candidate,
    FirstScan,
    Stage,
    StepContext,
)


class FollowingRegistration(Stage):
    """A registration tracker of one object whose steps are kept only when chosen."""

    def __init__(self, registration: RegistrationTracker) -> None:
        self.registration = registration
        self._proposal: tuple[np.ndarray, RegistrationSnapshot] | None = None

    @classmethod
    def following(cls, first: FirstScan, registration_settings=None, **kwargs):
        """The stage with a registration tracker started on the first scan, its point
        thinning drawing from the stage's own stream; ``registration_settings``: the
        tracker's ``tracker.registration`` (min_points, lost_motion), else its defaults."""
        options = {}
        if registration_settings is not None:
            lost_motion = registration_settings.lost_motion
            options = dict(
                min_points=registration_settings.min_points,
                lost_keeps_still=lost_motion in ("still", "world")
                or (lost_motion == "still_sparse" and not first.dense),
            )
        registration = RegistrationTracker(**options)
        registration.init(first.points, first.box, seed=first.state.streams.stage(cls.name))
        return cls(registration, **kwargs)

    def _propose(self, result_box: np.ndarray, after: RegistrationSnapshot) -> None:
        self._proposal = (np.asarray(result_box, dtype=np.float64), after)

    def commit(self, box: np.ndarray, context: StepContext) -> None:
        """Keep registration's own step when its box is the final box, else follow ``box``."""
        proposal, self._proposal = self._proposal, None
        if proposal is not None and np.array_equal(proposal[0], box):
            self.registration.restore(proposal[1])
        else:
            self.registration.follow(box, context.points, context.window)

    def restart_from(self, box: np.ndarray) -> None:
        self.registration.restart_from(box)


class RegistrationBesideStage(FollowingRegistration):
    """Registration beside the network: its box on low network scores, and for sparse objects
    when it fits the scan clearly better (``tracker.registration``)."""

    name = "registration"

    def __init__(self, registration: RegistrationTracker, settings, compares: bool) -> None:
        super().__init__(registration)
        self.settings, self.compares = settings, compares

    @classmethod
    def reads_poses(cls, tracker) -> bool:
        settings = tracker.registration
        return settings.still_frame == "world" or settings.lost_motion != "carry"

    @classmethod
    def start(cls, first: FirstScan) -> RegistrationBesideStage | None:
        settings = first.tracker.registration
        compares = settings.compare_sparse and not first.dense
        if settings.below_score <= 0 and not compares:
            return None  # it would never answer
        return cls.following(
            first, registration_settings=settings, settings=settings, compares=compares
        )

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        if candidate.source != NETWORK:
            return candidate
        registration, settings = self.registration, self.settings
        if candidate.score >= settings.below_score and not self.compares:
            return candidate
        before = registration.snapshot()
        try:
            if candidate.score < settings.below_score:
                still_box = self._lost_box(before.box, context)
                result = registration.track(context.points, context.window, still_box)
                answer = candidate.replaced(box=result.box, source=REGISTRATION)
                answer = answer.replaced(source_lost=bool(result.lost))
            else:
                compared = registration.track_compared(
                    context.points, candidate.box, context.window
                )
                jumped = self._jumped(candidate.box, context)
                if not self._accepts(
                    compared, self._still_reference(before, context, jumped), jumped
                ):
                    return candidate
                result = compared.result
                answer = candidate.replaced(box=result.box, source=REGISTRATION, source_lost=False)
            self._propose(result.box, registration.snapshot())
            return answer
        finally:
            registration.restore(before)

    def _lost_box(self, last: np.ndarray, context: StepContext) -> np.ndarray | None:
        """(7,) where a lost step leaves the object (design §3.6): the last box carried into
        this scan by the sensor's motion (still in the world), moved on by the object's motion
        in the world with ``lost_motion`` "world" where that is at least ``lost_still_speed``;
        None (the last box as it is) where the sensor's motion is unknown."""
        if context.ego_motion is None:
            return None
        box = carry_box(last, context.ego_motion)
        moving = context.world_velocity
        if moving is not None and np.hypot(*moving) >= self.settings.lost_still_speed:
            box[:2] += moving * context.elapsed
        return box

    def _jumped(self, box: np.ndarray, context: StepContext) -> bool:
        """The network's box lies farther than ``jump_m`` from where the jump checks expect
        the object (design §3.4; never with ``jump_m`` 0)."""
        if self.settings.jump_m <= 0:
            return False
        return float(np.hypot(*(box[:2] - context.expected_centre))) > self.settings.jump_m

    def _still_reference(
        self, before: RegistrationSnapshot, context: StepContext, jumped: bool
    ) -> np.ndarray:
        """(2,) x, y (m) that registration's box must stay near: its last box (carried into
        this scan by the sensor's motion with ``still_frame`` "world"), or where the jump
        checks expect the object when the network's box jumped and ``jump_still_from`` is
        "expected"."""
        if jumped and self.settings.jump_still_from == "expected":
            return np.asarray(context.expected_centre, dtype=np.float64)
        if self.settings.still_frame == "world" and context.ego_motion is not None:
            return carry_box(before.box, context.ego_motion)[:2]  # still in the world
        return np.asarray(before.box[:2], dtype=np.float64)

    def _accepts(self, compared, still_at: np.ndarray, jumped: bool = False) -> bool:
        """Registration's box stays within ``still_m`` of ``still_at`` and fits clearly better
        (or the network's box jumped away from the prediction)."""
        moved = float(np.hypot(*(compared.result.box[:2] - still_at)))
        better = compared.own_fit > compared.other_fit + self.settings.fit_margin
        return not compared.result.lost and (better or jumped) and moved < self.settings.still_m
