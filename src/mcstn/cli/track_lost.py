"""Why a frame of ``mcstn track`` is lost (the ``lost_reason`` of its row), and the
registration tracker's step with a score that is its fit.

The MCSTN pipeline says why itself (``TrackResult.lost_reason``, design §3.4): ``no_points``
(the search region held too few points), ``low_score`` (the network answered below
``tracker.lost.min_score``), ``registration_lost`` (registration answered and found too few
points) or ``jump`` (the centre more than ``tracker.lost.max_deviation_m`` per frame off the
constant-velocity prediction). The non-learned trackers have one piece of evidence each.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

NO_POINTS, REGISTRATION_LOST = "no_points", "registration_lost"


def lost_reason(method: str, result) -> str:
    """The ``lost_reason`` of a step's ``result`` of a tracker of ``method`` (mcstn,
    registration, kalman or previous); empty when the frame is not lost."""
    if not result.lost:
        return ""
    if method == "mcstn":
        return result.lost_reason
    if method == "registration":
        return REGISTRATION_LOST  # too few points to register (its only evidence)
    return NO_POINTS  # kalman: too few points in its gate


def registration_step(tracker, points: np.ndarray):
    """One step of a :class:`~mcstn.tracking.registration_tracker.RegistrationTracker` with
    its fit as the score: the share of the object's points (those it registered) within the
    ICP's final gate of a scan point at the new box. The box is :meth:`track`'s: the
    comparison box is the step's own constant-velocity guess, which widens nothing."""
    guess = np.asarray(tracker.box, dtype=np.float64).copy()
    guess[[0, 1, 2, 6]] += tracker.velocity
    count = len(tracker.template)
    compared = tracker.track_compared(points, guess)
    score = compared.own_fit / count if count else 0.0
    return replace(compared.result, score=float(score))
