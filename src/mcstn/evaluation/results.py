"""Containers for evaluation output: per frame, per tracklet, per run (design §7).

Boxes are ``(x, y, z, w, l, h, yaw)`` in the sensor frame (metres, radians); IoUs are in
[0, 1]; distances are 3D centre distances in metres; Success / Precision are 0–100.
Categories pool all frames of all their tracklets into one curve (first frame included); the
"Mean" row pools all frames of all categories (it is not an average of the category rows).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mcstn.evaluation.metrics import precision, success
from mcstn.geometry.boxes import BOX_FIELDS, as_boxes, center_distance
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


def _check_mode(mode: str) -> str:
    if mode not in IOU_MODES:
        raise ValueError(f"unknown IoU mode {mode!r}; expected one of {IOU_MODES}")
    return mode


def order_categories(categories: Iterable[str]) -> list[str]:
    """Known categories in :data:`CATEGORY_ORDER`, then the rest alphabetically."""
    cats = set(categories)
    known = [c for c in CATEGORY_ORDER if c in cats]
    return known + sorted(cats - set(known))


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
        recs = list(records)
        if not recs and (tracklet_id is None or category is None):
            raise ValueError("an empty tracklet needs tracklet_id and category")
        tid = str(tracklet_id if tracklet_id is not None else recs[0].tracklet_id)
        cat = str(category if category is not None else recs[0].category)
        if any(r.tracklet_id != tid or r.category != cat for r in recs):
            raise ValueError("all records must belong to the same tracklet and category")
        boxes = np.zeros((0, 7))
        return cls(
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

    def __len__(self) -> int:
        return len(self.frame_indices)

    def records(self) -> Iterator[FrameRecord]:
        """The frames as :class:`FrameRecord` objects."""
        for i in range(len(self)):
            yield FrameRecord(
                tracklet_id=self.tracklet_id,
                frame_index=int(self.frame_indices[i]),
                category=self.category,
                pred_box=self.pred_boxes[i].copy(),
                gt_box=self.gt_boxes[i].copy(),
                iou_exact=float(self.iou_exact[i]),
                iou_legacy=float(self.iou_legacy[i]),
                distance=float(self.distances[i]),
                search_points=int(self.search_points[i]),
                no_points=bool(self.no_points[i]),
                missing_scan=bool(self.missing_scan[i]),
            )

    def ious(self, mode: str = "exact") -> np.ndarray:
        """Per-frame 3D IoU (N,) of the chosen mode."""
        return self.iou_exact if _check_mode(mode) == "exact" else self.iou_legacy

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
        return {
            "tracklet_id": self.tracklet_id,
            "category": self.category,
            "scene": self.scene,
            "track_id": self.track_id,
            "frame_indices": self.frame_indices.tolist(),
            "pred_boxes": self.pred_boxes.tolist(),
            "gt_boxes": self.gt_boxes.tolist(),
            "iou_exact": self.iou_exact.tolist(),
            "iou_legacy": self.iou_legacy.tolist(),
            "distances": self.distances.tolist(),
            "search_points": self.search_points.tolist(),
            "no_points": self.no_points.tolist(),
            "missing_scan": self.missing_scan.tolist(),
            "scores": None if self.scores is None else self.scores.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrackletResult:
        """Inverse of :meth:`to_dict`."""
        return cls(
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
            scores=None
            if data.get("scores") is None
            else np.asarray(data["scores"], dtype=np.float64),
        )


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
        _check_mode(self.iou_mode)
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
            out.iou_mode = _check_mode(iou_mode)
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
        mode = _check_mode(mode or self.iou_mode)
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
        mode = _check_mode(mode or self.iou_mode)
        header = ["Category", "Frames", "Success", "Precision"]
        body = [
            [cat, str(self.num_frames(cat)), f"{self.success(cat, mode):.{digits}f}"]
            + [f"{self.precision(cat):.{digits}f}"]
            for cat in [*self.categories, MEAN]
        ]
        lines = []
        heading = " — ".join(s for s in (title, method_name) if s)
        if heading:
            lines.append(heading)
        lines.extend(_render([header], body, align_left=1))
        lines.append(f"IoU: {mode}")
        lines.extend(self.notes)
        return "\n".join(lines)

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
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(include_frames), indent=2, default=_json_default))
        return path

    @classmethod
    def from_json(cls, path: str | Path) -> EvaluationResult:
        """Read a file written by :meth:`to_json` with ``include_frames=True``."""
        data = json.loads(Path(path).read_text())
        if "tracklets" not in data:
            raise ValueError(f"{path} holds no per-frame data (written with include_frames=False)")
        return cls(
            tracklets=[TrackletResult.from_dict(t) for t in data["tracklets"]],
            iou_mode=data.get("iou_mode", "exact"),
            meta=dict(data.get("meta", {})),
            notes=list(data.get("notes", [])),
        )

    def write_tracklets_csv(self, path: str | Path) -> Path:
        """One row per tracklet: ids, frames, success_exact, success_legacy, precision, flags."""
        rows = [t.summary() for t in self.tracklets]
        fields = [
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
        return _write_csv(path, fields, rows)

    def write_frames_csv(self, path: str | Path) -> Path:
        """One row per frame: ids, frame index, IoUs, distance (m), search points, flags and
        both boxes (``pred_x`` … ``gt_yaw``, sensor frame)."""
        fields = [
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

        def rows() -> Iterator[dict[str, Any]]:
            for t in self.tracklets:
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

        return _write_csv(path, fields, rows())


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj)!r}")


def _write_csv(path: str | Path, fields: list[str], rows: Iterable[Mapping[str, Any]]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow(row)
    return path


def _render(header: list[list[str]], body: list[list[str]], align_left: int = 1) -> list[str]:
    """Align a text table; the first ``align_left`` columns are left-aligned, others right."""
    rows = header + body
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]

    def fmt(row: list[str]) -> str:
        cells = [
            c.ljust(w) if i < align_left else c.rjust(w)
            for i, (c, w) in enumerate(zip(row, widths))
        ]
        return " | ".join(cells).rstrip()

    rule = "-+-".join("-" * w for w in widths)
    return [fmt(r) for r in header] + [rule] + [fmt(r) for r in body]


def format_comparison_table(
    results: Mapping[str, EvaluationResult],
    categories: Iterable[str] | None = None,
    mode: str | None = None,
    digits: int = 1,
    title: str | None = None,
) -> str:
    """Methods side by side: one row per method, one ``Success / Precision`` column per
    category and for Mean; the header shows each category's frame count (from the first
    method; a ``*`` marks categories whose frame counts differ between methods).

    ``mode`` overrides every result's primary IoU mode.
    """
    if not results:
        raise ValueError("no results to compare")
    names = list(results)
    if categories is None:
        cats = order_categories(c for r in results.values() for c in r.categories)
    else:
        cats = list(categories)
    cats = [c for c in cats if c != MEAN] + [MEAN]
    first = results[names[0]]
    head1, head2 = ["Method"], [""]
    mismatched = []
    for cat in cats:
        counts = {r.num_frames(cat) for r in results.values()}
        star = "*" if len(counts) > 1 else ""
        if star:
            mismatched.append(cat)
        head1.append(f"{cat} ({first.num_frames(cat)}){star}")
        head2.append("Succ / Prec")
    body = []
    for name in names:
        res = results[name]
        row = [name]
        for cat in cats:
            succ, prec = res.success(cat, mode or res.iou_mode), res.precision(cat)
            row.append(f"{succ:.{digits}f} / {prec:.{digits}f}")
        body.append(row)
    lines = [title] if title else []
    lines.extend(_render([head1, head2], body, align_left=1))
    modes = sorted({mode or r.iou_mode for r in results.values()})
    lines.append(f"IoU: {', '.join(modes)}")
    if mismatched:
        detail = "; ".join(
            f"{c}: " + ", ".join(f"{n}={results[n].num_frames(c)}" for n in names)
            for c in mismatched
        )
        lines.append(f"* frame counts differ between methods ({detail})")
    notes: list[str] = []
    for r in results.values():
        notes.extend(n for n in r.notes if n not in notes)
    lines.extend(notes)
    return "\n".join(lines)


__all__ = [
    "CATEGORY_ORDER",
    "MEAN",
    "EvaluationResult",
    "FrameRecord",
    "TrackletResult",
    "format_comparison_table",
    "order_categories",
]
