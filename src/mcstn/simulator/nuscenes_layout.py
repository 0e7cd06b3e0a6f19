"""The nuScenes layout of a KITTI-format (synthetic) world (see :mod:`.layouts`).

``<out>/<version>/*.json`` (real field names, 32-hex tokens), key frames every ``key_every``-th
frame (2 Hz from 10 Hz), the others non-key sweeps; ``samples/LIDAR_TOP`` and
``sweeps/LIDAR_TOP`` ``.pcd.bin`` (float32 x 5: x, y, z, intensity 0-255, ring);
``num_lidar_pts`` counted in the key-frame scan; ``<out>/splits.json`` scene lists (train,
train_track, train_detect, val). LIDAR_TOP sits in the ego frame as in nuScenes (0.943 m
forward, 1.84 m up, yawed -90°). Times: µs; poses: metres, unit quaternions (w, x, y, z).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.data.tracklets import Tracklet
from mcstn.errors import DataError
from mcstn.geometry.boxes import points_in_box
from mcstn.simulator.layouts import (
    FRAME_PERIOD_US,
    boxes_to_world,
    ego_trajectory,
    scene_frames,
    write_json,
)

# KITTI class -> nuScenes devkit category
NUSCENES_CATEGORIES = {
    "Car": "vehicle.car",
    "Pedestrian": "human.pedestrian.adult",
    "Van": "vehicle.truck",
    "Cyclist": "vehicle.bicycle",
}
LIDAR_IN_EGO = {"translation": [0.943713, 0.0, 1.84023], "yaw": -math.pi / 2}
# the tables written record by record (sensor, category, visibility, ... are written whole)
RECORD_TABLES = (
    "log",
    "scene",
    "sample",
    "sample_data",
    "ego_pose",
    "calibrated_sensor",
    "sample_annotation",
    "instance",
)


def token(*parts) -> str:
    """A deterministic 32-hex nuScenes-style token of ``parts``."""
    return hashlib.md5("/".join(str(p) for p in parts).encode()).hexdigest()


def _pose_yaw(pose: np.ndarray) -> float:
    return math.atan2(pose[1, 0], pose[0, 0])


def _quat_yaw(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def _ring(points: np.ndarray, rings: int = 32) -> np.ndarray:
    """Ring index 0..rings-1 by elevation angle (a stand-in for the laser id)."""
    elev = np.arctan2(points[:, 2], np.linalg.norm(points[:, :2], axis=1) + 1e-9)
    if len(elev) == 0:
        return np.zeros(0, dtype=np.float32)
    lo, hi = float(elev.min()), float(elev.max())
    return np.round((elev - lo) / max(hi - lo, 1e-9) * (rings - 1)).astype(np.float32)


def _sensor_from_ego() -> np.ndarray:
    """The (4, 4) transform ego -> LIDAR_TOP of :data:`LIDAR_IN_EGO`."""
    ego_from_sensor = np.eye(4)
    ce, se = math.cos(LIDAR_IN_EGO["yaw"]), math.sin(LIDAR_IN_EGO["yaw"])
    ego_from_sensor[:2, :2] = [[ce, -se], [se, ce]]
    ego_from_sensor[:3, 3] = LIDAR_IN_EGO["translation"]
    return np.linalg.inv(ego_from_sensor)


@dataclass
class _Tree:
    """The record tables of a nuScenes tree being written, and what every scene shares."""

    out: Path
    categories: Mapping[str, str]
    cat_token: dict[str, str]
    sensor_token: str = token("sensor", "LIDAR_TOP")
    sensor_from_ego: np.ndarray = field(default_factory=_sensor_from_ego)
    tables: dict[str, list] = field(default_factory=lambda: {k: [] for k in RECORD_TABLES})
    annotations: int = 0


@dataclass
class _SceneTimes:
    """One scene's frames, key frames, sweep timestamps (µs) and log file name."""

    scene: int
    frames: list[int]
    keys: list[int]
    stamps: dict[int, int]
    logfile: str


def _add_scene_records(tree: _Tree, s: _SceneTimes) -> dict[int, str]:
    """The scene's log, calibrated_sensor, sample and scene records -> key frame -> sample
    token."""
    scene, keys, t = s.scene, s.keys, tree.tables
    log_tok, cs_tok = token("log", scene), token("calibrated_sensor", scene)
    t["log"].append(
        {
            "token": log_tok,
            "logfile": s.logfile,
            "vehicle": "n000",
            "date_captured": "2018-08-01",
            "location": "synthetic",
        }
    )
    t["calibrated_sensor"].append(
        {
            "token": cs_tok,
            "sensor_token": tree.sensor_token,
            "translation": list(LIDAR_IN_EGO["translation"]),
            "rotation": _quat_yaw(LIDAR_IN_EGO["yaw"]),
            "camera_intrinsic": [],
        }
    )
    sample_tok = {f: token("sample", scene, f) for f in keys}
    for j, f in enumerate(keys):
        t["sample"].append(
            {
                "token": sample_tok[f],
                "timestamp": s.stamps[f],
                "prev": sample_tok[keys[j - 1]] if j else "",
                "next": sample_tok[keys[j + 1]] if j + 1 < len(keys) else "",
                "scene_token": token("scene", scene),
            }
        )
    t["scene"].append(
        {
            "token": token("scene", scene),
            "log_token": log_tok,
            "nbr_samples": len(keys),
            "first_sample_token": sample_tok[keys[0]],
            "last_sample_token": sample_tok[keys[-1]],
            "name": f"scene-{scene:04d}",
            "description": "synthetic world converted from KITTI format",
        }
    )
    return sample_tok


def _write_sweep(out: Path, filename: str, points: np.ndarray) -> None:
    """One ``.pcd.bin``: x, y, z, intensity 0-255, ring (float32 little-endian)."""
    cloud = np.zeros((len(points), 5), dtype="<f4")
    cloud[:, :3] = points[:, :3]
    cloud[:, 3] = np.clip(points[:, 3], 0.0, 1.0) * 255.0
    cloud[:, 4] = _ring(points)
    (out / filename).parent.mkdir(parents=True, exist_ok=True)
    cloud.tofile(out / filename)


def _add_sweeps(
    tree: _Tree,
    kitti: KittiTracking,
    s: _SceneTimes,
    poses: np.ndarray,
    sample_tok: dict[int, str],
) -> dict[int, np.ndarray]:
    """Every frame's sweep file, ego_pose and sample_data record -> the key-frame scans."""
    scene, frames, keys, t = s.scene, s.frames, s.keys, tree.tables
    cs_tok = token("calibrated_sensor", scene)
    sd_tok = {f: token("sample_data", scene, f) for f in frames}
    key_set = set(keys)
    scans = {}
    for j, f in enumerate(frames):
        is_key = f in key_set
        following = [k for k in keys if k >= f]
        owner = sample_tok[following[0] if following else keys[-1]]
        folder = "samples" if is_key else "sweeps"
        filename = f"{folder}/LIDAR_TOP/{s.logfile}__LIDAR_TOP__{s.stamps[f]}.pcd.bin"
        points = kitti.load_scan(scene, f)
        if is_key:
            scans[f] = points
        _write_sweep(tree.out, filename, points)
        world_from_ego = poses[j] @ tree.sensor_from_ego
        t["ego_pose"].append(
            {
                "token": sd_tok[f],
                "timestamp": s.stamps[f],
                "rotation": _quat_yaw(_pose_yaw(world_from_ego)),
                "translation": world_from_ego[:3, 3].tolist(),
            }
        )
        t["sample_data"].append(
            {
                "token": sd_tok[f],
                "sample_token": owner,
                "ego_pose_token": sd_tok[f],
                "calibrated_sensor_token": cs_tok,
                "timestamp": s.stamps[f],
                "fileformat": "pcd",
                "is_key_frame": is_key,
                "height": 0,
                "width": 0,
                "filename": filename,
                "prev": sd_tok[frames[j - 1]] if j else "",
                "next": sd_tok[frames[j + 1]] if j + 1 < len(frames) else "",
            }
        )
    return scans


def _add_instance(
    tree: _Tree,
    scene: int,
    tr: Tracklet,
    sample_tok: dict[int, str],
    scans: dict[int, np.ndarray],
    pose_of: dict[int, np.ndarray],
) -> None:
    """The sample_annotation records of tracklet ``tr`` on the key frames (those of
    ``sample_tok``), and its instance (none when it has no key frame)."""
    t = tree.tables
    entries = [(f, b) for f, b in zip(tr.frames, tr.boxes) if f in sample_tok]
    if not entries:
        return
    inst = token("instance", scene, tr.track_id)
    ann_toks = [token("sample_annotation", scene, tr.track_id, f) for f, _ in entries]
    for j, (f, box) in enumerate(entries):
        world = boxes_to_world(box, pose_of[f])[0]
        npts = int(points_in_box(scans[f][:, :3], box).sum())
        t["sample_annotation"].append(
            {
                "token": ann_toks[j],
                "sample_token": sample_tok[f],
                "instance_token": inst,
                "visibility_token": "4",
                "attribute_tokens": [],
                "translation": world[:3].tolist(),
                "size": box[3:6].tolist(),  # (w, l, h)
                "rotation": _quat_yaw(float(world[6])),
                "prev": ann_toks[j - 1] if j else "",
                "next": ann_toks[j + 1] if j + 1 < len(entries) else "",
                "num_lidar_pts": npts,
                "num_radar_pts": 0,
            }
        )
    tree.annotations += len(entries)
    t["instance"].append(
        {
            "token": inst,
            "category_token": tree.cat_token[tree.categories[tr.category]],
            "nbr_annotations": len(entries),
            "first_annotation_token": ann_toks[0],
            "last_annotation_token": ann_toks[-1],
        }
    )


def _add_scene(
    tree: _Tree,
    kitti: KittiTracking,
    scene: int,
    tracklets: list[Tracklet],
    key_every: int,
    **motion: float,
) -> None:
    """Every record and sweep of one scene; ``motion``: speed, yaw_rate of the ego."""
    frames = scene_frames(kitti, scene)
    base_us = 1_533_000_000_000_000 + scene * 10_000_000_000
    times = _SceneTimes(
        scene,
        frames,
        frames[::key_every],
        {f: base_us + f * FRAME_PERIOD_US for f in frames},
        f"n000-synthetic-{scene:04d}",
    )
    sample_tok = _add_scene_records(tree, times)
    poses = ego_trajectory(frames, scene, **motion)
    scans = _add_sweeps(tree, kitti, times, poses, sample_tok)
    pose_of = dict(zip(frames, poses))
    for tr in tracklets:
        _add_instance(tree, scene, tr, sample_tok, scans, pose_of)


def _write_tables(tree: _Tree, table_dir: Path, cat_names: list[str]) -> None:
    """The record tables and the fixed ones (sensor, category, visibility, attribute, map)."""
    for name, rows in tree.tables.items():
        write_json(table_dir / f"{name}.json", rows)
    write_json(
        table_dir / "sensor.json",
        [{"token": tree.sensor_token, "channel": "LIDAR_TOP", "modality": "lidar"}],
    )
    write_json(
        table_dir / "category.json",
        [
            {"token": tree.cat_token[n], "name": n, "description": "", "index": i}
            for i, n in enumerate(cat_names)
        ],
    )
    write_json(
        table_dir / "visibility.json",
        [{"token": "4", "level": "v80-100", "description": "visibility of whole object"}],
    )
    write_json(table_dir / "attribute.json", [])
    write_json(table_dir / "map.json", [])


def _split_lists(names: list[str], val_scenes: Sequence[int] | None) -> dict[str, list[str]]:
    """Scene lists: ``val_scenes`` (default: the last 20 %, at least one) and the rest."""
    if val_scenes is None:
        n_val = max(1, round(0.2 * len(names))) if len(names) > 1 else 0
        val = names[len(names) - n_val :] if n_val else list(names)
    else:
        val = [f"scene-{int(s):04d}" for s in val_scenes]
    train = [n for n in names if n not in val] or list(names)
    return {"train": train, "train_track": train, "train_detect": train, "val": val}


def write_nuscenes(
    kitti: KittiTracking,
    out_dir: str | Path,
    version: str = "v1.0-trainval",
    key_every: int = 5,
    val_scenes: Sequence[int] | None = None,
    categories: Mapping[str, str] = NUSCENES_CATEGORIES,
    speed: float = 4.0,
    yaw_rate: float = 0.05,
) -> dict:
    """Write the nuScenes tree of a KITTI world (see the module doc); returns a summary."""
    if key_every < 1:
        raise DataError(f"key_every must be >= 1, got {key_every}")
    out = Path(out_dir)
    cat_names = sorted(set(categories.values()))
    cat_token = {name: token("category", name) for name in cat_names}
    tree = _Tree(out, categories, cat_token)
    by_scene: dict[int, list[Tracklet]] = {}
    for tr in kitti.tracklets:
        if tr.category in categories:
            by_scene.setdefault(int(tr.scene), []).append(tr)
    for scene in kitti.scenes:
        tracklets = by_scene.get(scene, [])
        _add_scene(tree, kitti, scene, tracklets, key_every, speed=speed, yaw_rate=yaw_rate)
    _write_tables(tree, out / version, cat_names)
    names = [f"scene-{s:04d}" for s in kitti.scenes]
    write_json(out / "splits.json", _split_lists(names, val_scenes))
    return {
        "format": "nuscenes",
        "root": str(out),
        "version": version,
        "split_file": str(out / "splits.json"),
        "scenes": len(names),
        "sweeps": len(tree.tables["sample_data"]),
        "samples": len(tree.tables["sample"]),
        "instances": len(tree.tables["instance"]),
        "annotations": tree.annotations,
    }
