"""Your own labelled sequences in the KITTI tracking layout, so that ``mcstn data stats``,
``mcstn eval`` and ``mcstn train`` read them (``data.root``): per scene ``SSSS``,
``velodyne/SSSS/FFFFFF.bin`` (one scan per frame), ``label_02/SSSS.txt`` (KITTI label lines,
camera frame, built from your sensor-frame boxes through the calibration) and
``calib/SSSS.txt`` (by default KITTI sequence 0000's: any fixed one round-trips the boxes)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from mcstn.data.calibration import KittiCalibration
from mcstn.data.labels import label_from_box, write_labels
from mcstn.data.scans import write_bin
from mcstn.errors import LabelError


def write_kitti_scene(
    root: str | Path,
    scene: int,
    scans: Iterable[np.ndarray],
    labels: Iterable[tuple[int, int, str, np.ndarray]],
    calib: KittiCalibration | None = None,
) -> int:
    """Write scene ``scene`` under ``root``: ``scans`` (frame order; (N, >=3) sensor frame,
    metres) and ``labels`` ``(frame, track_id, class, box)`` with a KITTI class (Car, Van,
    Pedestrian, Cyclist, ...), an integer track id and a box (7,) x, y, z, w, l, h, yaw in
    that frame's sensor frame. Returns the number of frames written."""
    root = Path(root)
    calib = calib or KittiCalibration.default()
    frames = 0
    for frame, points in enumerate(scans):
        write_bin(root / "velodyne" / f"{scene:04d}" / f"{frame:06d}.bin", points)
        frames += 1
    lines = []
    for frame, track_id, category, box in sorted(labels, key=lambda r: (r[0], r[1])):
        if not 0 <= int(frame) < frames:
            raise LabelError(f"label of track {track_id} at frame {frame}: no such scan")
        lines.append(label_from_box(np.asarray(box, float), calib, frame, track_id, category))
    write_labels(root / "label_02" / f"{scene:04d}.txt", lines)
    (root / "calib").mkdir(parents=True, exist_ok=True)
    calib.write(root / "calib" / f"{scene:04d}.txt")
    return frames
