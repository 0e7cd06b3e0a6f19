"""The Waymo LiDAR-SOT layout of a KITTI-format (synthetic) world (see :mod:`.layouts`).

``pc/raw_pc``, ``gt_info`` npz per segment with points and boxes in each frame's vehicle frame,
as in the real benchmark (the synthetic vehicle frame = the sensor frame), ``ego_info``
(vehicle -> world pose per frame, metres) and ``benchmark/validation/<class>/``; easy /
medium / hard = thirds of each class's tracklets by first-frame point count (most points =
easy).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mcstn.data.kitti import KittiTracking
from mcstn.geometry.boxes import points_in_box
from mcstn.simulator.layouts import ego_trajectory, scene_frames, write_json

# KITTI class -> Waymo LiDAR-SOT class
WAYMO_CLASSES = {
    "Car": "vehicle",
    "Van": "vehicle",
    "Pedestrian": "pedestrian",
    "Cyclist": "cyclist",
}
TYPE_CODES = {"vehicle": 1, "pedestrian": 2, "cyclist": 4}  # Waymo label types
DIFFICULTIES = ("easy", "medium", "hard")


def _object_array(items: list) -> np.ndarray:
    arr = np.empty(len(items), dtype=object)
    for i, item in enumerate(items):
        arr[i] = item
    return arr


def _write_segment(
    kitti: KittiTracking,
    out: Path,
    scene: int,
    classes: Mapping[str, str],
    min_frames: int,
    bench: dict[str, list[tuple[int, dict]]],
    **motion,
) -> None:
    """One scene as a segment: its point clouds, boxes and ego poses; its tracklets of at
    least ``min_frames`` frames go to ``bench`` (class -> [(first-frame points, entry)]).
    ``motion``: speed, yaw_rate and origin of the ego trajectory."""
    frames = scene_frames(kitti, scene)
    segment = f"segment-synthetic-{scene:04d}_with_camera_labels"
    poses = ego_trajectory(frames, scene, **motion)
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
            types[f].append(TYPE_CODES.get(cls, 0))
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
    np.savez_compressed(out / "ego_info" / f"{segment}.npz", **{str(f): pose_of[f] for f in frames})


def _write_benchmark(
    out: Path, bench: dict[str, list[tuple[int, dict]]]
) -> dict[str, dict[str, int]]:
    """``benchmark/validation/<class>/`` bench list and difficulty thirds -> their sizes."""
    counts = {}
    for cls, items in bench.items():
        folder = out / "benchmark" / "validation" / cls
        entries = [e for _, e in items]
        write_json(folder / "bench_list.json", entries)
        order = sorted(items, key=lambda ie: (-ie[0], ie[1]["segment_name"], ie[1]["id"]))
        parts = np.array_split(np.arange(len(order)), 3)
        for diff, part in zip(DIFFICULTIES, parts):
            write_json(folder / f"{diff}.json", [order[i][1] for i in part])
        counts[cls] = {d: len(p) for d, p in zip(DIFFICULTIES, parts)}
    return counts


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
    bench: dict[str, list[tuple[int, dict]]] = {}
    for scene in kitti.scenes:
        motion = {"speed": speed, "yaw_rate": yaw_rate, "origin": origin}
        _write_segment(kitti, out, scene, classes, min_frames, bench, **motion)
    counts = _write_benchmark(out, bench)
    return {"format": "waymo-sot", "root": str(out), "scenes": len(kitti.scenes), "bench": counts}
