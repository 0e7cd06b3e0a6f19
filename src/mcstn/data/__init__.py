"""Data: KITTI calibration, labels and tracking tracklets; point-cloud files; the dataset
protocol. Boxes are the project's one type (x, y, z, w, l, h, yaw) in the velodyne frame."""

from mcstn.data.calibration import KittiCalibration
from mcstn.data.kitti import (
    SPLITS,
    TRACKED_CLASSES,
    KittiTracking,
    resolve_categories,
    resolve_split,
)
from mcstn.data.labels import (
    KITTI_CLASSES,
    KittiLabel,
    format_label,
    label_from_box,
    labels_to_boxes,
    parse_label_line,
    read_labels,
    write_labels,
)
from mcstn.data.scans import list_scans, read_scan, write_bin, write_npy, write_pcd
from mcstn.data.tracklets import TrackingDataset, Tracklet

__all__ = [
    "KITTI_CLASSES",
    "SPLITS",
    "TRACKED_CLASSES",
    "KittiCalibration",
    "KittiLabel",
    "KittiTracking",
    "Tracklet",
    "TrackingDataset",
    "format_label",
    "label_from_box",
    "labels_to_boxes",
    "list_scans",
    "parse_label_line",
    "read_labels",
    "read_scan",
    "resolve_categories",
    "resolve_split",
    "write_bin",
    "write_labels",
    "write_npy",
    "write_pcd",
]
