"""nuScenes reader on tables written by hand in the dataset's own format (not by our writer):
pedestrian sub-classes, the CAM_FRONT view of the devkit's KITTI export, a missing sweeps/."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mcstn.config.schema import DataConfig
from mcstn.data.nuscenes import NuScenesTracking
from mcstn.data.nuscenes_tables import tracking_class
from mcstn.data.nuscenes_view import image_box
from mcstn.data.registry import build_dataset
from mcstn.errors import DataError

# LIDAR_TOP: turned by −90° about z (its x points to the ego's right, y forward), as on the car
LIDAR = {"translation": [0.943713, 0.0, 1.84023], "rotation": [0.5**0.5, 0.0, 0.0, -(0.5**0.5)]}
# CAM_FRONT: the standard camera axes (z forward = ego x, x right = ego −y, y down = ego −z)
CAMERA = {
    "translation": [1.70079, 0.01595, 1.51096],
    "rotation": [0.5, -0.5, 0.5, -0.5],
    "camera_intrinsic": [[1266.4, 0.0, 816.3], [0.0, 1266.4, 491.5], [0.0, 0.0, 1.0]],
}
EGO_YAW = 0.3  # heading of the ego in the global frame (rad)
EGO_START = np.array([600.0, 1600.0, 0.0])
# instance -> (category, position in the ego frame at key frames 0 and 1 (m), size w l h)
OBJECTS = {
    "car-ahead": ("vehicle.car", [(12.0, 0.0, 0.8), (12.5, 0.0, 0.8)], [1.8, 4.4, 1.6]),
    "car-behind": ("vehicle.car", [(-12.0, 1.0, 0.8), (-11.5, 1.0, 0.8)], [1.8, 4.4, 1.6]),
    # 78° to the left at key frame 0 (outside the ~64° field of view), ahead at key frame 1
    "car-entering": ("vehicle.car", [(2.0, 10.0, 0.8), (15.0, 3.0, 0.8)], [1.8, 4.4, 1.6]),
    "adult": ("human.pedestrian.adult", [(10.0, 2.0, 0.9), (10.0, 2.5, 0.9)], [0.6, 0.7, 1.8]),
    "stroller": ("human.pedestrian.stroller", [(8, -1, 0.5), (8, -1, 0.5)], [0.6, 0.9, 1.0]),
    "wheelchair": ("human.pedestrian.wheelchair", [(9, 1, 0.6), (9, 1, 0.6)], [0.7, 1.0, 1.2]),
    "scooter": (
        "human.pedestrian.personal_mobility",
        [(11.0, -2.0, 0.9), (11.0, -2.0, 0.9)],
        [0.6, 1.0, 1.8],
    ),
}


def _yaw_quat(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def _ego_position(k: float) -> np.ndarray:
    """The ego drives 1 m along its heading per key frame (k may be fractional)."""
    return EGO_START + k * np.array([np.cos(EGO_YAW), np.sin(EGO_YAW), 0.0])


def _to_global(local, k: int) -> list[float]:
    c, s = np.cos(EGO_YAW), np.sin(EGO_YAW)
    x, y, z = local
    return (_ego_position(k) + [c * x - s * y, s * x + c * y, z]).tolist()


def write_tables(root):
    """One scene: key frames k0, k1 (0.5 s apart) with one LIDAR_TOP sweep between them."""
    version = root / "v1.0-trainval"
    version.mkdir(parents=True)
    t0, t1 = 1_532_402_927_647_951, 1_532_402_928_147_847
    samples = [
        {"token": "k0", "timestamp": t0, "scene_token": "sc", "prev": "", "next": "k1"},
        {"token": "k1", "timestamp": t1, "scene_token": "sc", "prev": "k0", "next": ""},
    ]
    lidar_files = [
        ("l0", "k0", t0, True, "samples/LIDAR_TOP/k0.pcd.bin", 0.0),
        ("lsw", "k1", (t0 + t1) // 2, False, "sweeps/LIDAR_TOP/sw.pcd.bin", 0.5),
        ("l1", "k1", t1, True, "samples/LIDAR_TOP/k1.pcd.bin", 1.0),
    ]
    sample_data, ego_pose = [], []
    for i, (token, sample, stamp, key, filename, k) in enumerate(lidar_files):
        prev = lidar_files[i - 1][0] if i else ""
        nxt = lidar_files[i + 1][0] if i + 1 < len(lidar_files) else ""
        sample_data.append(
            dict(token=token, sample_token=sample, ego_pose_token=f"e-{token}",
                 calibrated_sensor_token="cs-lidar", timestamp=stamp, fileformat="pcd",
                 is_key_frame=key, height=0, width=0, filename=filename, prev=prev, next=nxt)
        )  # fmt: skip
        pose = {"translation": _ego_position(k).tolist(), "rotation": _yaw_quat(EGO_YAW)}
        ego_pose.append({"token": f"e-{token}", "timestamp": stamp, **pose})
        path = root / filename
        path.parent.mkdir(parents=True, exist_ok=True)
        np.zeros((10, 5), np.float32).tofile(path)
    for token, sample, stamp in (("c0", "k0", t0 + 12), ("c1", "k1", t1 + 12)):
        sample_data.append(
            dict(token=token, sample_token=sample, ego_pose_token=f"e-{token}",
                 calibrated_sensor_token="cs-cam", timestamp=stamp, fileformat="jpg",
                 is_key_frame=True, height=900, width=1600,
                 filename=f"samples/CAM_FRONT/{token}.jpg", prev="", next="")
        )  # fmt: skip
        ego_pose.append(
            {"token": f"e-{token}", "timestamp": stamp, "rotation": _yaw_quat(EGO_YAW),
             "translation": _ego_position(0 if sample == "k0" else 1).tolist()}
        )  # fmt: skip
    categories = sorted({c for c, _, _ in OBJECTS.values()})
    category = [{"token": f"cat-{c}", "name": c, "description": ""} for c in categories]
    instance, annotation = [], []
    for name, (cat, positions, size) in OBJECTS.items():
        instance.append(
            {"token": name, "category_token": f"cat-{cat}", "nbr_annotations": 2,
             "first_annotation_token": f"{name}-0", "last_annotation_token": f"{name}-1"}
        )  # fmt: skip
        for k, local in enumerate(positions):
            annotation.append(
                dict(token=f"{name}-{k}", sample_token=f"k{k}", instance_token=name,
                     visibility_token="4", attribute_tokens=[], translation=_to_global(local, k),
                     size=size, rotation=_yaw_quat(EGO_YAW + 0.1), prev="", next="",
                     num_lidar_pts=30, num_radar_pts=0)
            )  # fmt: skip
    tables = {
        "scene": [
            {"token": "sc", "name": "scene-0061", "description": "", "log_token": "log",
             "nbr_samples": 2, "first_sample_token": "k0", "last_sample_token": "k1"}
        ],
        "sample": samples,
        "sample_data": sample_data,
        "sample_annotation": annotation,
        "instance": instance,
        "category": category,
        "ego_pose": ego_pose,
        "sensor": [
            {"token": "s-lidar", "channel": "LIDAR_TOP", "modality": "lidar"},
            {"token": "s-cam", "channel": "CAM_FRONT", "modality": "camera"},
        ],
        "calibrated_sensor": [
            {"token": "cs-lidar", "sensor_token": "s-lidar", "camera_intrinsic": [], **LIDAR},
            {"token": "cs-cam", "sensor_token": "s-cam", **CAMERA},
        ],
    }  # fmt: skip
    for name, rows in tables.items():
        (version / f"{name}.json").write_text(json.dumps(rows))
    return root


@pytest.fixture
def tree(tmp_path):
    return write_tables(tmp_path / "nuscenes")


def _ids(ds) -> dict[str, list[int]]:
    return {t.track_id: list(t.frames) for t in ds.tracklets}


def test_pedestrian_leaves_out_strollers_wheelchairs_and_scooters(tree):
    for name in ("stroller", "wheelchair", "personal_mobility"):
        assert tracking_class(f"human.pedestrian.{name}") is None
    assert tracking_class("human.pedestrian.construction_worker") == "pedestrian"
    ds = NuScenesTracking(tree, split="all", category="pedestrian")
    assert _ids(ds) == {"adult": [0, 1, 2]}


def test_boxes_in_the_lidar_frame(tree):
    ds = NuScenesTracking(tree, split="all", category="car")
    ahead = next(t for t in ds.tracklets if t.track_id == "car-ahead")
    # lidar frame = ego turned by −90°: ego (12, 0, 0.8) −> lidar (0, 12 − 0.9437, 0.8 − 1.8402)
    np.testing.assert_allclose(ahead.boxes[0, :3], [0.0, 12.0 - 0.943713, 0.8 - 1.84023], atol=1e-9)
    np.testing.assert_allclose(ahead.boxes[0, 3:6], [1.8, 4.4, 1.6])
    assert ahead.boxes[0, 6] == pytest.approx(0.1 + np.pi / 2)
    # the sweep half-way is interpolated in the global frame: the object is 12 + 0.75 m
    # ahead of the first ego position (12 at k0, 1 + 12.5 at k1), the ego 0.5 m
    np.testing.assert_allclose(
        ahead.boxes[1, :3], [0.0, 12.75 - 0.5 - 0.943713, -1.04023], atol=1e-9
    )


def test_front_view_keeps_the_boxes_of_the_kitti_export(tree):
    everything = NuScenesTracking(tree, split="all", category="car")
    assert _ids(everything) == {"car-ahead": [0, 1, 2], "car-behind": [0, 1, 2],
                                "car-entering": [0, 1, 2]}  # fmt: skip
    front = NuScenesTracking(tree, split="all", category="car", view="front")
    # behind: never in the image; entering: 78° to the left at key frame 0, in view at 1
    assert _ids(front) == {"car-ahead": [0, 1, 2], "car-entering": [2]}
    cfg = DataConfig(dataset="nuscenes", root=str(tree), nuscenes_view="front")
    assert _ids(build_dataset(cfg, "all", "car")) == _ids(front)
    with pytest.raises(DataError, match="view"):
        NuScenesTracking(tree, split="all", category="car", view="back")


def test_image_box_by_hand():
    k = np.array(CAMERA["camera_intrinsic"])
    # a 2 m cube 10 m ahead on the optical axis: corners at z 9 and 11, x, y ±1 m
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (9, 11)], float)
    x0, y0, x1, y1 = image_box(corners, k)
    assert x0 == pytest.approx(816.3 - 1266.4 / 9) and x1 == pytest.approx(816.3 + 1266.4 / 9)
    assert y0 == pytest.approx(491.5 - 1266.4 / 9) and y1 == pytest.approx(491.5 + 1266.4 / 9)
    assert image_box(corners * [1, 1, -1], k) is None  # behind the camera
    assert image_box(corners + [30, 0, 0], k) is None  # right of the image (clipped empty)


def test_missing_sweeps_are_detected_when_opened(tree):
    shutil.rmtree(tree / "sweeps")
    with pytest.raises(DataError, match="key_frames_only"):
        NuScenesTracking(tree, split="all", category="car")
    keys = NuScenesTracking(tree, split="all", category="car", key_frames_only=True)
    assert _ids(keys)["car-ahead"] == [0, 2]
