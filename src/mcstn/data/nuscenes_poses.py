"""nuScenes poses: unit quaternions (w, x, y, z), their interpolation, and the global ->
ego -> sensor chain of a box (design §6). Units: metres, radians."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


# ---------------------------------------------------------------------- quaternions (w, x, y, z)
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) given as (w, x, y, z)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions (..., 4) (w, x, y, z): rotate by b, then a."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse rotation of unit quaternions (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_yaw(yaw: np.ndarray | float) -> np.ndarray:
    """Quaternions (..., 4) of rotations by ``yaw`` radians about +z."""
    half = np.asarray(yaw, dtype=np.float64) / 2.0
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], -1)


def quat_yaw(q: np.ndarray) -> np.ndarray:
    """Yaw (radians, about +z from +x) of the rotated x axis of quaternions (..., 4)."""
    heading = quat_to_matrix(q)[..., :, 0]
    return np.arctan2(heading[..., 1], heading[..., 0])


def slerp(q0: np.ndarray, q1: np.ndarray, alpha: float | np.ndarray) -> np.ndarray:
    """Shortest-arc spherical interpolation between unit quaternions (..., 4); ``alpha`` in
    [0, 1] (0 gives ``q0``)."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    alpha = np.asarray(alpha, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)  # shortest arc
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-9
    safe = np.where(small, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - alpha, np.sin((1.0 - alpha) * theta) / safe)
    w1 = np.where(small, alpha, np.sin(alpha * theta) / safe)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def interpolate_pose(
    center0: np.ndarray,
    quat0: np.ndarray,
    center1: np.ndarray,
    quat1: np.ndarray,
    alpha: float | np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(centre, quaternion) at fraction ``alpha`` from pose 0 to pose 1: linear centre (m),
    shortest-arc slerp rotation."""
    c0, c1 = np.asarray(center0, dtype=np.float64), np.asarray(center1, dtype=np.float64)
    a = np.asarray(alpha, dtype=np.float64)
    return c0 + a[..., None] * (c1 - c0), slerp(quat0, quat1, a)


def sensor_pose(ego_pose: Mapping, calibrated_sensor: Mapping) -> np.ndarray:
    """(4, 4) float64 the sensor frame of one sweep into the global frame (metres): the
    ``ego_pose`` record (ego -> global) after the ``calibrated_sensor`` one (sensor -> ego)."""

    def matrix(record: Mapping) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = quat_to_matrix(np.asarray(record["rotation"], dtype=np.float64))
        out[:3, 3] = np.asarray(record["translation"], dtype=np.float64)
        return out

    return matrix(ego_pose) @ matrix(calibrated_sensor)


def global_to_sensor(
    centers: np.ndarray,
    sizes: np.ndarray,
    quats: np.ndarray,
    ego_pose: Mapping,
    calibrated_sensor: Mapping,
) -> np.ndarray:
    """Global nuScenes boxes (centres (N, 3) m, sizes (N, 3) = (w, l, h), rotations (N, 4)) ->
    project boxes (N, 7) in the sensor frame of ``ego_pose`` and ``calibrated_sensor``
    (``translation`` m, ``rotation`` (w, x, y, z): ego -> global, sensor -> ego); each either
    one record ((3,), (4,)) or one per box ((N, 3), (N, 4))."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    sizes = np.asarray(sizes, dtype=np.float64).reshape(-1, 3)
    quats = np.asarray(quats, dtype=np.float64).reshape(-1, 4)
    q_ego = np.asarray(ego_pose["rotation"], dtype=np.float64)
    q_cs = np.asarray(calibrated_sensor["rotation"], dtype=np.float64)
    r_ego, r_cs = quat_to_matrix(q_ego), quat_to_matrix(q_cs)
    local = centers - np.asarray(ego_pose["translation"], dtype=np.float64)
    local = np.einsum("...i,...ij->...j", local, r_ego)  # R_ego^T (c - t_ego)
    local = local - np.asarray(calibrated_sensor["translation"], dtype=np.float64)
    local = np.einsum("...i,...ij->...j", local, r_cs)
    q_sensor = quat_multiply(quat_conjugate(q_cs), quat_multiply(quat_conjugate(q_ego), quats))
    out = np.empty((len(centers), 7))
    out[:, :3] = local
    out[:, 3:6] = sizes  # (w, l, h): the project's order already
    out[:, 6] = quat_yaw(q_sensor)
    return out


__all__ = [
    "global_to_sensor",
    "interpolate_pose",
    "quat_conjugate",
    "quat_from_yaw",
    "quat_multiply",
    "quat_to_matrix",
    "quat_yaw",
    "slerp",
]
