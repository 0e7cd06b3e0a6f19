"""Sensor poses of a scan sequence in the KITTI odometry format, and their estimation.

The file holds one line per scan, 12 numbers: the 3x4 matrix ``[R | t]`` (row-major) that
takes a point from scan i's sensor frame into scan 0's sensor frame (metres), so line 0 is the
identity. In memory poses are (T, 4, 4) float64 homogeneous matrices of the same meaning:
``p_0 = poses[i] @ [p_i, 1]``.

:func:`estimate_poses` (and :class:`OnlineOdometry`, scan by scan) registers the scans with
KISS-ICP (the ``kiss-icp`` package, a dependency where it has wheels), imported only
when called.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from mcstn.atomic import atomic_write
from mcstn.errors import DataError

EXTRA = "odometry"
_ORTHO_TOL = 1e-3  # largest |R^T R - I| entry of a rotation read from a file or given


def not_a_rotation(rotation: np.ndarray) -> float | None:
    """None where ``rotation`` (3, 3) is a rotation (orthonormal within 1e-3, determinant
    positive), else its largest |R^T R - I| entry (a reflection: that or 0)."""
    err = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    return err if err > _ORTHO_TOL or np.linalg.det(rotation) < 0 else None


def read_poses(path: str | Path, n_scans: int | None = None) -> np.ndarray:
    """Read a KITTI odometry poses file as (T, 4, 4) float64 (scan i's sensor frame into
    scan 0's, metres). :class:`DataError` naming the file and line for a line without 12
    numbers, a non-finite value or a matrix whose 3x3 part is not a rotation; with
    ``n_scans`` also when the number of poses differs from the number of scans."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DataError(f"{path}: poses file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read poses ({exc})") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        rows.append(_parse_line(line, f"{path}:{number}"))
    if not rows:
        raise DataError(f"{path}: no poses (expected one line of 12 numbers per scan)")
    if n_scans is not None and len(rows) != int(n_scans):
        raise DataError(
            f"{path}: {len(rows)} poses for {n_scans} scans (one line per scan, in scan order); "
            "check that the poses belong to this scan folder"
        )
    return np.stack(rows)


def _parse_line(line: str, where: str) -> np.ndarray:
    fields = line.split()
    if len(fields) != 12:
        raise DataError(
            f"{where}: expected 12 numbers (a 3x4 row-major [R | t]), got {len(fields)}"
        )
    try:
        values = np.array([float(v) for v in fields])
    except ValueError:
        raise DataError(f"{where}: not a number in {line.strip()!r}") from None
    if not np.all(np.isfinite(values)):
        raise DataError(f"{where}: non-finite value in the pose")
    pose = np.eye(4)
    pose[:3] = values.reshape(3, 4)
    err = not_a_rotation(pose[:3, :3])
    if err is not None:
        raise DataError(f"{where}: the 3x3 part is not a rotation (|R^T R - I| = {err:.2g})")
    return pose


def write_poses(path: str | Path, poses: np.ndarray | Iterable[np.ndarray]) -> None:
    """Write (T, 4, 4) or (T, 3, 4) poses as a KITTI odometry file (12 numbers a line,
    ``%.9e``), atomically."""
    arr = np.asarray(list(poses) if not isinstance(poses, np.ndarray) else poses, float)
    if arr.ndim != 3 or arr.shape[1:] not in ((4, 4), (3, 4)):
        raise DataError(f"poses must have shape (T, 4, 4) or (T, 3, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{path}: poses hold non-finite values")
    text = "".join(" ".join(f"{v:.9e}" for v in m[:3].reshape(-1)) + "\n" for m in arr)
    atomic_write(path, lambda fh: fh.write(text.encode("ascii")))


def relative_to_first(world_from_sensor: np.ndarray) -> np.ndarray:
    """(T, 4, 4) sensor-to-world poses -> (T, 4, 4) poses into the first scan's sensor frame
    (``inv(W_0) @ W_i``), the meaning of a poses file."""
    world = np.asarray(world_from_sensor, dtype=np.float64)
    return np.linalg.inv(world[0])[None] @ world


def planar_poses(xyz_yaw: np.ndarray) -> np.ndarray:
    """(T, 4) sensor poses (x, y, z m, yaw rad about +z) in a world frame -> (T, 4, 4)
    sensor-to-world matrices."""
    arr = np.asarray(xyz_yaw, dtype=np.float64)
    out = np.tile(np.eye(4), (len(arr), 1, 1))
    c, s = np.cos(arr[:, 3]), np.sin(arr[:, 3])
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, :3, 3] = arr[:, :3]
    return out


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (N, >=3) through one (4, 4) pose -> (N, 3) float64 (metres)."""
    xyz = np.asarray(points, dtype=np.float64)[:, :3]
    return xyz @ pose[:3, :3].T + pose[:3, 3]


def path_length(poses: np.ndarray) -> float:
    """Distance (m) the sensor travels along the poses (sum of the steps between scans)."""
    steps = np.diff(np.asarray(poses)[:, :3, 3], axis=0)
    return float(np.linalg.norm(steps, axis=1).sum()) if len(steps) else 0.0


class OnlineOdometry:
    """Scan-by-scan KISS-ICP (default settings, ``voxel_size`` m voxels, no deskewing): each
    ``register(scan)`` returns that scan's pose (4, 4) in the first registered scan's frame,
    from that scan and the ones before it only. :class:`DataError` naming the extra when
    ``kiss-icp`` is not installed."""

    def __init__(
        self, max_range: float = 100.0, min_range: float = 0.0, voxel_size: float = 1.0
    ) -> None:
        try:
            from kiss_icp.config import load_config
            from kiss_icp.kiss_icp import KissICP
        except ImportError:
            raise DataError(
                "estimating poses needs the kiss-icp package (a dependency of mcstn where it "
                "has wheels): pip install kiss-icp, or give the poses file (--poses)"
            ) from None
        config = load_config(None)
        config.data.max_range, config.data.min_range = float(max_range), float(min_range)
        config.data.deskew = False
        config.mapping.voxel_size = float(voxel_size)
        self._odometry = KissICP(config)
        self._first_inverse: np.ndarray | None = None

    def register(self, scan: np.ndarray) -> np.ndarray:
        """The pose (4, 4) float64 of ``scan`` ((N, >=3), its sensor frame, metres)."""
        xyz = np.ascontiguousarray(np.asarray(scan)[:, :3], dtype=np.float64)
        self._odometry.register_frame(xyz, np.empty(0))
        pose = np.array(self._odometry.last_pose, dtype=np.float64)
        if self._first_inverse is None:
            self._first_inverse = np.linalg.inv(pose)
        return self._first_inverse @ pose


def estimate_poses(
    scans: Iterable[np.ndarray],
    max_range: float = 100.0,
    min_range: float = 0.0,
    voxel_size: float = 1.0,
    progress=None,
) -> np.ndarray:
    """Poses (T, 4, 4) of the scans (each (N, >=3), its sensor frame, metres) estimated by
    KISS-ICP (:class:`OnlineOdometry`), in the first scan's frame. ``progress(i)`` is called
    after each scan. :class:`DataError` naming the extra when ``kiss-icp`` is not
    installed."""
    odometry = OnlineOdometry(max_range, min_range, voxel_size)
    poses = []
    for i, scan in enumerate(scans):
        poses.append(odometry.register(scan))
        if progress is not None:
            progress(i)
    if not poses:
        raise DataError("no scans to estimate poses from")
    return np.stack(poses)


def yaw_of(pose: np.ndarray) -> float:
    """Heading (rad about +z) of a pose's x axis, ignoring pitch and roll."""
    return math.atan2(float(pose[1, 0]), float(pose[0, 0]))


__all__ = [
    "EXTRA",
    "OnlineOdometry",
    "estimate_poses",
    "not_a_rotation",
    "path_length",
    "planar_poses",
    "read_poses",
    "relative_to_first",
    "transform_points",
    "write_poses",
    "yaw_of",
]
