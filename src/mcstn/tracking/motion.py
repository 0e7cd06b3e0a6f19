"""Time between scans and the constant-velocity motion of one object (design §3.4).

Every reader of the gap between scans goes through :func:`elapsed_frames`: the nominal frames
(``tracker.frame_interval_s``) since the object's last box, from the scan's timestamp and the
last box's, or 1 where either is unknown. The pipeline computes it once per step
(:class:`mcstn.tracking.stages.base.StepContext`); the motion prior, the lost check and the
height prior all read that one value.

With the scans' sensor poses (design §3.11) the object's boxes can also be carried into the
current scan: :func:`still_centre` (where an object still in the world stands),
:func:`world_prediction` (its constant velocity in the world) and :func:`ego_motion_since_last`.
"""

from __future__ import annotations

import numpy as np

from mcstn.geometry import carry_box
from mcstn.tracking.state import TrackState


def elapsed_frames(state: TrackState, timestamp: float | None, frame_interval_s: float) -> float:
    """Nominal frames since the object's last box: (scan time − last box's time) /
    ``frame_interval_s`` when both are known, else 1."""
    last = state.timestamps[-1] if state.timestamps else None
    if timestamp is None or last is None:
        return 1.0
    return (float(timestamp) - last) / frame_interval_s


def frames_between_last_boxes(state: TrackState, frame_interval_s: float) -> float:
    """Nominal frames between the object's last two boxes (1 where a time is unknown)."""
    times = state.timestamps[-2:]
    if len(times) < 2 or times[0] is None or times[1] is None:
        return 1.0
    return (times[1] - times[0]) / frame_interval_s


def velocity_per_frame(state: TrackState, frame_interval_s: float) -> np.ndarray:
    """(4,) x, y, z (m), yaw (rad) per nominal frame of the last two boxes; zeros with one box
    or two boxes of the same time."""
    if len(state.history) < 2:
        return np.zeros(4)
    a, b = state.history[-2], state.history[-1]
    motion = np.array([b[0] - a[0], b[1] - a[1], b[2] - a[2], b[6] - a[6]])
    frames = frames_between_last_boxes(state, frame_interval_s)
    return motion / frames if frames > 0 else np.zeros(4)


def search_reference(
    state: TrackState, elapsed: float, velocity: np.ndarray, min_gap: float = 1.5
) -> np.ndarray:
    """The box the search region is centred on: the previous box, moved on (x, y) by
    ``velocity`` (per frame) for the ``elapsed`` frames beyond the first when more than
    ``min_gap`` frames passed (the network follows one frame's motion itself)."""
    previous = state.previous_box
    if elapsed <= min_gap or len(state.history) < 2:
        return previous
    reference = previous.copy()
    reference[:2] += velocity[:2] * (elapsed - 1.0)
    return reference


def predicted_centre(last_box: np.ndarray, velocity: np.ndarray, elapsed: float) -> np.ndarray:
    """(2,) x, y (m): the constant-velocity prediction ``elapsed`` frames on from
    ``last_box`` at ``velocity`` (per frame, :func:`velocity_per_frame`)."""
    return np.asarray(last_box[:2], dtype=np.float64) + np.asarray(velocity[:2]) * elapsed


def jump_reference(
    state: TrackState,
    elapsed: float,
    velocity: np.ndarray,
    frame_interval_s: float,
    alpha: float = 1.0,
    beta: float = 1.0,
    window: int = 20,
) -> np.ndarray:
    """(2,) x, y (m): where the jump checks expect the object ``elapsed`` frames on (design
    §3.4). With ``alpha`` = ``beta`` = 1, the constant-velocity prediction of the last two
    boxes (:func:`predicted_centre` at ``velocity``); below 1, that of an alpha-beta filter run
    over the last ``window`` boxes (started on the first two of them: their position and
    velocity), whose position and velocity follow each later box only by
    ``alpha`` and ``beta`` of the surprise, so that a box dragged off a few decimetres a frame
    (a passing car taking the network's peak) does not drag the prediction along with it."""
    if alpha >= 1.0 and beta >= 1.0:
        return predicted_centre(state.previous_box, velocity, elapsed)
    boxes = [np.asarray(b[:2], dtype=np.float64) for b in state.history[-window:]]
    times = state.timestamps[-window:]
    if len(boxes) < 2:
        return predicted_centre(state.previous_box, velocity, elapsed)

    def gap(k: int) -> float:  # nominal frames between boxes k - 1 and k
        if times[k] is None or times[k - 1] is None:
            return 1.0
        return max((times[k] - times[k - 1]) / frame_interval_s, 1e-6)

    position, rate = boxes[1], (boxes[1] - boxes[0]) / gap(1)  # started on its first two boxes
    for k in range(2, len(boxes)):
        expected = position + rate * gap(k)
        surprise = boxes[k] - expected
        position = expected + alpha * surprise
        rate = rate + beta * surprise / gap(k)
    return position + rate * elapsed


def ego_motion_since_last(state: TrackState, pose: np.ndarray | None) -> np.ndarray | None:
    """(4, 4) the sensor's motion since the object's last box: the last box's scan frame into
    the current scan's (``inv(pose) @ last pose``), or None where either pose is unknown."""
    last = state.poses[-1] if state.poses else None
    if pose is None or last is None:
        return None
    return np.linalg.inv(pose) @ last


def carried_centres(boxes, box_poses, pose: np.ndarray) -> np.ndarray:
    """(K, 2) x, y (m): the centres of ``boxes`` (K of (7,), each in its own scan's frame)
    carried into the scan of ``pose`` by their scans' poses ``box_poses`` (K of (4, 4); all
    into one fixed frame)."""
    centres = np.array([box[:3] for box in boxes], dtype=np.float64)  # (K, 3)
    into_now = np.linalg.inv(pose)[None] @ np.stack(box_poses)  # (K, 4, 4)
    carried = np.einsum("kij,kj->ki", into_now[:, :3, :3], centres) + into_now[:, :3, 3]
    return carried[:, :2]


def posed_boxes(state: TrackState, window: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(step, box (7,), its scan's pose (4, 4)) of the last ``window`` boxes whose scans have
    a pose; step: the box's place among those ``window`` (0: the oldest)."""
    recent = zip(state.history[-window:], state.poses[-window:])
    return [(k, box, box_pose) for k, (box, box_pose) in enumerate(recent) if box_pose is not None]


def still_centre(
    state: TrackState,
    pose: np.ndarray | None,
    window: int,
    min_boxes: int,
    still_m: float,
    first_box: bool = False,
) -> np.ndarray | None:
    """(2,) x, y (m, the current scan's sensor frame): where an object still in the world
    stands, or None (design §3.11). The last ``window`` boxes whose scans have a pose are
    carried into the current scan by the poses (``pose``: the current scan's, (4, 4) into the
    scene's first scan's frame); with at least ``min_boxes`` of them and all within
    ``still_m`` of each other (the largest x or y extent), their median. With ``first_box``
    the first box (the one given, not a guess) joins them, however long ago, and is where the
    object stands: it is still while its last boxes stay within ``still_m`` of its first.
    None without the current pose."""
    if pose is None:
        return None
    with_first = first_box and state.poses[0] is not None
    known = [(box, box_pose) for _, box, box_pose in posed_boxes(state, window)]
    if with_first and len(state.history) > window:
        known = [(state.history[0], state.poses[0]), *known]
    if len(known) < min_boxes:
        return None
    carried = carried_centres([box for box, _ in known], [p for _, p in known], pose)
    if float(np.ptp(carried, axis=0).max()) >= still_m:
        return None
    return carried[0] if with_first else np.median(carried, axis=0)


def still_heading(state: TrackState, pose: np.ndarray | None) -> float | None:
    """The yaw (rad, the current scan's sensor frame) of the object's first box (the given
    one) carried into the current scan by the poses; None without either pose (design
    §3.11): how a still object is turned."""
    if pose is None or state.poses[0] is None:
        return None
    return float(carry_box(state.history[0], np.linalg.inv(pose) @ state.poses[0])[6])


def world_velocity(state: TrackState, pose: np.ndarray | None, window: int) -> np.ndarray | None:
    """(2,) x, y (m per box step, the current scan's axes): the object's own motion in the
    world, the least-squares slope of its last ``window`` boxes carried into the current scan
    by the poses (design §3.6): about zero for a parked car behind a moving sensor, the
    sensor's speed for a car that follows it. None without the current pose or with fewer
    than two posed boxes. The boxes are taken one step apart (a missed scan counts as none)."""
    if pose is None:
        return None
    known = posed_boxes(state, window)
    if len(known) < 2:
        return None
    steps = np.array([k for k, _, _ in known], dtype=np.float64)
    carried = carried_centres([b for _, b, _ in known], [p for _, _, p in known], pose)
    steps -= steps.mean()
    return (steps @ (carried - carried.mean(axis=0))) / float(steps @ steps)


def world_prediction(
    state: TrackState, pose: np.ndarray | None, elapsed: float, frame_interval_s: float
) -> np.ndarray | None:
    """(2,) x, y (m, the current scan's frame): the constant-velocity prediction of the last
    two boxes ``elapsed`` frames on, both carried into the current scan by the poses (design
    §3.11): the motion of the object in the world, not the sensor's. None where the current
    pose or either box's pose is unknown, or with one box."""
    if pose is None or len(state.history) < 2 or state.poses[-1] is None or state.poses[-2] is None:
        return None
    a, b = carried_centres(state.history[-2:], state.poses[-2:], pose)
    frames = frames_between_last_boxes(state, frame_interval_s)
    rate = (b - a) / frames if frames > 0 else np.zeros(2)
    return b + rate * elapsed


def motion_deviation(
    state: TrackState, box: np.ndarray, elapsed: float, velocity: np.ndarray
) -> float:
    """How far (metres, BEV, per nominal frame) ``box`` lies from the constant-velocity
    prediction ``elapsed`` frames on from the last box; 0 with fewer than two boxes."""
    if len(state.history) < 2:
        return 0.0
    predicted = predicted_centre(state.history[-1], velocity, elapsed)
    return float(np.hypot(*(np.asarray(box[:2]) - predicted))) / max(elapsed, 1.0)
