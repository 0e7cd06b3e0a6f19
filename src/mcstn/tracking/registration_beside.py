"""The registration tracker beside the network (design §3.6).

Registration is precise where an object shows enough rigid points, and keeps an object where
it is when it shows none; the network finds an object again after a poor frame and follows
sparse, moving ones. Three ways to join them, per object:

- ``tracker.registration_below_score``: registration runs beside the network for every
  object, fed with the chosen box each frame; a frame whose network box scores below the
  threshold (heatmap peak) takes the registration tracker's box instead.
- ``tracker.registration_compare_points``: for an object whose given box holds fewer
  first-scan points than this, every frame also compares the two: registration's box wins
  when it leaves the object (almost) still and clearly more of the object's points fit the
  scan there than at the network's box. On real scans the network drifts off sparse parked
  cars that registration holds exactly.
- ``tracker.registration_below_points``: an object whose given box holds fewer first-scan
  points than this is followed by registration alone, and the network never runs for it.

Either way the object's :class:`TrackState` records every box, so the evidence of a lost
object (design §3.4) and the next search region follow the chosen box."""

from __future__ import annotations

import numpy as np

from mcstn.config import TrackerConfig
from mcstn.tracking.registration_tracker import RegistrationTracker
from mcstn.tracking.result import TrackResult
from mcstn.tracking.state import TrackState, advance, motion_deviation


def start_registration(state: TrackState, points: np.ndarray, alone: bool, compare=False):
    """Start a registration tracker for the object of ``state`` on its first scan, following
    it ``alone`` or beside the network, comparing its box with the network's every frame
    (``compare``) or only on low scores (its template subsampling draws from the object's
    own generator)."""
    state.registration = RegistrationTracker()
    state.registration.init(points, state.first_box, seed=state.rng)
    state.network_follows = not alone
    state.registration_compares = bool(compare)


def registration_step(
    state: TrackState,
    points: np.ndarray,
    tracker_cfg: TrackerConfig,
    settings,
    timestamp: float | None = None,
) -> TrackResult:
    """One step of an object followed by registration alone: its box, recorded in ``state``,
    and the evidence of a lost object (too few points to register, or an implausible jump)."""
    result = state.registration.track(points)
    deviation = motion_deviation(state, result.box, timestamp, tracker_cfg.frame_interval_s)
    lost = bool(result.lost or deviation > tracker_cfg.max_deviation_m)
    advance(state, points, result.box, settings, None, timestamp)
    return TrackResult(state.previous_box.copy(), 0.0, result.search_points, lost, result.lost)


def choose_beside_network(
    state: TrackState,
    points: np.ndarray,
    box: np.ndarray,
    score: float | None,
    tracker_cfg: TrackerConfig,
    window=None,
) -> tuple[np.ndarray, bool | None]:
    """This frame's box of an object registration follows beside the network: the network's
    ``box`` (7,), unless its ``score`` is below ``tracker_cfg.registration_below_score`` or,
    for an object registration compares every frame, registration's box leaves it still and
    fits the scan clearly better; then the registration tracker's. ``score`` None: the box
    did not come from the network, keep it. Returns the box and whether registration lost the
    object (None: the network's box was kept). ``window``: the step's ScanWindow of ``points``
    (the same crops, read faster)."""
    registration = state.registration
    if score is not None and score < tracker_cfg.registration_below_score:
        result = registration.track(points, window)
        return result.box, bool(result.lost)
    if score is None or not state.registration_compares:
        registration.follow(box, points, window)
        return box, None
    saved = registration.snapshot()
    compared = registration.track_compared(points, box, window)
    moved = float(np.hypot(*(compared.result.box[:2] - saved.box[:2])))
    better = compared.own_fit > compared.other_fit + tracker_cfg.registration_fit_margin
    if not compared.result.lost and better and moved < tracker_cfg.registration_still_m:
        return compared.result.box, False
    registration.restore(saved)
    registration.follow(box, points, window)
    return box, None
