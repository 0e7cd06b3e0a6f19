"""Each scan's sensor pose in a KITTI tracking tree, for the test-time stages that use the
sensor's ego motion (design §3.11).

A pose is the (4, 4) float64 matrix that takes a point of the scan's sensor frame into the
scene's first scan's (:mod:`mcstn.data.poses`). Where they come from is ``data.poses``:

- ``"file"``: the tree's ``poses/SSSS.txt`` (one line per frame, frame order; ``mcstn synth``
  and ``mcstn mine`` write it), or none for a scene without one;
- ``"estimate"``: KISS-ICP run once over the scene's scans in frame order (the ``odometry``
  extra; a scan that cannot be read gets no pose, the others keep theirs);
- ``"auto"``: the file where there is one, else estimated where ``kiss-icp`` is installed,
  else none;
- ``"none"``: never a pose.

A scene's poses are read or estimated the first time one of its scans asks, then kept.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

import numpy as np

from mcstn.data.poses import OnlineOdometry, estimate_poses, read_poses
from mcstn.data.scans import SCAN_SUFFIXES, read_scan
from mcstn.errors import DataError, ScanError

POSE_SOURCES = ("auto", "file", "estimate", "none")
_log = logging.getLogger(__name__)


def kiss_icp_installed() -> bool:
    """Whether the optional ``kiss-icp`` package (the ``odometry`` extra) can be imported."""
    return importlib.util.find_spec("kiss_icp") is not None


class ScenePoses:
    """The sensor poses of a KITTI tracking tree's scenes, by (scene, frame)."""

    def __init__(self, root: str | Path, source: str = "auto") -> None:
        if source not in POSE_SOURCES:
            raise DataError(f"data.poses must be one of {POSE_SOURCES}, got {source!r}")
        self.root, self.source = Path(root), source
        self._scenes: dict[int, dict[int, np.ndarray]] = {}
        self.estimated: set[int] = set()  # scenes whose poses KISS-ICP estimated

    def pose(self, scene: int, frame: int) -> np.ndarray | None:
        """(4, 4) the pose of ``frame``'s scan in ``scene`` (into the scene's first scan's
        sensor frame, metres), or None where there is none."""
        scene = int(scene)
        if scene not in self._scenes:
            self._scenes[scene] = self._load(scene)
        return self._scenes[scene].get(int(frame))

    def _load(self, scene: int) -> dict[int, np.ndarray]:
        if self.source == "none":
            return {}
        path = self.root / "poses" / f"{scene:04d}.txt"
        if self.source in ("file", "auto") and path.is_file():
            return self._read(path, scene)
        if self.source == "file" or (self.source == "auto" and not kiss_icp_installed()):
            return {}
        return self._estimate(scene)

    def _read(self, path: Path, scene: int) -> dict[int, np.ndarray]:
        """The poses file of ``scene``: one line per frame from frame 0; :class:`DataError`
        where it has fewer lines than the scene has frames."""
        poses = read_poses(path)
        files = scene_scan_files(self.root, scene)
        if files and len(poses) <= files[-1][0]:
            raise DataError(
                f"{path}: {len(poses)} poses for scans up to frame {files[-1][0]} (one line "
                "per frame, from frame 0); check that the poses belong to this scene, or set "
                "data.poses=estimate or none"
            )
        return dict(enumerate(poses))

    def _estimate(self, scene: int) -> dict[int, np.ndarray]:
        """KISS-ICP over the scene's readable scans in frame order (frame -> pose)."""
        frames, scans = [], []
        for frame, path in scene_scan_files(self.root, scene):
            try:
                scans.append(read_scan(path))
            except ScanError as exc:
                _log.warning("scene %d: no pose for frame %d (%s)", scene, frame, exc)
                continue
            frames.append(frame)
        if not scans:
            return {}
        poses = estimate_poses(scans)
        self.estimated.add(scene)
        return dict(zip(frames, poses))


class StreamPoses:
    """The poses of a scan sequence read in order (``mcstn track --poses``): ``source`` is a
    poses file (one line per scan), ``"estimate"`` (KISS-ICP scan by scan, causal), ``"auto"``
    (estimated where ``kiss-icp`` is installed, else none) or ``"none"``. ``pose(frame,
    points)`` must be asked in frame order; a frame is registered once (asking again for the
    last frame returns its pose), and an unreadable frame that is never asked gets none."""

    def __init__(self, source: str, n_scans: int) -> None:
        self.source = source
        self._file: np.ndarray | None = None
        self._odometry: OnlineOdometry | None = None
        self._last: tuple[int, np.ndarray] | None = None
        if source == "auto":
            source = "estimate" if kiss_icp_installed() else "none"
        if source == "estimate":
            self._odometry = OnlineOdometry()
        elif source != "none":
            self._file = read_poses(source, n_scans=n_scans)

    @property
    def available(self) -> bool:
        """Whether any pose will come (a file, or KISS-ICP)."""
        return self._file is not None or self._odometry is not None

    def pose(self, frame: int, points: np.ndarray) -> np.ndarray | None:
        """(4, 4) the pose of scan ``frame`` (``points`` (N, >=3) its scan), or None."""
        if self._file is not None:
            return self._file[frame]
        if self._odometry is None:
            return None
        if self._last is not None and self._last[0] == frame:
            return self._last[1]
        if self._last is not None and frame < self._last[0]:
            raise DataError(
                f"poses are estimated in frame order: frame {frame} after {self._last[0]}"
            )
        self._last = (frame, self._odometry.register(points))
        return self._last[1]


def scene_scan_files(root: str | Path, scene: int) -> list[tuple[int, Path]]:
    """(frame, path) of every scan file in ``velodyne/SSSS/``, in frame order."""
    folder = Path(root) / "velodyne" / f"{int(scene):04d}"
    if not folder.is_dir():
        return []
    found: dict[int, Path] = {}
    for suffix in SCAN_SUFFIXES:  # the reader's order where a frame has two files
        for path in folder.glob(f"*{suffix}"):
            if path.stem.isdigit():
                found.setdefault(int(path.stem), path)
    return sorted(found.items())


__all__ = ["POSE_SOURCES", "ScenePoses", "StreamPoses", "kiss_icp_installed", "scene_scan_files"]
