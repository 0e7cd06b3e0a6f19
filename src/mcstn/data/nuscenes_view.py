"""The front-camera view of nuScenes (design §6): which boxes the devkit's KITTI export keeps.

The paper's nuScenes numbers come through the devkit's ``export_kitti.py``, which writes a
key frame's box only when it projects into the CAM_FRONT image: the box, in that key frame's
LIDAR_TOP frame, goes lidar -> ego (LIDAR_TOP ``calibrated_sensor``) -> camera (CAM_FRONT
``calibrated_sensor``; the export ignores the small ego motion between the two sensors'
timestamps); its corners in front of the camera (z > 0) are projected with the camera
intrinsic; the 2D box of those pixels, clipped to the image, must not be empty.
Units: metres, pixels; rotations as 3 x 3 matrices (sensor -> ego).
"""

from __future__ import annotations

import numpy as np

from mcstn.geometry.boxes import box_corners

CAMERA_CHANNEL = "CAM_FRONT"
IMAGE_SIZE = (1600, 900)  # width, height of nuScenes camera images (pixels)
VIEWS = ("360", "front")  # every box / only boxes the KITTI export keeps (the paper's)


def image_box(
    corners_camera: np.ndarray, intrinsic: np.ndarray, image_size=IMAGE_SIZE
) -> tuple[float, float, float, float] | None:
    """Clipped 2D box (x0, y0, x1, y1) pixels of 3D corners (8, 3) in the camera frame (z
    forward), or None when no corner is in front of the camera or the clipped box is empty."""
    front = corners_camera[corners_camera[:, 2] > 0]
    if len(front) == 0:
        return None
    pixels = front @ np.asarray(intrinsic, dtype=np.float64).T
    uv = pixels[:, :2] / pixels[:, 2:3]
    width, height = image_size
    x0, y0 = np.clip(uv.min(axis=0), 0.0, [width, height])
    x1, y1 = np.clip(uv.max(axis=0), 0.0, [width, height])
    if x0 >= x1 or y0 >= y1:
        return None
    return float(x0), float(y0), float(x1), float(y1)


def lidar_to_camera(
    points: np.ndarray,
    lidar_rotation: np.ndarray,
    lidar_translation: np.ndarray,
    camera_rotation: np.ndarray,
    camera_translation: np.ndarray,
) -> np.ndarray:
    """Points (N, 3) LIDAR_TOP frame -> CAM_FRONT frame through the ego frame (both sensor ->
    ego transforms given as rotation matrix + translation)."""
    ego = points @ np.asarray(lidar_rotation).T + np.asarray(lidar_translation)
    return (ego - np.asarray(camera_translation)) @ np.asarray(camera_rotation)


def in_front_view(
    box_lidar: np.ndarray, lidar_pose: tuple, camera_pose: tuple, intrinsic, image_size=IMAGE_SIZE
) -> bool:
    """True when the project box (7,) in the LIDAR_TOP frame projects into the image
    (``*_pose`` = (rotation 3 x 3, translation (3,)) of the sensor in the ego frame)."""
    corners = box_corners(np.asarray(box_lidar, dtype=np.float64))
    camera = lidar_to_camera(corners, *lidar_pose, *camera_pose)
    return image_box(camera, intrinsic, image_size) is not None


__all__ = ["CAMERA_CHANNEL", "IMAGE_SIZE", "VIEWS", "image_box", "in_front_view", "lidar_to_camera"]
