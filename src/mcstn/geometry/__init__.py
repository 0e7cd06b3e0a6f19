"""Boxes, frames, crops, IoU and distances. Pure numpy; one box type for the whole project."""

from mcstn.geometry.boxes import (
    BOX_FIELDS,
    apply_offset,
    as_boxes,
    bev_corners,
    box_corners,
    box_offset,
    boxes_from_box_frame,
    boxes_to_box_frame,
    center_distance,
    normalize_angle,
    points_from_box_frame,
    points_in_box,
    points_to_box_frame,
    rotation_z,
)
from mcstn.geometry.crops import (
    CropSettings,
    crop_in_box_frame,
    crop_search_region,
    crop_template,
    sample_points,
    search_half_extent,
    template_half_extent,
)
from mcstn.geometry.iou import bev_iou, iou3d

__all__ = [
    "BOX_FIELDS",
    "CropSettings",
    "apply_offset",
    "as_boxes",
    "bev_corners",
    "bev_iou",
    "box_corners",
    "box_offset",
    "boxes_from_box_frame",
    "boxes_to_box_frame",
    "center_distance",
    "crop_in_box_frame",
    "crop_search_region",
    "crop_template",
    "iou3d",
    "normalize_angle",
    "points_from_box_frame",
    "points_in_box",
    "points_to_box_frame",
    "rotation_z",
    "sample_points",
    "search_half_extent",
    "template_half_extent",
]
