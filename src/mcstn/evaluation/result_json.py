"""The JSON form of evaluation results (``result.json``): tracklets as plain lists and back.

Boxes ``(x, y, z, w, l, h, yaw)`` sensor frame (metres, radians); distances metres.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mcstn.evaluation.results import EvaluationResult, TrackletResult


def json_default(obj: Any) -> Any:
    """``json.dumps`` fallback: numpy arrays and scalars as Python values, paths as text."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj)!r}")


def tracklet_to_dict(t: TrackletResult) -> dict[str, Any]:
    """Everything of one tracklet, as JSON-ready lists (inverse: :func:`tracklet_from_dict`)."""
    return {
        "tracklet_id": t.tracklet_id,
        "category": t.category,
        "scene": t.scene,
        "track_id": t.track_id,
        "frame_indices": t.frame_indices.tolist(),
        "pred_boxes": t.pred_boxes.tolist(),
        "gt_boxes": t.gt_boxes.tolist(),
        "iou_exact": t.iou_exact.tolist(),
        "iou_legacy": t.iou_legacy.tolist(),
        "distances": t.distances.tolist(),
        "search_points": t.search_points.tolist(),
        "no_points": t.no_points.tolist(),
        "missing_scan": t.missing_scan.tolist(),
        "scores": None if t.scores is None else t.scores.tolist(),
    }


def tracklet_from_dict(data: Mapping[str, Any]) -> TrackletResult:
    """Inverse of :func:`tracklet_to_dict`."""
    from mcstn.evaluation.results import TrackletResult

    return TrackletResult(
        tracklet_id=str(data["tracklet_id"]),
        category=str(data["category"]),
        scene=str(data.get("scene", "")),
        track_id=str(data.get("track_id", "")),
        frame_indices=np.asarray(data["frame_indices"], dtype=np.int64),
        pred_boxes=np.asarray(data["pred_boxes"], dtype=np.float64).reshape(-1, 7),
        gt_boxes=np.asarray(data["gt_boxes"], dtype=np.float64).reshape(-1, 7),
        iou_exact=np.asarray(data["iou_exact"], dtype=np.float64),
        iou_legacy=np.asarray(data["iou_legacy"], dtype=np.float64),
        distances=np.asarray(data["distances"], dtype=np.float64),
        search_points=np.asarray(data["search_points"], dtype=np.int64),
        no_points=np.asarray(data["no_points"], dtype=bool),
        missing_scan=np.asarray(data["missing_scan"], dtype=bool),
        scores=None if data.get("scores") is None else np.asarray(data["scores"], dtype=np.float64),
    )


def write_result_json(result: EvaluationResult, path: str | Path, include_frames: bool = True):
    """Write ``result.to_dict(include_frames)`` as JSON; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result.to_dict(include_frames), indent=2, default=json_default))
    return path


def read_result_json(path: str | Path) -> EvaluationResult:
    """Read a file written by :func:`write_result_json` with ``include_frames=True``."""
    from mcstn.evaluation.results import EvaluationResult

    data = json.loads(Path(path).read_text())
    if "tracklets" not in data:
        raise ValueError(f"{path} holds no per-frame data (written with include_frames=False)")
    return EvaluationResult(
        tracklets=[tracklet_from_dict(t) for t in data["tracklets"]],
        iou_mode=data.get("iou_mode", "exact"),
        meta=dict(data.get("meta", {})),
        notes=list(data.get("notes", [])),
    )


__all__ = [
    "json_default",
    "read_result_json",
    "tracklet_from_dict",
    "tracklet_to_dict",
    "write_result_json",
]
