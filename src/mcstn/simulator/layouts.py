"""Convert a KITTI-format (synthetic) world into the nuScenes or Waymo LiDAR-SOT layout.

The KITTI scans and boxes are in the sensor (velodyne) frame of each 10 Hz frame. The writers
invent a planar ego motion (:func:`ego_trajectory`: constant speed and yaw rate, one per
scene) to place them in a global/world frame, so that the readers
(:class:`~mcstn.data.nuscenes.NuScenesTracking`, :class:`~mcstn.data.waymo_sot.WaymoSOT`)
give back the KITTI sensor-frame boxes (nuScenes key frames; Waymo as given).

This module holds what both writers share and the entry points (:func:`convert_world`,
``--format`` options, :func:`run_format`); the writers are :mod:`.nuscenes_layout` (tables,
key frames and sweeps) and :mod:`.waymo_layout` (segments and the benchmark lists).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.data.scans import list_scans
from mcstn.errors import DataError

FORMATS = ("kitti", "nuscenes", "waymo-sot")
FRAME_PERIOD_US = 100_000  # 10 Hz


def ego_trajectory(
    frames: Sequence[int],
    scene: int = 0,
    speed: float = 4.0,
    yaw_rate: float = 0.05,
    origin: tuple[float, float, float] = (600.0, 1600.0, 0.0),
    period_s: float = 0.1,
) -> np.ndarray:
    """Sensor poses (T, 4, 4) (sensor -> world, metres) at ``frames`` (t = frame x period):
    constant ``speed`` (m/s) along the heading, constant ``yaw_rate`` (rad/s); start heading
    and position depend on ``scene``."""
    t = np.asarray(frames, dtype=np.float64) * period_s
    yaw0 = 0.7 * scene + 0.3
    start = np.asarray(origin, dtype=np.float64) + np.array([40.0 * scene, -25.0 * scene, 0.0])
    yaw = yaw0 + yaw_rate * t
    if abs(yaw_rate) > 1e-12:
        x = speed / yaw_rate * (np.sin(yaw) - np.sin(yaw0))
        y = -speed / yaw_rate * (np.cos(yaw) - np.cos(yaw0))
    else:
        x, y = speed * t * np.cos(yaw0), speed * t * np.sin(yaw0)
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    c, s = np.cos(yaw), np.sin(yaw)
    poses[:, 0, 0], poses[:, 0, 1], poses[:, 1, 0], poses[:, 1, 1] = c, -s, s, c
    poses[:, :3, 3] = start + np.stack([x, y, np.zeros_like(x)], -1)
    return poses


def boxes_to_world(boxes: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Sensor-frame boxes (N, 7) -> world boxes (N, 7) with a planar pose (4, 4)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 7)
    out = boxes.copy()
    out[:, :3] = boxes[:, :3] @ pose[:3, :3].T + pose[:3, 3]
    out[:, 6] = boxes[:, 6] + math.atan2(pose[1, 0], pose[0, 0])
    out[:, 6] = (out[:, 6] + np.pi) % (2 * np.pi) - np.pi
    return out


def scene_frames(kitti: KittiTracking, scene: int) -> list[int]:
    """The frame numbers of a scene's scans (sorted)."""
    folder = kitti.root / "velodyne" / f"{scene:04d}"
    frames = sorted(int(p.stem) for p in list_scans(folder) if p.stem.isdigit())
    if not frames:
        raise DataError(f"{folder}: no scans")
    return frames


def write_json(path: Path, data) -> None:
    """``data`` as indented JSON at ``path`` (folders created)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))


# ---------------------------------------------------------------------- entry points
def convert_world(
    kitti_root: str | Path, out_dir: str | Path, format: str = "nuscenes", **options
) -> dict:
    """Convert the KITTI tree at ``kitti_root`` (all scenes with labels; Car, Pedestrian, Van,
    Cyclist) to ``format`` ("nuscenes" or "waymo-sot") under ``out_dir``; ``options`` go to
    :func:`~.nuscenes_layout.write_nuscenes` / :func:`~.waymo_layout.write_waymo_sot`.
    Returns a summary dict."""
    from mcstn.simulator.nuscenes_layout import write_nuscenes  # (they import this module)
    from mcstn.simulator.waymo_layout import write_waymo_sot

    kitti = KittiTracking(kitti_root, split="all", category="all", scan_cache_size=0)
    if format == "nuscenes":
        return write_nuscenes(kitti, out_dir, **options)
    if format == "waymo-sot":
        return write_waymo_sot(kitti, out_dir, **options)
    raise DataError(f"unknown format {format!r}: use nuscenes or waymo-sot")


def register_format_options(parser, format_option: bool = True) -> None:
    """Add ``--format`` (kitti | nuscenes | waymo-sot; left out with ``format_option=False``
    when the parser has its own) and ``--nuscenes-version`` to an argparse parser."""
    if format_option:
        parser.add_argument(
            "--format",
            choices=FORMATS,
            default="kitti",
            help="layout of the written world: KITTI tracking (default), nuScenes, Waymo SOT",
        )
    parser.add_argument(
        "--nuscenes-version",
        default="v1.0-trainval",
        help="nuScenes table folder name (with --format nuscenes)",
    )


def run_format(args, kitti_root: str | Path, out_dir: str | Path) -> dict | None:
    """Convert ``kitti_root`` to ``args.format`` under ``out_dir``; None for ``kitti``."""
    fmt = getattr(args, "format", "kitti")
    if fmt == "kitti":
        return None
    version = getattr(args, "nuscenes_version", "v1.0-trainval")
    options = {"version": version} if fmt == "nuscenes" else {}
    return convert_world(kitti_root, out_dir, format=fmt, **options)


__all__ = [
    "FORMATS",
    "boxes_to_world",
    "convert_world",
    "ego_trajectory",
    "register_format_options",
    "run_format",
    "scene_frames",
    "write_json",
]
