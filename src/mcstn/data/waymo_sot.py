"""Waymo Open Dataset, LiDAR-SOT benchmark layout (design §6), test only:

* ``benchmark/validation/<class>/{bench_list,easy,medium,hard}.json``: lists of tracklets,
  each ``{"id", "segment_name", "frame_range": [start, end]}`` (inclusive). The difficulty
  lists may also hold bare ids.
* ``pc/raw_pc/<segment>.npz``: key = frame index as a string -> points (N, >=3).
* ``gt_info/<segment>.npz``: per frame ``bboxes`` (K, 7) = [x, y, z, yaw, l, w, h] and ``ids``
  (K,) (object arrays, one entry per frame; needs ``allow_pickle``: open only trusted files).
* optional ``ego_info/<segment>.npz``: key = frame index -> 4 x 4 pose (vehicle -> world).

Points and boxes are in each frame's own vehicle frame (Waymo's convention, z up, metres,
radians), like KITTI's per-frame sensor frame: ``frame="vehicle"`` (default; ``"ego"`` is the
same) uses them as given. ``frame="world"`` moves both into the segment's world frame with
the ``ego_info`` poses (the object then moves only by its own motion, not the ego's).
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from mcstn.data.files import read_json_list
from mcstn.data.tracklets import Tracklet, TrackletSummaries, select_classes
from mcstn.errors import DataError, ScanError

log = logging.getLogger(__name__)

CLASSES = ("vehicle", "pedestrian", "cyclist")
DIFFICULTIES = ("easy", "medium", "hard")
BENCH_SPLIT = "validation"
FRAMES = ("vehicle", "ego", "world")  # "ego" = "vehicle": each frame's own vehicle frame


def resolve_categories(root: Path, category: str | Iterable[str]) -> tuple[str, ...]:
    """Waymo classes (vehicle, pedestrian, cyclist); ``"all"`` = those with a benchmark folder."""
    bench = root / "benchmark" / BENCH_SPLIT
    if isinstance(category, str) and category.strip().lower() == "all":
        present = tuple(c for c in CLASSES if (bench / c).is_dir())
        if not present:
            raise DataError(f"{bench}: no class folder ({', '.join(CLASSES)})")
        return present
    return select_classes(category, CLASSES, CLASSES, "Waymo")


def resolve_difficulty(difficulty: str) -> str:
    """``easy``/``medium``/``hard`` or ``all`` (also accepted for all: validation, val, test)."""
    low = str(difficulty).strip().lower()
    if low in ("all", "validation", "val", "test"):
        return "all"
    if low not in DIFFICULTIES:
        raise DataError(
            f"unknown Waymo difficulty {difficulty!r}: use all, {', '.join(DIFFICULTIES)}"
        )
    return low


def _entry_key(entry) -> tuple:
    """Key matching a bench_list entry with a difficulty-list entry (dict or bare id)."""
    if isinstance(entry, dict):
        return (str(entry["segment_name"]), str(entry["id"]), tuple(entry["frame_range"]))
    return (str(entry),)


def _pose_yaw(pose: np.ndarray) -> float:
    return float(np.arctan2(pose[1, 0], pose[0, 0]))


class WaymoSOT(TrackletSummaries):
    """Tracklets of the LiDAR-SOT benchmark for one or more classes and a difficulty.

    ``difficulty``: "all" (``bench_list.json``) or easy / medium / hard; every tracklet's
    ``meta["difficulty"]`` names its list ("unknown" when it is in none). Tracklet scene =
    segment name, track_id = object id (``@start`` appended when the same object appears in
    several entries), frames = segment frame indices (frames where the id is unlabelled are
    left out).
    """

    name = "waymo"

    def __init__(
        self,
        root: str | Path,
        category: str | Sequence[str] = "vehicle",
        difficulty: str = "all",
        frame: str = "vehicle",
        segment_cache_size: int = 2,
        max_tracklets: int | None = None,
    ) -> None:
        if frame not in FRAMES:
            raise DataError(f"frame must be one of {FRAMES}, got {frame!r}")
        frame = "vehicle" if frame == "ego" else frame
        self.root = Path(root)
        if not (self.root / "benchmark" / BENCH_SPLIT).is_dir():
            raise DataError(f"{self.root}: not a LiDAR-SOT tree (no benchmark/{BENCH_SPLIT}/)")
        self.categories = resolve_categories(self.root, category)
        self.difficulty = resolve_difficulty(difficulty)
        self.frame = frame
        self.segment_cache_size = max(1, int(segment_cache_size))
        self._points: OrderedDict[str, object] = OrderedDict()
        self._gt: dict[str, tuple[list, list]] = {}
        self._ego: dict[str, object] = {}
        self.tracklets: list[Tracklet] = []
        for cat in self.categories:
            self.tracklets.extend(self._class_tracklets(cat))
        if max_tracklets is not None:
            self.tracklets = self.tracklets[: int(max_tracklets)]
        self._gt.clear()  # boxes are in the tracklets now

    # ------------------------------------------------------------------ construction
    def _class_tracklets(self, category: str) -> list[Tracklet]:
        folder = self.root / "benchmark" / BENCH_SPLIT / category
        bench = read_json_list(folder / "bench_list.json", "benchmark list")
        level: dict[tuple, str] = {}
        for diff in DIFFICULTIES:
            path = folder / f"{diff}.json"
            if path.is_file():
                for entry in read_json_list(path, "benchmark list"):
                    level[_entry_key(entry)] = diff
        out, seen = [], set()
        for entry in bench:
            try:
                key = _entry_key(entry)
                diff = level.get(key, level.get((key[1],), "unknown"))
            except (KeyError, TypeError, IndexError):
                raise DataError(f"{folder}/bench_list.json: malformed entry {entry!r}") from None
            if self.difficulty != "all" and diff != self.difficulty:
                continue
            segment, obj_id = key[0], key[1]
            start, end = (int(v) for v in entry["frame_range"])
            track_id = obj_id if (segment, obj_id) not in seen else f"{obj_id}@{start}"
            seen.add((segment, obj_id))
            track = self._make_tracklet(category, segment, track_id, obj_id, start, end)
            if track is None:
                continue
            track.meta.update(difficulty=diff, bench_id=obj_id, frame_range=[start, end])
            out.append(track)
        return out

    def _gt_info(self, segment: str) -> tuple[list, list]:
        if segment not in self._gt:
            path = self.root / "gt_info" / f"{segment}.npz"
            try:
                with np.load(path, allow_pickle=True) as data:
                    bboxes, ids = list(data["bboxes"]), list(data["ids"])
            except FileNotFoundError:
                raise DataError(f"{path}: gt_info file not found") from None
            except (OSError, ValueError, KeyError) as exc:
                raise DataError(f"{path}: cannot read gt_info ({exc})") from None
            self._gt[segment] = (bboxes, ids)
        return self._gt[segment]

    def _make_tracklet(
        self, category: str, segment: str, track_id: str, obj_id: str, start: int, end: int
    ) -> Tracklet | None:
        bboxes, ids = self._gt_info(segment)
        frames, boxes = [], []
        for f in range(start, min(end, len(ids) - 1) + 1):
            frame_ids = [str(i) for i in np.asarray(ids[f]).reshape(-1)]
            if obj_id in frame_ids:
                b = np.asarray(bboxes[f], dtype=np.float64).reshape(-1, 7)[frame_ids.index(obj_id)]
                # [x, y, z, yaw, l, w, h] -> (x, y, z, w, l, h, yaw)
                boxes.append([b[0], b[1], b[2], b[5], b[4], b[6], b[3]])
                frames.append(f)
        if not frames or frames[0] != start:
            log.warning(
                "Waymo %s %s/%s: no box in the first frame %d, skipped",
                category,
                segment,
                obj_id,
                start,
            )
            return None
        boxes = np.asarray(boxes)
        if self.frame == "world":
            for j, f in enumerate(frames):
                boxes[j] = self._box_to_world(boxes[j], self._pose(segment, f))
        return Tracklet("waymo", segment, track_id, category, frames, boxes, {})

    # ------------------------------------------------------------------ world frame
    def _pose(self, segment: str, frame: int) -> np.ndarray:
        if segment not in self._ego:
            path = self.root / "ego_info" / f"{segment}.npz"
            if not path.is_file():
                raise DataError(f"{path}: ego_info needed for frame='world' not found")
            self._ego[segment] = np.load(path)
        try:
            return np.asarray(self._ego[segment][str(frame)], dtype=np.float64).reshape(4, 4)
        except KeyError:
            raise DataError(f"ego_info/{segment}.npz has no pose of frame {frame}") from None

    @staticmethod
    def _box_to_world(box: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Vehicle-frame box (7,) -> world frame with the pose (vehicle -> world, 4 x 4)."""
        out = box.copy()
        out[:3] = pose[:3, :3] @ box[:3] + pose[:3, 3]
        out[6] = np.arctan2(np.sin(box[6] + _pose_yaw(pose)), np.cos(box[6] + _pose_yaw(pose)))
        return out

    # ------------------------------------------------------------------ points
    def load_frame(self, segment: str, frame: int) -> np.ndarray:
        """Points (N, 3) float32 of one frame of a segment (vehicle or world frame, m)."""
        data = self._points.get(segment)
        if data is None:
            path = self.root / "pc" / "raw_pc" / f"{segment}.npz"
            try:
                data = np.load(path)
            except FileNotFoundError:
                raise ScanError(f"{path}: point file not found") from None
            except (OSError, ValueError) as exc:
                raise ScanError(f"{path}: cannot read points ({exc})") from None
            self._points[segment] = data
            while len(self._points) > self.segment_cache_size:
                _, old = self._points.popitem(last=False)
                old.close()
        else:
            self._points.move_to_end(segment)
        try:
            points = np.asarray(data[str(int(frame))], dtype=np.float32)
        except KeyError:
            raise ScanError(f"pc/raw_pc/{segment}.npz has no frame {frame}") from None
        if points.ndim != 2 or points.shape[1] < 3:
            raise ScanError(f"pc/raw_pc/{segment}.npz frame {frame}: shape {points.shape}")
        points = np.ascontiguousarray(points[:, :3])
        points = points[np.all(np.isfinite(points), axis=1)]
        if self.frame == "world":
            pose = self._pose(segment, frame)
            points = (points @ pose[:3, :3].T + pose[:3, 3]).astype(np.float32)
        return points

    def load_points(self, tracklet: Tracklet, index: int) -> np.ndarray:
        """Points (N, 3) float32 of frame ``tracklet.frames[index]`` (vehicle or world frame)."""
        return self.load_frame(str(tracklet.scene), tracklet.frames[index])

    def scan_pose(self, tracklet: Tracklet, index: int) -> np.ndarray | None:
        """(4, 4) the vehicle pose of ``tracklet``'s ``index``-th frame in the segment's world
        (``ego_info``; design §3.11): the identity with ``frame="world"`` (points and boxes
        are in the world already), None without an ``ego_info`` file or that frame's pose."""
        if self.frame == "world":
            return np.eye(4)
        segment = str(tracklet.scene)
        if segment not in self._ego and not (self.root / "ego_info" / f"{segment}.npz").is_file():
            return None
        try:
            return self._pose(segment, tracklet.frames[index])
        except DataError:
            return None

    # ------------------------------------------------------------------ summaries
    def difficulties(self) -> dict[str, str]:
        """tracklet id -> difficulty (input of :mod:`mcstn.evaluation.tables.waymo`)."""
        return {t.id: t.meta["difficulty"] for t in self.tracklets}

    def stats(self) -> dict[str, dict[str, int]]:
        """``{category: {difficulty: frames, ..., "tracklets": n, "frames": m}}``."""
        return self.category_counts(extra=lambda t: {t.meta["difficulty"]: len(t)})

    def __repr__(self) -> str:
        return (
            f"WaymoSOT(root={str(self.root)!r}, categories={self.categories}, "
            f"difficulty={self.difficulty!r}, tracklets={len(self.tracklets)})"
        )


__all__ = [
    "CLASSES",
    "DIFFICULTIES",
    "WaymoSOT",
    "resolve_categories",
    "resolve_difficulty",
]
