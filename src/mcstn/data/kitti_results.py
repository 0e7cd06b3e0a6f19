"""KITTI tracking result files: one ``SSSS.txt`` per scene in the label_02 layout (18th
column = score), readable back with :func:`mcstn.data.labels.read_labels`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mcstn.data.labels import KittiLabel, write_labels
from mcstn.geometry import normalize_angle


def write_kitti_results(result, dataset, out_dir: str | Path) -> list[Path]:
    """Write the predicted boxes of an :class:`~mcstn.evaluation.EvaluationResult` of a
    :class:`~mcstn.data.kitti.KittiTracking` dataset; returns the files written."""
    out_dir = Path(out_dir)
    by_scene: dict[int, list[KittiLabel]] = {}
    for tracklet in result.tracklets:
        scene = int(tracklet.scene)
        calib = dataset.calibrations[scene]
        locations, dimensions, rotation_y = calib.boxes_to_labels(
            tracklet.pred_boxes, legacy=dataset.legacy_calibration
        )
        # observation angle alpha = rotation_y - atan2(x, z) of the camera-frame centre
        alpha = normalize_angle(rotation_y - np.arctan2(locations[:, 0], locations[:, 2]))
        scores = tracklet.scores
        if scores is None:  # results of a tracker that reports no confidence
            scores = np.ones(len(tracklet.frame_indices))
        for i, frame in enumerate(tracklet.frame_indices):
            by_scene.setdefault(scene, []).append(
                KittiLabel(
                    frame=int(frame),
                    track_id=int(tracklet.track_id),
                    type=tracklet.category,
                    truncated=-1.0,
                    occluded=-1,
                    alpha=float(alpha[i]),
                    bbox=(-1.0, -1.0, -1.0, -1.0),
                    dimensions=tuple(float(v) for v in dimensions[i]),
                    location=tuple(float(v) for v in locations[i]),
                    rotation_y=float(rotation_y[i]),
                    score=float(scores[i]),
                )
            )
    written = []
    for scene, labels in sorted(by_scene.items()):
        labels.sort(key=lambda lb: (lb.frame, lb.track_id))
        path = out_dir / f"{scene:04d}.txt"
        write_labels(path, labels)
        written.append(path)
    return written
