"""Evaluation results one frame at a time: :class:`FrameRecord` and the conversions between a
tracklet's records and its :class:`~mcstn.evaluation.results.TrackletResult` arrays.

Boxes ``(x, y, z, w, l, h, yaw)`` sensor frame (metres, radians); distances metres.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mcstn.geometry.boxes import as_boxes, center_distance
from mcstn.geometry.iou import iou3d

if TYPE_CHECKING:
    from mcstn.evaluation.results import TrackletResult


@dataclass
class FrameRecord:
    """One evaluated frame. ``pred_box``/``gt_box`` (7,) sensor frame; ``distance`` metres."""

    tracklet_id: str
    frame_index: int
    category: str
    pred_box: np.ndarray
    gt_box: np.ndarray
    iou_exact: float
    iou_legacy: float
    distance: float
    search_points: int = 0
    no_points: bool = False
    missing_scan: bool = False

    @classmethod
    def from_boxes(
        cls,
        tracklet_id: str,
        frame_index: int,
        category: str,
        pred_box: np.ndarray,
        gt_box: np.ndarray,
        search_points: int = 0,
        no_points: bool = False,
        missing_scan: bool = False,
    ) -> FrameRecord:
        """Build a record, computing both IoUs and the centre distance from the boxes."""
        pred, gt = as_boxes(pred_box).copy(), as_boxes(gt_box).copy()
        return cls(
            tracklet_id=str(tracklet_id),
            frame_index=int(frame_index),
            category=str(category),
            pred_box=pred,
            gt_box=gt,
            iou_exact=float(iou3d(pred, gt, "exact")),
            iou_legacy=float(iou3d(pred, gt, "legacy")),
            distance=float(center_distance(pred, gt)),
            search_points=int(search_points),
            no_points=bool(no_points),
            missing_scan=bool(missing_scan),
        )


def tracklet_from_records(
    records: Iterable[FrameRecord],
    scene: str | int = "",
    track_id: str | int = "",
    tracklet_id: str | None = None,
    category: str | None = None,
) -> TrackletResult:
    """A tracklet from the frame records of one tracklet (their stored IoUs kept as given)."""
    from mcstn.evaluation.results import TrackletResult

    recs = list(records)
    if not recs and (tracklet_id is None or category is None):
        raise ValueError("an empty tracklet needs tracklet_id and category")
    tid = str(tracklet_id if tracklet_id is not None else recs[0].tracklet_id)
    cat = str(category if category is not None else recs[0].category)
    if any(r.tracklet_id != tid or r.category != cat for r in recs):
        raise ValueError("all records must belong to the same tracklet and category")
    boxes = np.zeros((0, 7))
    return TrackletResult(
        tracklet_id=tid,
        category=cat,
        scene=str(scene),
        track_id=str(track_id),
        frame_indices=np.array([r.frame_index for r in recs], dtype=np.int64),
        pred_boxes=np.array([r.pred_box for r in recs], dtype=np.float64).reshape(-1, 7)
        if recs
        else boxes,
        gt_boxes=np.array([r.gt_box for r in recs], dtype=np.float64).reshape(-1, 7)
        if recs
        else boxes.copy(),
        iou_exact=np.array([r.iou_exact for r in recs], dtype=np.float64),
        iou_legacy=np.array([r.iou_legacy for r in recs], dtype=np.float64),
        distances=np.array([r.distance for r in recs], dtype=np.float64),
        search_points=np.array([r.search_points for r in recs], dtype=np.int64),
        no_points=np.array([r.no_points for r in recs], dtype=bool),
        missing_scan=np.array([r.missing_scan for r in recs], dtype=bool),
    )


def frame_records(t: TrackletResult) -> Iterator[FrameRecord]:
    """The frames of tracklet ``t`` as :class:`FrameRecord` objects, in order."""
    for i in range(len(t)):
        yield FrameRecord(
            tracklet_id=t.tracklet_id,
            frame_index=int(t.frame_indices[i]),
            category=t.category,
            pred_box=t.pred_boxes[i].copy(),
            gt_box=t.gt_boxes[i].copy(),
            iou_exact=float(t.iou_exact[i]),
            iou_legacy=float(t.iou_legacy[i]),
            distance=float(t.distances[i]),
            search_points=int(t.search_points[i]),
            no_points=bool(t.no_points[i]),
            missing_scan=bool(t.missing_scan[i]),
        )


__all__ = ["FrameRecord", "frame_records", "tracklet_from_records"]
