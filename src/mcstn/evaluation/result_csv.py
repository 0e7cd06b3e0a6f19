"""The CSV files of an evaluation: ``tracklets.csv`` (one row per tracklet) and ``frames.csv``
(one row per frame, both boxes in the sensor frame; metres, radians)."""

from __future__ import annotations

import csv
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mcstn.geometry.boxes import BOX_FIELDS

if TYPE_CHECKING:
    from mcstn.evaluation.results import EvaluationResult

TRACKLET_FIELDS = [
    "tracklet_id",
    "category",
    "scene",
    "track_id",
    "frames",
    "success_exact",
    "success_legacy",
    "precision",
    "no_points_frames",
    "missing_scan_frames",
]
FRAME_FIELDS = [
    "tracklet_id",
    "category",
    "scene",
    "track_id",
    "frame_index",
    "iou_exact",
    "iou_legacy",
    "distance",
    "search_points",
    "no_points",
    "missing_scan",
    *(f"pred_{f}" for f in BOX_FIELDS),
    *(f"gt_{f}" for f in BOX_FIELDS),
]


def write_csv(path: str | Path, fields: list[str], rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write ``rows`` (dicts keyed by ``fields``) with a header line; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow(row)
    return path


def write_tracklets_csv(result: EvaluationResult, path: str | Path) -> Path:
    """One row per tracklet: ids, frames, success_exact, success_legacy, precision, flags."""
    return write_csv(path, TRACKLET_FIELDS, [t.summary() for t in result.tracklets])


def frame_rows(result: EvaluationResult) -> Iterator[dict[str, Any]]:
    """The rows of ``frames.csv``, floats written with ``repr`` (round trip exact)."""
    for t in result.tracklets:
        for i in range(len(t)):
            row = {
                "tracklet_id": t.tracklet_id,
                "category": t.category,
                "scene": t.scene,
                "track_id": t.track_id,
                "frame_index": int(t.frame_indices[i]),
                "iou_exact": repr(float(t.iou_exact[i])),
                "iou_legacy": repr(float(t.iou_legacy[i])),
                "distance": repr(float(t.distances[i])),
                "search_points": int(t.search_points[i]),
                "no_points": int(t.no_points[i]),
                "missing_scan": int(t.missing_scan[i]),
            }
            for j, f in enumerate(BOX_FIELDS):
                row[f"pred_{f}"] = repr(float(t.pred_boxes[i, j]))
                row[f"gt_{f}"] = repr(float(t.gt_boxes[i, j]))
            yield row


def write_frames_csv(result: EvaluationResult, path: str | Path) -> Path:
    """One row per frame: ids, frame index, IoUs, distance (m), search points, flags and
    both boxes (``pred_x`` … ``gt_yaw``, sensor frame)."""
    return write_csv(path, FRAME_FIELDS, frame_rows(result))


__all__ = [
    "FRAME_FIELDS",
    "TRACKLET_FIELDS",
    "write_csv",
    "write_frames_csv",
    "write_tracklets_csv",
]
