"""Write scenes as a KITTI tracking tree: ``velodyne/SSSS/FFFFFF.bin``, ``label_02/SSSS.txt``
(17 columns, rect camera frame, bottom-centre locations), ``calib/SSSS.txt`` and the ego's
``poses/SSSS.txt`` (KITTI odometry format, :mod:`mcstn.data.poses`: scan i's sensor frame
into scan 0's).

Like KITTI, only objects in the camera's view are labelled: centre in front of camera 2,
projected inside the 1242 x 375 image, within ``max_label_range`` m. The 2D box is the
projection of the 3D box by ``P2`` (edges clipped at the near plane), clipped to the image;
``truncated`` is the part of it outside the image; ``occluded`` (0 visible, 1 partly, 2 largely)
comes from the rays that hit the object versus those blocked in front of it.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mcstn.data.calibration import KittiCalibration
from mcstn.data.labels import IMAGE_SIZE, KittiLabel, write_labels
from mcstn.data.poses import planar_poses, relative_to_first, write_poses
from mcstn.data.scans import write_bin
from mcstn.geometry.boxes import box_corners, normalize_angle
from mcstn.simulator.sensor import LidarSensor, Scan
from mcstn.simulator.world import Scene

_EDGES = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 0),
    (4, 5),
    (5, 6),
    (6, 7),
    (7, 4),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
]


@dataclass
class SceneStats:
    """What one written scene holds; ``seconds`` is the wall time of ray casting + writing."""

    scene: int
    frames: int
    points_per_scan: float
    labels: int
    tracks: dict = field(default_factory=dict)  # class -> number of tracklets
    track_lengths: dict = field(default_factory=dict)  # class -> list of lengths (frames)
    seconds: float = 0.0

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("inf")


def project_bbox(
    calib: KittiCalibration, box: np.ndarray, image_size=IMAGE_SIZE, near: float = 0.1
) -> tuple[tuple[float, float, float, float], float] | None:
    """(2D bbox (left, top, right, bottom) px clipped to the image, truncation in [0, 1]) of a
    velodyne box (7,), or None when nothing of it is in front of the camera."""
    corners = calib.velo_to_rect(box_corners(np.asarray(box, dtype=np.float64)))
    pts = [c for c in corners if c[2] >= near]
    for i, j in _EDGES:
        a, b = corners[i], corners[j]
        if (a[2] - near) * (b[2] - near) < 0:
            u = (near - a[2]) / (b[2] - a[2])
            pts.append(a + u * (b - a))
    if not pts:
        return None
    pts = np.asarray(pts)
    hom = np.concatenate([pts, np.ones((len(pts), 1))], 1) @ calib.P["P2"].T
    uv = hom[:, :2] / hom[:, 2:3]
    lo, hi = uv.min(0), uv.max(0)
    w, h = image_size
    clo = np.clip(lo, 0.0, [w - 1.0, h - 1.0])
    chi = np.clip(hi, 0.0, [w - 1.0, h - 1.0])
    area = max((hi[0] - lo[0]) * (hi[1] - lo[1]), 1e-9)
    carea = max(chi[0] - clo[0], 0.0) * max(chi[1] - clo[1], 0.0)
    trunc = float(np.clip(1.0 - carea / area, 0.0, 1.0))
    return (float(clo[0]), float(clo[1]), float(chi[0]), float(chi[1])), trunc


def in_camera_view(
    calib: KittiCalibration, boxes: np.ndarray, max_range: float = 60.0, image_size=IMAGE_SIZE
) -> np.ndarray:
    """Mask (K,) of velodyne boxes whose centre projects into the image, in front of the
    camera and closer than ``max_range`` m (KITTI labels only what camera 2 sees)."""
    if not len(boxes):
        return np.zeros(0, dtype=bool)
    rect = calib.velo_to_rect(boxes[:, :3])
    hom = np.concatenate([rect, np.ones((len(rect), 1))], 1) @ calib.P["P2"].T
    z = hom[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = hom[:, 0] / z, hom[:, 1] / z
    dist = np.hypot(boxes[:, 0], boxes[:, 1])
    w, h = image_size
    return (rect[:, 2] > 1.0) & (dist < max_range) & (u >= 0) & (u < w) & (v >= 0) & (v < h)


def occlusion_level(visible: int, occluded: int) -> int:
    """KITTI occlusion state from ray counts: 0 fully visible, 1 partly, 2 largely occluded."""
    total = visible + occluded
    if total == 0:
        return 0
    frac = occluded / total
    return 0 if frac < 0.15 else (1 if frac < 0.6 else 2)


LABEL_VIEWS = ("camera", "all")


def frame_labels(
    scene: Scene,
    t: int,
    scan: Scan,
    sensor: LidarSensor,
    calib: KittiCalibration,
    max_range=60.0,
    label_view: str = "camera",
) -> list[tuple[int, KittiLabel]]:
    """(agent index, label with track_id -1) of the objects labelled in frame ``t``:
    ``label_view="camera"`` those camera 2 sees (KITTI), ``"all"`` every object within
    ``max_range`` m all around the sensor (nuScenes, Waymo, PandaSet; the 2D box of an
    object outside the image is written as zeros)."""
    idx, boxes = scene.boxes_at(t)
    if not len(idx):
        return []
    if label_view == "camera":
        in_view = in_camera_view(calib, boxes, max_range)
    elif label_view == "all":
        in_view = np.hypot(boxes[:, 0], boxes[:, 1]) < max_range
    else:
        raise ValueError(f"label_view must be one of {LABEL_VIEWS}, got {label_view!r}")
    keep = np.array([scene.agents[i].labelled for i in idx]) & in_view
    idx, boxes = idx[keep], boxes[keep]
    if not len(idx):
        return []
    loc, dims, ry = calib.boxes_to_labels(boxes)
    out = []
    for k, (i, box) in enumerate(zip(idx, boxes)):
        proj = project_bbox(calib, box)
        if proj is None and label_view == "camera":
            continue
        bbox, trunc = proj if proj is not None else ((0.0, 0.0, 0.0, 0.0), 0.0)
        vis, occ = sensor.box_visibility(box, int(i), scan)
        alpha = float(normalize_angle(ry[k] - np.arctan2(loc[k, 0], loc[k, 2])))
        label = KittiLabel(
            frame=t,
            track_id=-1,
            type=scene.agents[i].cls,
            truncated=round(trunc, 2),
            occluded=occlusion_level(vis, occ),
            alpha=alpha,
            bbox=bbox,
            dimensions=tuple(float(v) for v in dims[k]),
            location=tuple(float(v) for v in loc[k]),
            rotation_y=float(ry[k]),
        )
        out.append((int(i), label))
    return out


def assign_track_ids(
    pending: list[tuple[int, KittiLabel]], min_frames: int = 3
) -> list[KittiLabel]:
    """Give each contiguous run of frames of one object its own track id (in order of first
    appearance); runs shorter than ``min_frames`` are dropped. Returns labels by frame, id."""
    by_agent: dict[int, list[KittiLabel]] = {}
    for i, label in pending:
        by_agent.setdefault(i, []).append(label)
    runs = []
    for i, labels in by_agent.items():
        labels.sort(key=lambda lb: lb.frame)
        run = [labels[0]]
        for lb in labels[1:]:
            if lb.frame == run[-1].frame + 1:
                run.append(lb)
            else:
                runs.append((run[0].frame, i, run))
                run = [lb]
        runs.append((run[0].frame, i, run))
    runs = [r for r in runs if len(r[2]) >= min_frames]
    runs.sort(key=lambda r: (r[0], r[1]))
    out = []
    for track_id, (_, _, run) in enumerate(runs):
        for lb in run:
            lb.track_id = track_id
            out.append(lb)
    out.sort(key=lambda lb: (lb.frame, lb.track_id))
    return out


def scene_poses(scene: Scene) -> np.ndarray:
    """(T, 4, 4) poses of the ego's sensor, scan t's sensor frame into scan 0's (metres)."""
    return relative_to_first(planar_poses(scene.ego))


def write_scene(
    scene: Scene,
    root: str | Path,
    scene_id: int,
    sensor: LidarSensor,
    seed: int,
    calib: KittiCalibration | None = None,
    calib_source: Path | None = None,
    replay_labels: list[KittiLabel] | None = None,
    max_label_range: float = 60.0,
    min_track_frames: int = 3,
    progress=None,
    label_view: str = "camera",
) -> SceneStats:
    """Ray-cast every frame of ``scene`` and write it under ``root`` as scene ``scene_id``.
    Scans go to disk one by one (memory does not grow with the sequence length). With
    ``replay_labels`` those labels are written as they are (and ``calib_source`` copied).
    The ego's poses go to ``poses/SSSS.txt`` (:func:`scene_poses`)."""
    root = Path(root)
    calib = calib or KittiCalibration.default()
    calib_path = root / "calib" / f"{scene_id:04d}.txt"
    if calib_source is not None:
        calib_path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(calib_source, calib_path)
    else:
        calib.write(calib_path, spelling="tracking")
    velo_dir = root / "velodyne" / f"{scene_id:04d}"
    velo_dir.mkdir(parents=True, exist_ok=True)
    pending: list[tuple[int, KittiLabel]] = []
    n_points = 0
    start = time.perf_counter()
    for t in range(scene.n_frames):
        rng = np.random.default_rng([seed, scene_id, t, 7])
        prims = scene.primitives_at(t, sensor.max_range)
        scan = sensor.cast(prims, scene.ground, scene.ego[t], rng, scene.ground_albedo)
        write_bin(velo_dir / f"{t:06d}.bin", scan.points)
        n_points += len(scan.points)
        if replay_labels is None:
            pending.extend(frame_labels(scene, t, scan, sensor, calib, max_label_range, label_view))
        if progress is not None:
            progress(scene_id, t, scene.n_frames)
    seconds = time.perf_counter() - start
    if replay_labels is None:
        labels = assign_track_ids(pending, min_track_frames)
    else:
        labels = [lb for lb in replay_labels if lb.frame < scene.n_frames]
    write_labels(root / "label_02" / f"{scene_id:04d}.txt", labels)
    write_poses(root / "poses" / f"{scene_id:04d}.txt", scene_poses(scene))
    tracks: dict[str, set] = {}
    lengths: dict[tuple[str, int], int] = {}
    for lb in labels:
        tracks.setdefault(lb.type, set()).add(lb.track_id)
        lengths[(lb.type, lb.track_id)] = lengths.get((lb.type, lb.track_id), 0) + 1
    by_cls: dict[str, list[int]] = {}
    for (cls, _), n in sorted(lengths.items()):
        by_cls.setdefault(cls, []).append(n)
    return SceneStats(
        scene=scene_id,
        frames=scene.n_frames,
        points_per_scan=n_points / max(scene.n_frames, 1),
        labels=len(labels),
        tracks={k: len(v) for k, v in sorted(tracks.items())},
        track_lengths=by_cls,
        seconds=seconds,
    )
