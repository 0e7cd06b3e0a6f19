"""Robust rigid registration of an object's points onto a new scan: yaw + translation ICP.

The pose ``(x, y, z, yaw)`` maps a point ``p`` of the source (object) frame to the sensor
frame as ``R_z(yaw) p + (x, y, z)``. Each iteration matches every source point to its nearest
target point in 3D, keeps the matches closer than the gate and within the ``trim`` quantile,
weighs them with Huber weights, and solves yaw and x/y in closed form in the ground plane
(weighted 2D Procrustes, point-to-point) and z as the weighted mean vertical residual. The
gate shrinks every iteration, and at once to its final width when the pose has settled.
Pure numpy; nearest neighbours by brute force on voxel-thinned clouds (a few hundred source
points against a few thousand target points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcstn.geometry import normalize_angle, rotation_z


@dataclass
class IcpSettings:
    """Knobs of :func:`register_points` (metres, radians)."""

    max_iterations: int = 60
    gate_start: float = 1.0  # m, largest match distance kept at the first iteration
    gate_end: float = 0.3  # m, ... at the last ones (the gate shrinks geometrically)
    gate_decay: float = 0.9  # per iteration
    trim: float = 1.0  # keep the matches up to this quantile of the distances
    huber: float = 0.5  # m, matches farther than this weigh huber / distance
    tolerance: float = 1e-4  # stop when the update is below this (m and rad)
    min_matches: int = 5


@dataclass
class RegistrationResult:
    """Outcome of :func:`register_points`."""

    pose: np.ndarray  # (4,) x, y, z (m), yaw (rad): where the source frame lies
    matches: int  # kept correspondences at the last iteration
    inliers: int  # source points within the last gate of a target point
    residual: float  # m, mean distance of the kept correspondences
    iterations: int
    converged: bool


def voxel_thin(points: np.ndarray, voxel: float, rng: np.random.Generator | None = None):
    """One point per occupied ``voxel``-metre cell (the first in a shuffled order: a random
    one when ``rng`` is given, else the first in input order). Returns (M, 3) float64."""
    points = np.asarray(points, dtype=np.float64)[:, :3]
    if len(points) == 0 or voxel <= 0:
        return points
    order = rng.permutation(len(points)) if rng is not None else np.arange(len(points))
    cells = np.floor(points[order] / voxel).astype(np.int64)
    _, first = np.unique(cells, axis=0, return_index=True)
    return points[order[np.sort(first)]]


def nearest_neighbours(queries: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index (Q,) and Euclidean distance (Q,) of each query's nearest target (brute force).
    Both clouds should be near the origin (the squared-norm expansion loses digits far away)."""
    q32, t32 = queries.astype(np.float32), targets.astype(np.float32)
    d2 = np.einsum("ij,ij->i", t32, t32)[None, :] - 2.0 * (q32 @ t32.T)  # + |q|², same argmin
    index = np.argmin(d2, axis=1)
    distance = np.linalg.norm(targets[index] - queries, axis=1)
    return index, distance


def _procrustes_2d(source: np.ndarray, target: np.ndarray, weights: np.ndarray):
    """Rotation angle and the two centroids that best map ``source`` onto ``target`` (BEV)."""
    w = weights / weights.sum()
    cs, ct = w @ source, w @ target
    a, b = source - cs, target - ct
    cross = np.sum(w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    dot = np.sum(w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    return float(np.arctan2(cross, dot)), cs, ct


def register_points(
    source: np.ndarray,
    target: np.ndarray,
    initial_pose: np.ndarray,
    settings: IcpSettings | None = None,
) -> RegistrationResult:
    """Pose (x, y, z, yaw) that lays ``source`` (M, 3, object frame) onto ``target`` (N, 3,
    sensor frame), starting from ``initial_pose``; robust to target points of other things."""
    s = settings or IcpSettings()
    pose = np.asarray(initial_pose, dtype=np.float64).copy()
    source = np.asarray(source, dtype=np.float64)[:, :3]
    origin = pose[:3].copy()  # work near the origin for accurate distances
    target = np.asarray(target, dtype=np.float64)[:, :3] - origin
    if len(source) < s.min_matches or len(target) < s.min_matches:
        return RegistrationResult(pose, 0, 0, float("inf"), 0, False)
    gate, matches, inliers, residual = s.gate_start, 0, 0, float("inf")
    converged, iterations = False, 0
    for _ in range(s.max_iterations):
        iterations += 1
        moved = source @ rotation_z(pose[3]).T + (pose[:3] - origin)  # (M, 3)
        # only targets within the gate of the source's bounding box can be kept matches
        near = np.all((target >= moved.min(0) - gate) & (target <= moved.max(0) + gate), 1)
        candidates = target[near]
        if len(candidates) < s.min_matches:
            break
        index, distance = nearest_neighbours(moved, candidates)
        keep = distance <= gate
        inliers = int(keep.sum())
        if inliers >= s.min_matches and s.trim < 1.0:
            kept = distance[keep]
            k = int(np.ceil(s.trim * len(kept))) - 1
            keep &= distance <= np.partition(kept, k)[k]
        matches = int(keep.sum())
        if matches < s.min_matches:
            break
        d = distance[keep]
        residual = float(d.mean())
        weights = np.minimum(1.0, s.huber / np.maximum(d, 1e-9))
        src, dst = moved[keep], candidates[index[keep]]
        angle, cs, ct = _procrustes_2d(src[:, :2], dst[:, :2], weights)
        dz = float(np.average(dst[:, 2] - src[:, 2], weights=weights))
        c, sn = np.cos(angle), np.sin(angle)
        centre = pose[:2] - origin[:2] - cs
        new_xy = np.array([c * centre[0] - sn * centre[1], sn * centre[0] + c * centre[1]]) + ct
        step = np.hypot(*(new_xy - (pose[:2] - origin[:2])))
        pose[:2] = new_xy + origin[:2]
        pose[2] += dz
        pose[3] = float(normalize_angle(pose[3] + angle))
        if max(step, abs(dz), abs(angle)) < s.tolerance:
            if gate <= s.gate_end:
                converged = True
                break
            gate = s.gate_end  # settled under a wide gate: go straight to the final one
        else:
            gate = max(s.gate_end, gate * s.gate_decay)
    return RegistrationResult(pose, matches, inliers, residual, iterations, converged)
