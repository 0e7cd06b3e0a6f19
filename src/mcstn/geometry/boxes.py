"""The one box type of the project and the functions on it.

A box is ``(x, y, z, w, l, h, yaw)`` in a right-handed sensor frame (z up): centre in metres
(geometric centre), width ``w`` along the box's y axis, length ``l`` along its heading (box x
axis), height ``h`` along z, and ``yaw`` in radians about +z from +x to the heading. Boxes are
numpy arrays of shape (..., 7); every function here broadcasts over the leading dimensions.

The *canonical frame* of a reference box is the frame obtained by translating by the negative
centre and rotating by the negative yaw: x forward (length), y left (width), z up.
"""

from __future__ import annotations

import numpy as np

BOX_FIELDS = ("x", "y", "z", "w", "l", "h", "yaw")
X, Y, Z, W, L, H, YAW = range(7)


def as_boxes(boxes: np.ndarray | list | tuple) -> np.ndarray:
    """Return ``boxes`` as a float64 array of shape (..., 7), checking the last dimension."""
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.shape[-1:] != (7,):
        raise ValueError(f"boxes must have shape (..., 7) (x, y, z, w, l, h, yaw), got {arr.shape}")
    return arr


def normalize_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles (radians) to [-pi, pi)."""
    out = (np.asarray(angle, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi
    return out - 2.0 * np.pi * (out >= np.pi)  # rounding can give exactly pi for x ≈ -pi


def rotation_z(yaw: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about +z, shape (..., 3, 3), for angles in radians."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    if yaw.ndim == 0:  # one angle (every ICP iteration): the same matrix, without the stacks
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    zero, one = np.zeros_like(yaw), np.ones_like(yaw)
    return np.stack(
        [np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)],
        axis=-2,
    )


def bev_corners(boxes: np.ndarray) -> np.ndarray:
    """Ground-plane corners, shape (..., 4, 2), counter-clockwise, metres, sensor frame.

    Order: front-left, rear-left, rear-right, front-right (front = +heading, left = +y).
    """
    boxes = as_boxes(boxes)
    half_l, half_w = boxes[..., L] / 2.0, boxes[..., W] / 2.0
    local_x = np.stack([half_l, -half_l, -half_l, half_l], -1)  # (..., 4)
    local_y = np.stack([half_w, half_w, -half_w, -half_w], -1)
    c, s = np.cos(boxes[..., YAW])[..., None], np.sin(boxes[..., YAW])[..., None]
    x = boxes[..., X, None] + c * local_x - s * local_y
    y = boxes[..., Y, None] + s * local_x + c * local_y
    return np.stack([x, y], -1)


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """The 8 corners, shape (..., 8, 3), metres, sensor frame: 4 bottom then 4 top corners,
    each group in the order of :func:`bev_corners`."""
    boxes = as_boxes(boxes)
    ground = bev_corners(boxes)  # (..., 4, 2)
    z_bottom = (boxes[..., Z] - boxes[..., H] / 2.0)[..., None, None]
    z_top = (boxes[..., Z] + boxes[..., H] / 2.0)[..., None, None]
    shape = ground.shape[:-1] + (1,)
    bottom = np.concatenate([ground, np.broadcast_to(z_bottom, shape)], -1)
    top = np.concatenate([ground, np.broadcast_to(z_top, shape)], -1)
    return np.concatenate([bottom, top], -2)


def points_to_box_frame(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Points (N, >=3) in the sensor frame -> (N, 3) in the canonical frame of one ``box``."""
    box = as_boxes(box)
    xyz = np.asarray(points)[:, :3] - box[:3]
    c, s = np.cos(box[YAW]), np.sin(box[YAW])
    # rotate by -yaw: [c s; -s c]
    out = np.empty(xyz.shape, dtype=np.result_type(xyz.dtype, np.float32))
    out[:, 0] = c * xyz[:, 0] + s * xyz[:, 1]
    out[:, 1] = -s * xyz[:, 0] + c * xyz[:, 1]
    out[:, 2] = xyz[:, 2]
    return out


def points_from_box_frame(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Inverse of :func:`points_to_box_frame`: canonical (N, >=3) -> sensor frame (N, 3)."""
    box = as_boxes(box)
    xyz = np.asarray(points)[:, :3]
    c, s = np.cos(box[YAW]), np.sin(box[YAW])
    out = np.empty(xyz.shape, dtype=np.result_type(xyz.dtype, np.float32))
    out[:, 0] = c * xyz[:, 0] - s * xyz[:, 1] + box[X]
    out[:, 1] = s * xyz[:, 0] + c * xyz[:, 1] + box[Y]
    out[:, 2] = xyz[:, 2] + box[Z]
    return out


def boxes_to_box_frame(boxes: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Express boxes (..., 7) in the canonical frame of ``reference`` (..., 7), broadcasting."""
    boxes, reference = as_boxes(boxes), as_boxes(reference)
    dx = boxes[..., X] - reference[..., X]
    dy = boxes[..., Y] - reference[..., Y]
    c, s = np.cos(reference[..., YAW]), np.sin(reference[..., YAW])
    out = np.array(np.broadcast_to(boxes, np.broadcast_shapes(boxes.shape, reference.shape)))
    out[..., X] = c * dx + s * dy
    out[..., Y] = -s * dx + c * dy
    out[..., Z] = boxes[..., Z] - reference[..., Z]
    out[..., YAW] = normalize_angle(boxes[..., YAW] - reference[..., YAW])
    return out


def boxes_from_box_frame(boxes: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Inverse of :func:`boxes_to_box_frame`: canonical boxes -> sensor frame."""
    boxes, reference = as_boxes(boxes), as_boxes(reference)
    c, s = np.cos(reference[..., YAW]), np.sin(reference[..., YAW])
    out = np.array(np.broadcast_to(boxes, np.broadcast_shapes(boxes.shape, reference.shape)))
    out[..., X] = c * boxes[..., X] - s * boxes[..., Y] + reference[..., X]
    out[..., Y] = s * boxes[..., X] + c * boxes[..., Y] + reference[..., Y]
    out[..., Z] = boxes[..., Z] + reference[..., Z]
    out[..., YAW] = normalize_angle(boxes[..., YAW] + reference[..., YAW])
    return out


def carry_box(box: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """A box (7,) carried by ``motion`` (4, 4: its frame into another, e.g. a scan's sensor
    frame into the next one's) into that frame; yaw from the carried heading (pitch and roll
    ignored), size unchanged."""
    box = np.asarray(box, dtype=np.float64)
    out = box.copy()
    out[:3] = motion[:3, :3] @ box[:3] + motion[:3, 3]
    heading = motion[:3, :3] @ np.array([np.cos(box[6]), np.sin(box[6]), 0.0])
    out[6] = np.arctan2(heading[1], heading[0])
    return out


def apply_offset(boxes: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Move boxes by ``offsets`` (..., 4) = (dx, dy, dz, dyaw) given in each box's own
    canonical frame (metres, radians). The size is unchanged."""
    boxes = as_boxes(boxes)
    offsets = np.asarray(offsets, dtype=np.float64)
    if offsets.shape[-1:] != (4,):
        raise ValueError(
            f"offsets must have shape (..., 4) (dx, dy, dz, dyaw), got {offsets.shape}"
        )
    local = np.zeros(np.broadcast_shapes(boxes.shape[:-1], offsets.shape[:-1]) + (7,))
    local[..., X : Z + 1] = offsets[..., :3]
    local[..., W : H + 1] = boxes[..., W : H + 1]
    local[..., YAW] = offsets[..., 3]
    return boxes_from_box_frame(local, boxes)


def box_offset(boxes: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The offset (..., 4) that :func:`apply_offset` needs to move ``reference`` onto ``boxes``."""
    local = boxes_to_box_frame(boxes, reference)
    return np.concatenate([local[..., X : Z + 1], local[..., YAW : YAW + 1]], -1)


def box_half_extent(
    box: np.ndarray, scale: float = 1.0, margin: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """Half-extents (3,) of ``box`` (7,) scaled by ``scale`` and then grown by ``margin`` =
    (mx, my, mz) metres per side, along the box's x (length), y (width) and z (metres)."""
    box = as_boxes(box)
    return np.array(
        [
            box[L] * scale / 2 + margin[0],
            box[W] * scale / 2 + margin[1],
            box[H] * scale / 2 + margin[2],
        ]
    )


def points_in_box(
    points: np.ndarray,
    box: np.ndarray,
    scale: float = 1.0,
    margin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Boolean mask (N,) of points strictly inside ``box`` scaled by ``scale`` and then grown
    by ``margin`` = (mx, my, mz) metres per side along the box's x (length), y (width), z.
    The points themselves, in the box frame: :func:`mcstn.geometry.crops.crop_box`."""
    local = points_to_box_frame(points, box)
    return np.all(np.abs(local) < box_half_extent(box, scale, margin), axis=1)


def center_distance(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """Euclidean 3D distance (metres) between box centres, element-wise with broadcasting."""
    boxes_a, boxes_b = as_boxes(boxes_a), as_boxes(boxes_b)
    return np.linalg.norm(boxes_a[..., :3] - boxes_b[..., :3], axis=-1)
