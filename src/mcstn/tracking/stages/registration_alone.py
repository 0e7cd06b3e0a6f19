"""Registration alone (design §3.6): an object whose given box holds fewer first-scan points
than ``tracker.registration_alone.below_points`` is followed by the registration tracker, and
the network never runs for it. The object's other stages are not started."""

from __future__ import annotations

from mcstn.tracking.stages.base import REGISTRATION, Candidate, FirstScan, StepContext
from mcstn.tracking.stages.registration_beside import FollowingRegistration


class RegistrationAloneStage(FollowingRegistration):
    """The registration tracker answers every frame; too few points to register is lost."""

    name = "registration_alone"
    replaces_network = True

    @classmethod
    def start(cls, first: FirstScan) -> RegistrationAloneStage | None:
        if first.state.box_points >= first.tracker.registration_alone.below_points:
            return None
        return cls.following(first)

    def adjust(self, candidate: Candidate, context: StepContext) -> Candidate:
        registration = self.registration
        before = registration.snapshot()
        result = registration.track(context.points, context.window)
        self._propose(result.box, registration.snapshot())
        registration.restore(before)
        return Candidate(
            box=result.box,
            score=0.0,
            source=REGISTRATION,
            source_lost=bool(result.lost),
            search_points=int(result.search_points),
            no_points=bool(result.lost),
        )
