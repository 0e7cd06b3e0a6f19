"""Containers for evaluation output: per frame, per tracklet, per run (design §7).

Boxes are ``(x, y, z, w, l, h, yaw)`` in the sensor frame (metres, radians); IoUs are in
[0, 1]; distances are 3D centre distances in metres; Success / Precision are 0–100.
Categories pool all frames of all their tracklets into one curve (first frame included); the
"Mean" row pools all frames of all categories (it is not an average of the category rows).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mcstn.evaluation.frame_records import FrameRecord, frame_records, tracklet_from_records
from mcstn.evaluation.metrics import precision, success
from mcstn.evaluation.result_csv import write_frames_csv, write_tracklets_csv
from mcstn.evaluation.result_json import (
    read_result_json,
    tracklet_from_dict,
    tracklet_to_dict,
    write_result_json,
)
from mcstn.geometry.boxes import as_boxes, center_distance
from mcstn.geometry.iou import IOU_MODES, iou3d

MEAN = "Mean"
# Display order of known categories (KITTI, nuScenes, Waymo); others follow alphabetically.
CATEGORY_ORDER = (
    "Car",
    "Pedestrian",
    "Van",
    "Cyclist",
    "car",
    "pedestrian",
    "truck",
    "bicycle",
    "vehicle",
)


def check_mode(mode: str) -> str:
    """``mode`` if it is a known IoU mode (exact / legacy), else ValueError."""
    if mode not in IOU_MODES:
        raise ValueError(f"unknown IoU mode {mode!r}; expected one of {IOU_MODES}")
    return mode


def order_categories(categories: Iterable[str]) -> list[str]:
    """Known categories in :data:`CATEGORY_ORDER`, then the rest alphabetically."""
    cats = set(categories)
    known = [c for c in CATEGORY_ORDER if c in cats]
    return known + sorted(cats - set(known))


def _column(values: Any, n: int, dtype: Any, default: Any) -> np.ndarray:
    if values is None:
        return np.full(n, default, dtype=dtype)
    arr = np.asarray(values, dtype=dtype).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"expected {n} per-frame values, got {arr.shape}")
    return arr


@dataclass
class TrackletResult:
    """Per-frame results of one tracklet, stored as arrays of length N (frames in order).

    ``pred_boxes``/``gt_boxes`` (N, 7) sensor frame; ``distances`` metres; ``search_points``
    the number of points in the search region before sampling; flags are boolean (N,).
    """

    tracklet_id: str
    category: str
    scene: str
    track_id: str
    frame_indices: np.ndarray
    pred_boxes: np.ndarray
    gt_boxes: np.ndarray
    iou_exact: np.ndarray
    iou_legacy: np.ndarray
    distances: np.ndarray
    search_points: np.ndarray
    no_points: np.ndarray
    missing_scan: np.ndarray
    scores: np.ndarray | None = None  # (N,) tracker confidence per frame, when known

    @classmethod
    def from_boxes(
        cls,
        tracklet_id: str,
        category: str,
        pred_boxes: np.ndarray,
        gt_boxes: np.ndarray,
        scene: str | int = "",
        track_id: str | int = "",
        frame_indices: Iterable[int] | None = None,
        search_points: Iterable[int] | None = None,
        no_points: Iterable[bool] | None = None,
        missing_scan: Iterable[bool] | None = None,
        scores: Iterable[float] | None = None,
    ) -> TrackletResult:
        """Build from predicted and GT boxes (N, 7); IoUs and distances are computed here."""
        pred = as_boxes(pred_boxes).reshape(-1, 7).copy()
        gt = as_boxes(gt_boxes).reshape(-1, 7).copy()
        if pred.shape != gt.shape:
            raise ValueError(f"pred and gt boxes differ in shape: {pred.shape} vs {gt.shape}")
        n = len(pred)
        frames = np.arange(n) if frame_indices is None else frame_indices
        return cls(
            tracklet_id=str(tracklet_id),
            category=str(category),
            scene=str(scene),
            track_id=str(track_id),
            frame_indices=_column(frames, n, np.int64, 0),
            pred_boxes=pred,
            gt_boxes=gt,
            iou_exact=iou3d(pred, gt, "exact").reshape(n),
            iou_legacy=iou3d(pred, gt, "legacy").reshape(n),
            distances=center_distance(pred, gt).reshape(n),
            search_points=_column(search_points, n, np.int64, 0),
            no_points=_column(no_points, n, bool, False),
            missing_scan=_column(missing_scan, n, bool, False),
            scores=None if scores is None else _column(scores, n, np.float64, 0.0),
        )

    @classmethod
    def from_records(
        cls,
        records: Iterable[FrameRecord],
        scene: str | int = "",
        track_id: str | int = "",
        tracklet_id: str | None = None,
        category: str | None = None,
    ) -> TrackletResult:
        """Build from frame records of one tracklet (their stored IoUs are kept as given)."""
        return tracklet_from_records(records, scene, track_id, tracklet_id, category)

    def __len__(self) -> int:
        return len(self.frame_indices)

    def records(self) -> Iterator[FrameRecord]:
        """The frames as :class:`~mcstn.evaluation.frame_records.FrameRecord` objects."""
        return frame_records(self)

    def ious(self, mode: str = "exact") -> np.ndarray:
        """Per-frame 3D IoU (N,) of the chosen mode."""
        return self.iou_exact if check_mode(mode) == "exact" else self.iou_legacy

    def success(self, mode: str = "exact") -> float:
        """Success (0–100) of this tracklet alone."""
        return success(self.ious(mode))

    def precision(self) -> float:
        """Precision (0–100) of this tracklet alone."""
        return precision(self.distances)

    def summary(self) -> dict[str, Any]:
        """Plain-type summary: ids, length, both Successes, Precision and flag counts."""
        return {
            "tracklet_id": self.tracklet_id,
            "category": self.category,
            "scene": self.scene,
            "track_id": self.track_id,
            "frames": len(self),
            "success_exact": self.success("exact"),
            "success_legacy": self.success("legacy"),
            "precision": self.precision(),
            "no_points_frames": int(self.no_points.sum()),
            "missing_scan_frames": int(self.missing_scan.sum()),
        }

    def to_dict(self) -> dict[str, Any]:
        """Everything, as JSON-ready lists (inverse: :meth:`from_dict`)."""
        return tracklet_to_dict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrackletResult:
        """Inverse of :meth:`to_dict`."""
        return tracklet_from_dict(data)


@dataclass
class EvaluationResult:
    """All tracklets of one evaluation run. ``iou_mode`` selects the primary Success.

    ``meta`` holds free-form run information (dataset, split, checkpoint, category mapping);
    ``notes`` are lines printed under every table (e.g. the nuScenes class mapping).
    """

    tracklets: list[TrackletResult] = field(default_factory=list)
    iou_mode: str = "exact"
    meta: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        check_mode(self.iou_mode)
        tracklets, self.tracklets = list(self.tracklets), []
        for t in tracklets:
            self.add(t)

    # ----------------------------------------------------------------- building
    def add(self, tracklet: TrackletResult) -> None:
        """Append a tracklet; its id must be new to this result."""
        if any(t.tracklet_id == tracklet.tracklet_id for t in self.tracklets):
            raise ValueError(f"duplicate tracklet id {tracklet.tracklet_id!r}")
        self.tracklets.append(tracklet)

    def extend(self, tracklets: Iterable[TrackletResult]) -> None:
        for t in tracklets:
            self.add(t)

    def merge(self, *others: EvaluationResult) -> EvaluationResult:
        """A new result with the tracklets of ``self`` and ``others`` (ids must not repeat);
        keeps ``self``'s IoU mode, meta updated by the others', notes without repeats."""
        merged = EvaluationResult(list(self.tracklets), self.iou_mode, dict(self.meta))
        merged.notes = list(self.notes)
        for other in others:
            merged.extend(other.tracklets)
            merged.meta.update(other.meta)
            merged.notes.extend(n for n in other.notes if n not in merged.notes)
        return merged

    @classmethod
    def merged(cls, results: Iterable[EvaluationResult], iou_mode: str | None = None):
        """Merge several results into one (e.g. the shards of a parallel evaluation)."""
        results = list(results)
        if not results:
            return cls(iou_mode=iou_mode or "exact")
        out = results[0].merge(*results[1:])
        if iou_mode is not None:
            out.iou_mode = check_mode(iou_mode)
        return out

    # ----------------------------------------------------------------- queries
    @property
    def categories(self) -> list[str]:
        """Categories present, in display order."""
        return order_categories(t.category for t in self.tracklets)

    def select(self, category: str | None = None) -> list[TrackletResult]:
        """Tracklets of ``category``; all of them for ``None`` or ``"Mean"``."""
        if category is None or category == MEAN:
            return list(self.tracklets)
        return [t for t in self.tracklets if t.category == category]

    def num_frames(self, category: str | None = None) -> int:
        return int(sum(len(t) for t in self.select(category)))

    def num_tracklets(self, category: str | None = None) -> int:
        return len(self.select(category))

    def ious(self, category: str | None = None, mode: str | None = None) -> np.ndarray:
        """Pooled per-frame IoUs of ``category`` (all categories for None / "Mean")."""
        mode = check_mode(mode or self.iou_mode)
        parts = [t.ious(mode) for t in self.select(category)]
        return np.concatenate(parts) if parts else np.zeros(0)

    def distances(self, category: str | None = None) -> np.ndarray:
        """Pooled per-frame centre distances (metres)."""
        parts = [t.distances for t in self.select(category)]
        return np.concatenate(parts) if parts else np.zeros(0)

    def success(self, category: str | None = None, mode: str | None = None) -> float:
        """Pooled Success (0–100); ``mode`` defaults to the primary ``iou_mode``."""
        return success(self.ious(category, mode))

    def precision(self, category: str | None = None) -> float:
        """Pooled Precision (0–100)."""
        return precision(self.distances(category))

    def _flag_count(self, category: str | None, name: str) -> int:
        return int(sum(int(getattr(t, name).sum()) for t in self.select(category)))

    def summary(self) -> dict[str, Any]:
        """``{"iou_mode", "categories": {cat: {...}, "Mean": {...}}}``; each entry holds
        frames, tracklets, success (primary mode), success_exact, success_legacy, precision,
        no_points_frames, missing_scan_frames."""
        rows: dict[str, Any] = {}
        for cat in [*self.categories, MEAN]:
            rows[cat] = {
                "frames": self.num_frames(cat),
                "tracklets": self.num_tracklets(cat),
                "success": self.success(cat),
                "precision": self.precision(cat),
                "success_exact": self.success(cat, "exact"),
                "success_legacy": self.success(cat, "legacy"),
                "no_points_frames": self._flag_count(cat, "no_points"),
                "missing_scan_frames": self._flag_count(cat, "missing_scan"),
            }
        return {"iou_mode": self.iou_mode, "categories": rows}

    # ----------------------------------------------------------------- output
    def table(
        self,
        title: str | None = None,
        method_name: str | None = None,
        mode: str | None = None,
        digits: int = 1,
    ) -> str:
        """Text table, one row per category plus Mean: ``Category | Frames | Success |
        Precision`` (Success in ``mode``, default the primary one)."""
        from mcstn.evaluation.tables.comparison import category_table

        return category_table(self, title, method_name, mode, digits).text()

    def to_dict(self, include_frames: bool = True) -> dict[str, Any]:
        """JSON-ready dict: summary, per-tracklet summaries and (optionally) all frames."""
        out: dict[str, Any] = {
            "iou_mode": self.iou_mode,
            "meta": self.meta,
            "notes": self.notes,
            "summary": self.summary()["categories"],
            "tracklet_summaries": [t.summary() for t in self.tracklets],
        }
        if include_frames:
            out["tracklets"] = [t.to_dict() for t in self.tracklets]
        return out

    def to_json(self, path: str | Path, include_frames: bool = True) -> Path:
        """Write :meth:`to_dict` as JSON; returns the path."""
        return write_result_json(self, path, include_frames)

    @classmethod
    def from_json(cls, path: str | Path) -> EvaluationResult:
        """Read a file written by :meth:`to_json` with ``include_frames=True``."""
        return read_result_json(path)

    def write_tracklets_csv(self, path: str | Path) -> Path:
        """One row per tracklet: ids, frames, success_exact, success_legacy, precision, flags."""
        return write_tracklets_csv(self, path)

    def write_frames_csv(self, path: str | Path) -> Path:
        """One row per frame: ids, frame index, IoUs, distance (m), search points, flags and
        both boxes (``pred_x`` … ``gt_yaw``, sensor frame)."""
        return write_frames_csv(self, path)


__all__ = [
    "CATEGORY_ORDER",
    "MEAN",
    "EvaluationResult",
    "TrackletResult",
    "check_mode",
    "order_categories",
]
