"""Robust rigid registration of an object's points onto a new scan: yaw + translation ICP.

The pose ``(x, y, z, yaw)`` maps a point ``p`` of the source (object) frame to the sensor
frame as ``R_z(yaw) p + (x, y, z)``. Each iteration matches every source point to its nearest
target point in 3D, keeps the matches closer than the gate and within the ``trim`` quantile,
weighs them with Huber weights, and solves yaw and x/y in closed form in the ground plane
(weighted 2D Procrustes, point-to-point) and z as the weighted mean vertical residual. The
gate shrinks every iteration, and at once to its final width when the pose has settled.
Nearest neighbours on voxel-thinned clouds (a few hundred source points against a few thousand
target points): by small_gicp's k-d tree, built once per call, when that optional library is
installed (extra ``registration``; exact nearest neighbours), else by brute force in numpy
(float32 distances: rare near-ties resolved differently). docs/registration.md has the timings.
"""

from __future__ import annotations

import importlib.util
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
    cells -= cells.min(0)  # one int64 key per cell (x-major), = np.unique(cells, axis=0)
    span = cells.max(0) + 1
    keys = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    _, first = np.unique(keys, return_index=True)
    return points[order[np.sort(first)]]


def nearest_neighbours(queries: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index (Q,) and Euclidean distance (Q,) of each query's nearest target (brute force).
    Both clouds should be near the origin (the squared-norm expansion loses digits far away)."""
    q32, t32 = queries.astype(np.float32), targets.astype(np.float32)
    d2 = np.einsum("ij,ij->i", t32, t32)[None, :] - 2.0 * (q32 @ t32.T)  # + |q|², same argmin
    index = np.argmin(d2, axis=1)
    distance = np.linalg.norm(targets[index] - queries, axis=1)
    return index, distance


class BruteForceSearch:
    """Targets within the gate of the moved source's bounding box, searched exhaustively."""

    def __init__(self, target: np.ndarray) -> None:
        self.target = target

    def nearest(self, moved: np.ndarray, gate: float, min_matches: int):
        """Nearest target (M, 3) and distance (M,) of each moved point, or None when fewer than
        ``min_matches`` targets lie within ``gate`` of the moved points' bounding box."""
        target = self.target
        near = np.all((target >= moved.min(0) - gate) & (target <= moved.max(0) + gate), 1)
        candidates = target[near]
        if len(candidates) < min_matches:
            return None
        index, distance = nearest_neighbours(moved, candidates)
        return candidates[index], distance


def _distinct(index: np.ndarray) -> int:
    """How many different values ``index`` (K,) holds (= np.unique(index).size, faster)."""
    return 0 if index.size == 0 else int(np.count_nonzero(np.diff(np.sort(index)))) + 1


class KdTreeSearch(BruteForceSearch):
    """A k-d tree over all targets; matches farther than the gate come back at distance inf.
    Any target within the gate lies in the gated bounding box, so the kept matches are the
    brute-force ones (up to its float32 near-ties); the box is counted only when the kept
    matches reach fewer than ``min_matches`` distinct targets, the one case where it decides."""

    def __init__(self, target: np.ndarray, library: str) -> None:
        super().__init__(target)
        self.library = library
        if library == "small_gicp":
            import small_gicp

            self.tree = small_gicp.KdTree(target)  # one thread
        elif library == "scipy":
            from scipy.spatial import cKDTree

            self.tree = cKDTree(target)
        else:
            raise ValueError(f"unknown neighbour search {library!r}")

    def nearest(self, moved: np.ndarray, gate: float, min_matches: int):
        bound = gate * (1.0 + 1e-6) + 1e-9  # a hair wider: the gate test below decides
        if self.library == "small_gicp":  # k = 1: the nearest, as arrays (not Python lists)
            index, squared = self.tree.batch_knn_search(moved, 1)
            index, found = index[:, 0], squared[:, 0] <= bound * bound
        else:
            _, index = self.tree.query(moved, k=1, distance_upper_bound=bound)
            found = index < len(self.target)
        index = np.where(found, index, 0)
        matched = self.target[index]
        distance = np.where(found, np.linalg.norm(matched - moved, axis=1), np.inf)
        if _distinct(index[distance <= gate]) < min_matches:  # distinct kept targets
            lower, upper = moved.min(0) - gate, moved.max(0) + gate
            near = np.all((self.target >= lower) & (self.target <= upper), 1)
            if np.count_nonzero(near) < min_matches:
                return None
        return matched, distance


KD_TREES = ("small_gicp", "scipy")  # the libraries KdTreeSearch can use
# the search register_points uses: small_gicp's tree where installed (about 1.1x faster ICP on
# real scans, docs/registration.md; scipy's is not faster there), else brute force
NEIGHBOUR_SEARCH = "small_gicp" if importlib.util.find_spec("small_gicp") else "brute"


def neighbour_search(target: np.ndarray, name: str | None = None):
    """The nearest-neighbour search over ``target`` (N, 3) named ``name`` (default
    :data:`NEIGHBOUR_SEARCH`): "brute" or a library of :data:`KD_TREES`."""
    name = name or NEIGHBOUR_SEARCH
    return BruteForceSearch(target) if name == "brute" else KdTreeSearch(target, name)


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
    search = neighbour_search(target)
    for _ in range(s.max_iterations):
        iterations += 1
        moved = source @ rotation_z(pose[3]).T + (pose[:3] - origin)  # (M, 3)
        # only targets within the gate of the source's bounding box can be kept matches
        found = search.nearest(moved, gate, s.min_matches)
        if found is None:
            break
        matched, distance = found
        keep = distance <= gate
        inliers = int(np.count_nonzero(keep))
        if inliers >= s.min_matches and s.trim < 1.0:
            kept = distance[keep]
            k = int(np.ceil(s.trim * len(kept))) - 1
            keep &= distance <= np.partition(kept, k)[k]
        kept_rows = np.flatnonzero(keep)  # one integer index for the three takes below
        matches = len(kept_rows)
        if matches < s.min_matches:
            break
        d = distance[kept_rows]
        residual = float(d.mean())
        weights = np.minimum(1.0, s.huber / np.maximum(d, 1e-9))
        src, dst = moved[kept_rows], matched[kept_rows]
        angle, cs, ct = _procrustes_2d(src[:, :2], dst[:, :2], weights)
        dz = float(((dst[:, 2] - src[:, 2]) * weights).sum() / weights.sum())  # = np.average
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


def points_within(source: np.ndarray, target: np.ndarray, pose: np.ndarray, gate: float) -> int:
    """How many ``source`` points (M, 3, object frame) laid at ``pose`` (x, y, z (m), yaw (rad),
    or a (7,) box) lie within ``gate`` metres of a ``target`` point (N, 3): the fit of a pose."""
    return fits_of_poses(source, target, [pose], gate)[0]


def fits_of_poses(source: np.ndarray, target: np.ndarray, poses, gate: float) -> list[int]:
    """:func:`points_within` of each of ``poses`` (one neighbour search over ``target``, near
    the first pose's position like :func:`register_points`)."""
    source = np.asarray(source, dtype=np.float64)[:, :3]
    target = np.asarray(target, dtype=np.float64)[:, :3]
    poses = [np.asarray(pose, dtype=np.float64) for pose in poses]
    poses = [pose[[0, 1, 2, 6]] if pose.shape == (7,) else pose for pose in poses]
    if len(source) == 0 or len(target) == 0:
        return [0] * len(poses)
    origin = poses[0][:3]
    search = neighbour_search(target - origin)
    counts = []
    for pose in poses:
        moved = source @ rotation_z(pose[3]).T + (pose[:3] - origin)
        found = search.nearest(moved, gate, 1)
        counts.append(0 if found is None else int(np.count_nonzero(found[1] <= gate)))
    return counts
