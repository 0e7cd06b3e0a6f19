"""Convert a KITTI-format (synthetic) world into the nuScenes or Waymo LiDAR-SOT layout.

The KITTI scans and boxes are in the sensor (velodyne) frame of each 10 Hz frame. The writers
invent a planar ego motion (:func:`ego_trajectory`: constant speed and yaw rate, one per
scene) to place them in a global/world frame, so that the readers
(:class:`~mcstn.data.nuscenes.NuScenesTracking`, :class:`~mcstn.data.waymo_sot.WaymoSOT`)
give back the KITTI sensor-frame boxes (nuScenes key frames; Waymo as given).

* nuScenes: ``<out>/<version>/*.json`` (real field names, 32-hex tokens), key frames every
  ``key_every``-th frame (2 Hz from 10 Hz), the others non-key sweeps; ``samples/LIDAR_TOP``
  and ``sweeps/LIDAR_TOP`` ``.pcd.bin`` (float32 x 5: x, y, z, intensity 0-255, ring);
  ``num_lidar_pts`` counted in the key-frame scan; ``<out>/splits.json`` scene lists
  (train, train_track, train_detect, val). LIDAR_TOP sits in the ego frame as in nuScenes
  (0.943 m forward, 1.84 m up, yawed -90°).
* Waymo LiDAR-SOT: ``pc/raw_pc``, ``gt_info`` npz per segment with points and boxes in each
  frame's vehicle frame, as in the real benchmark (the synthetic vehicle frame = the sensor
  frame), ``ego_info`` (vehicle -> world pose per frame) and ``benchmark/validation/<class>/``;
  easy / medium / hard = thirds of each class's tracklets by first-frame point count
  (most points = easy).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.data.scans import list_scans
from mcstn.errors import DataError
from mcstn.geometry.boxes import points_in_box

FORMATS = ("kitti", "nuscenes", "waymo-sot")
FRAME_PERIOD_US = 100_000  # 10 Hz
# KITTI class -> nuScenes devkit category / Waymo LiDAR-SOT class
NUSCENES_CATEGORIES = {
    "Car": "vehicle.car",
    "Pedestrian": "human.pedestrian.adult",
    "Van": "vehicle.truck",
    "Cyclist": "vehicle.bicycle",
}
WAYMO_CLASSES = {
    "Car": "vehicle",
    "Van": "vehicle",
    "Pedestrian": "pedestrian",
    "Cyclist": "cyclist",
}
LIDAR_IN_EGO = {"translation": [0.943713, 0.0, 1.84023], "yaw": -math.pi / 2}


def token(*parts) -> str:
    """A deterministic 32-hex nuScenes-style token of ``parts``."""
    return hashlib.md5("/".join(str(p) for p in parts).encode()).hexdigest()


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


def _scene_frames(kitti: KittiTracking, scene: int) -> list[int]:
    folder = kitti.root / "velodyne" / f"{scene:04d}"
    frames = sorted(int(p.stem) for p in list_scans(folder) if p.stem.isdigit())
    if not frames:
        raise DataError(f"{folder}: no scans")
    return frames


def _write_json(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))


# ---------------------------------------------------------------------- nuScenes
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
    t: dict[str, list] = {
        k: []
        for k in (
            "log",
            "scene",
            "sample",
            "sample_data",
            "ego_pose",
            "calibrated_sensor",
            "sample_annotation",
            "instance",
        )
    }
    sensor_token = token("sensor", "LIDAR_TOP")
    cat_names = sorted(set(categories.values()))
    cat_token = {name: token("category", name) for name in cat_names}
    ego_from_sensor = np.eye(4)
    ce, se = math.cos(LIDAR_IN_EGO["yaw"]), math.sin(LIDAR_IN_EGO["yaw"])
    ego_from_sensor[:2, :2] = [[ce, -se], [se, ce]]
    ego_from_sensor[:3, 3] = LIDAR_IN_EGO["translation"]
    sensor_from_ego = np.linalg.inv(ego_from_sensor)
    by_scene: dict[int, list] = {}
    for tr in kitti.tracklets:
        if tr.category in categories:
            by_scene.setdefault(int(tr.scene), []).append(tr)
    n_annotations = 0
    for scene in kitti.scenes:
        frames = _scene_frames(kitti, scene)
        name = f"scene-{scene:04d}"
        logfile = f"n000-synthetic-{scene:04d}"
        base_us = 1_533_000_000_000_000 + scene * 10_000_000_000
        stamps = {f: base_us + f * FRAME_PERIOD_US for f in frames}
        keys = frames[::key_every]
        log_tok, cs_tok = token("log", scene), token("calibrated_sensor", scene)
        t["log"].append(
            {
                "token": log_tok,
                "logfile": logfile,
                "vehicle": "n000",
                "date_captured": "2018-08-01",
                "location": "synthetic",
            }
        )
        t["calibrated_sensor"].append(
            {
                "token": cs_tok,
                "sensor_token": sensor_token,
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
                    "timestamp": stamps[f],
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
                "name": name,
                "description": "synthetic world converted from KITTI format",
            }
        )
        poses = ego_trajectory(frames, scene, speed=speed, yaw_rate=yaw_rate)
        sd_tok = {f: token("sample_data", scene, f) for f in frames}
        key_set = set(keys)
        scans = {}
        for j, f in enumerate(frames):
            is_key = f in key_set
            following = [k for k in keys if k >= f]
            owner = sample_tok[following[0] if following else keys[-1]]
            folder = "samples" if is_key else "sweeps"
            filename = f"{folder}/LIDAR_TOP/{logfile}__LIDAR_TOP__{stamps[f]}.pcd.bin"
            points = kitti.load_scan(scene, f)
            if is_key:
                scans[f] = points
            cloud = np.zeros((len(points), 5), dtype="<f4")
            cloud[:, :3] = points[:, :3]
            cloud[:, 3] = np.clip(points[:, 3], 0.0, 1.0) * 255.0
            cloud[:, 4] = _ring(points)
            (out / filename).parent.mkdir(parents=True, exist_ok=True)
            cloud.tofile(out / filename)
            world_from_ego = poses[j] @ sensor_from_ego
            t["ego_pose"].append(
                {
                    "token": sd_tok[f],
                    "timestamp": stamps[f],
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
                    "timestamp": stamps[f],
                    "fileformat": "pcd",
                    "is_key_frame": is_key,
                    "height": 0,
                    "width": 0,
                    "filename": filename,
                    "prev": sd_tok[frames[j - 1]] if j else "",
                    "next": sd_tok[frames[j + 1]] if j + 1 < len(frames) else "",
                }
            )
        pose_of = dict(zip(frames, poses))
        for tr in by_scene.get(scene, []):
            entries = [(f, b) for f, b in zip(tr.frames, tr.boxes) if f in key_set]
            if not entries:
                continue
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
            n_annotations += len(entries)
            t["instance"].append(
                {
                    "token": inst,
                    "category_token": cat_token[categories[tr.category]],
                    "nbr_annotations": len(entries),
                    "first_annotation_token": ann_toks[0],
                    "last_annotation_token": ann_toks[-1],
                }
            )
    table_dir = out / version
    for name, rows in t.items():
        _write_json(table_dir / f"{name}.json", rows)
    _write_json(
        table_dir / "sensor.json",
        [{"token": sensor_token, "channel": "LIDAR_TOP", "modality": "lidar"}],
    )
    _write_json(
        table_dir / "category.json",
        [
            {"token": cat_token[n], "name": n, "description": "", "index": i}
            for i, n in enumerate(cat_names)
        ],
    )
    _write_json(
        table_dir / "visibility.json",
        [{"token": "4", "level": "v80-100", "description": "visibility of whole object"}],
    )
    _write_json(table_dir / "attribute.json", [])
    _write_json(table_dir / "map.json", [])
    names = [f"scene-{s:04d}" for s in kitti.scenes]
    if val_scenes is None:
        n_val = max(1, round(0.2 * len(names))) if len(names) > 1 else 0
        val = names[len(names) - n_val :] if n_val else list(names)
    else:
        val = [f"scene-{int(s):04d}" for s in val_scenes]
    train = [n for n in names if n not in val] or list(names)
    splits = {"train": train, "train_track": train, "train_detect": train, "val": val}
    _write_json(out / "splits.json", splits)
    return {
        "format": "nuscenes",
        "root": str(out),
        "version": version,
        "split_file": str(out / "splits.json"),
        "scenes": len(names),
        "sweeps": len(t["sample_data"]),
        "samples": len(t["sample"]),
        "instances": len(t["instance"]),
        "annotations": n_annotations,
    }


# ---------------------------------------------------------------------- Waymo LiDAR-SOT
def write_waymo_sot(
    kitti: KittiTracking,
    out_dir: str | Path,
    classes: Mapping[str, str] = WAYMO_CLASSES,
    min_frames: int = 2,
    speed: float = 4.0,
    yaw_rate: float = 0.05,
    origin: tuple[float, float, float] = (30.0, -20.0, 0.0),
) -> dict:
    """Write the LiDAR-SOT tree of a KITTI world (see the module doc); returns a summary."""
    out = Path(out_dir)
    type_codes = {"vehicle": 1, "pedestrian": 2, "cyclist": 4}
    bench: dict[str, list[tuple[int, dict]]] = {}
    for scene in kitti.scenes:
        frames = _scene_frames(kitti, scene)
        segment = f"segment-synthetic-{scene:04d}_with_camera_labels"
        poses = ego_trajectory(frames, scene, speed=speed, yaw_rate=yaw_rate, origin=origin)
        pose_of = dict(zip(frames, poses))
        n = max(frames) + 1
        bboxes = [[] for _ in range(n)]
        ids = [[] for _ in range(n)]
        types = [[] for _ in range(n)]
        clouds = {}
        for f in frames:  # each frame's vehicle frame, as the real benchmark stores them
            clouds[str(f)] = kitti.load_scan(scene, f)[:, :3].astype(np.float32)
        for tr in kitti.tracklets:
            if int(tr.scene) != scene or tr.category not in classes:
                continue
            cls = classes[tr.category]
            obj = str(tr.track_id)
            for f, box in zip(tr.frames, tr.boxes):
                if f not in pose_of:
                    continue
                b = np.asarray(box, dtype=np.float64)  # vehicle frame: [x, y, z, yaw, l, w, h]
                bboxes[f].append([b[0], b[1], b[2], b[6], b[4], b[3], b[5]])
                ids[f].append(obj)
                types[f].append(type_codes.get(cls, 0))
            kept = [f for f in tr.frames if f in pose_of]
            if len(kept) >= min_frames:
                first = kept[0]
                scan = kitti.load_scan(scene, first)[:, :3]
                npts = int(points_in_box(scan, tr.boxes[tr.frames.index(first)]).sum())
                entry = {"id": obj, "segment_name": segment, "frame_range": [first, kept[-1]]}
                bench.setdefault(cls, []).append((npts, entry))
        (out / "pc" / "raw_pc").mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "pc" / "raw_pc" / f"{segment}.npz", **clouds)
        (out / "gt_info").mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            out / "gt_info" / f"{segment}.npz",
            bboxes=_object_array([np.asarray(b, dtype=np.float64).reshape(-1, 7) for b in bboxes]),
            ids=_object_array([np.asarray(i, dtype=object) for i in ids]),
            types=_object_array([np.asarray(c, dtype=np.int64) for c in types]),
        )
        (out / "ego_info").mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            out / "ego_info" / f"{segment}.npz", **{str(f): pose_of[f] for f in frames}
        )
    counts = {}
    for cls, items in bench.items():
        folder = out / "benchmark" / "validation" / cls
        entries = [e for _, e in items]
        _write_json(folder / "bench_list.json", entries)
        order = sorted(items, key=lambda ie: (-ie[0], ie[1]["segment_name"], ie[1]["id"]))
        parts = np.array_split(np.arange(len(order)), 3)
        for diff, part in zip(("easy", "medium", "hard"), parts):
            _write_json(folder / f"{diff}.json", [order[i][1] for i in part])
        counts[cls] = {d: len(p) for d, p in zip(("easy", "medium", "hard"), parts)}
    return {"format": "waymo-sot", "root": str(out), "scenes": len(kitti.scenes), "bench": counts}


def _object_array(items: list) -> np.ndarray:
    arr = np.empty(len(items), dtype=object)
    for i, item in enumerate(items):
        arr[i] = item
    return arr


# ---------------------------------------------------------------------- entry points
def convert_world(
    kitti_root: str | Path, out_dir: str | Path, format: str = "nuscenes", **options
) -> dict:
    """Convert the KITTI tree at ``kitti_root`` (all scenes with labels; Car, Pedestrian, Van,
    Cyclist) to ``format`` ("nuscenes" or "waymo-sot") under ``out_dir``; ``options`` go to
    :func:`write_nuscenes` / :func:`write_waymo_sot`. Returns a summary dict."""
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
    "NUSCENES_CATEGORIES",
    "WAYMO_CLASSES",
    "boxes_to_world",
    "convert_world",
    "ego_trajectory",
    "register_format_options",
    "run_format",
    "token",
    "write_nuscenes",
    "write_waymo_sot",
]
