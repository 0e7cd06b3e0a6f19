"""Trackers that use no learning, with the same ``init``/``track`` interface as
:class:`mcstn.tracking.Tracker`. They give the floor a learned tracker must beat."""

from __future__ import annotations

import numpy as np

from mcstn.geometry import crop_box, normalize_angle, points_from_box_frame
from mcstn.tracking.registration_tracker import RegistrationTracker
from mcstn.tracking.result import TrackResult
from mcstn.tracking.state import check_box, check_points


class PreviousBoxTracker:
    """Zero motion: every prediction is the previous box (so, the first box)."""

    name = "previous box"

    def init(self, points: np.ndarray, box: np.ndarray, seed=None) -> None:
        check_points(points)
        self.box = check_box(box).copy()

    def restart_from(self, box: np.ndarray) -> None:
        """Take ``box`` as the last prediction (the template stays): a displaced start."""
        self.box = check_box(box).copy()

    def track(self, points: np.ndarray) -> TrackResult:
        check_points(points)
        return TrackResult(self.box.copy(), 0.0, 0, False)


class KalmanTracker:
    """Constant-velocity Kalman filter on the box centre (sensor frame, metres per frame).

    Predict with constant velocity; measure the centroid of the scan points inside the
    predicted box ×``scale`` grown by ``margin`` metres per side in x and y, above its bottom
    ``ground_clearance`` metres (points near the ground are ignored); yaw follows the velocity
    when the object moves faster than ``min_speed`` m/frame. Size is fixed to the first box.
    """

    name = "Kalman (constant velocity)"

    def __init__(
        self,
        scale: float = 1.25,
        margin: float = 0.6,  # metres per side (x, y) added to the gate (chosen on val scenes)
        ground_clearance: float = 0.2,
        process_noise: float = 0.1,  # m per frame, std of the acceleration-driven change
        measurement_noise: float = 0.3,  # m, std of the centroid measurement
        min_points: int = 3,
        min_speed: float = 0.2,
    ) -> None:
        self.scale = scale
        self.margin = margin
        self.ground_clearance = ground_clearance
        self.q = process_noise**2
        self.r = measurement_noise**2
        self.min_points = min_points
        self.min_speed = min_speed

    def init(self, points: np.ndarray, box: np.ndarray, seed=None) -> None:
        check_points(points)
        self.box = check_box(box).copy()
        self.x = np.concatenate([self.box[:3], np.zeros(3)])  # x y z vx vy vz
        self.P = np.diag([0.1, 0.1, 0.1, 1.0, 1.0, 0.1])
        self.F = np.eye(6)
        self.F[:3, 3:] = np.eye(3)  # one frame per step
        self.H = np.eye(3, 6)
        g = np.vstack([0.5 * np.eye(3), np.eye(3)])
        self.Q = self.q * g @ g.T

    def restart_from(self, box: np.ndarray) -> None:
        """Take ``box`` as the last prediction, at rest (the filter's covariance stays)."""
        self.box = check_box(box).copy()
        self.x = np.concatenate([self.box[:3], np.zeros(3)])

    def _measure(self, points: np.ndarray, box: np.ndarray) -> tuple[np.ndarray | None, int]:
        margin = (self.margin, self.margin, 0.0)
        local = crop_box(points, box, self.scale, margin, self.ground_clearance)
        if len(local) < self.min_points:
            return None, len(local)
        return points_from_box_frame(local.mean(0, keepdims=True), box)[0], len(local)

    def track(self, points: np.ndarray) -> TrackResult:
        points = check_points(points)
        self.x = self.F @ self.x
        self.P = self.F @ self.P @ self.F.T + self.Q
        predicted = self.box.copy()
        predicted[:3] = self.x[:3]
        centroid, count = self._measure(points, predicted)
        if centroid is not None:
            innovation = centroid - self.H @ self.x
            s = self.H @ self.P @ self.H.T + self.r * np.eye(3)
            gain = self.P @ self.H.T @ np.linalg.inv(s)
            self.x = self.x + gain @ innovation
            self.P = (np.eye(6) - gain @ self.H) @ self.P
        speed = float(np.hypot(self.x[3], self.x[4]))
        if speed > self.min_speed:
            heading = np.arctan2(self.x[4], self.x[3])
            # a box is symmetric under a half turn: keep the heading closest to the last one
            if abs(normalize_angle(heading - self.box[6])) > np.pi / 2:
                heading += np.pi
            self.box[6] = float(normalize_angle(heading))
        self.box[:3] = self.x[:3]
        return TrackResult(self.box.copy(), 0.0, count, centroid is None)


def baseline_trackers() -> dict[str, type]:
    """Every non-learned tracker by its display name (the rows of demo, eval and diagnose)."""
    return {
        "Previous box": PreviousBoxTracker,
        "Kalman (CV)": KalmanTracker,
        "Registration (ICP)": RegistrationTracker,
    }
