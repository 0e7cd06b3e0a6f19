"""KITTI tracking (design §6): ``velodyne/SSSS/FFFFFF.bin``, ``label_02/SSSS.txt``,
``calib/SSSS.txt``. Boxes are taken to each scene's velodyne frame (metres, radians) through
the full chain (``R_rect`` included) unless ``legacy_calibration``. Scans load lazily."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from mcstn.data.calibration import KittiCalibration
from mcstn.data.labels import KITTI_CLASSES, KittiLabel, labels_to_boxes, read_labels
from mcstn.data.scans import SCAN_SUFFIXES, ScanCache, read_scan
from mcstn.data.scene_poses import ScenePoses
from mcstn.data.tracklets import Tracklet, TrackletSummaries, select_classes
from mcstn.errors import DataError, LabelError

SPLITS: dict[str, tuple[int, ...]] = {
    "train": tuple(range(0, 17)),
    "val": tuple(range(17, 19)),
    "test": tuple(range(19, 21)),
    "all": tuple(range(0, 21)),
}
TRACKED_CLASSES = ("Car", "Pedestrian", "Van", "Cyclist")


def resolve_split(split: str | int | Iterable[int]) -> list[int]:
    """Scene indices of a split: a name (train 0-16, val 17-18, test 19-20, all 0-20), a
    string of indices and ranges (``"0,3,5-7"``), or an iterable of ints."""
    if isinstance(split, (int, np.integer)):
        return [int(split)]
    if isinstance(split, str):
        name = split.strip().lower()
        if name in SPLITS:
            return list(SPLITS[name])
        scenes: list[int] = []
        try:
            for part in name.split(","):
                if "-" in part.strip()[1:]:
                    lo, hi = part.split("-", 1)
                    scenes.extend(range(int(lo), int(hi) + 1))
                elif part.strip():
                    scenes.append(int(part))
        except ValueError:
            raise DataError(
                f"unknown split {split!r}: use {', '.join(SPLITS)} or scene indices like '0,3,5-7'"
            ) from None
    else:
        try:
            scenes = [int(s) for s in split]
        except (TypeError, ValueError):
            raise DataError(
                f"split must be a name or a list of scene ints, got {split!r}"
            ) from None
    if not scenes or any(s < 0 for s in scenes):
        raise DataError(f"split {split!r} holds no valid (non-negative) scene index")
    return sorted(set(scenes))


def resolve_categories(category: str | Iterable[str]) -> tuple[str, ...]:
    """KITTI class names: ``"all"`` = Car, Pedestrian, Van, Cyclist; names match
    case-insensitively (``"car"`` -> ``"Car"``); a comma-separated string or a list."""
    known = [c for c in KITTI_CLASSES if c != "DontCare"]
    return select_classes(category, TRACKED_CLASSES, known, "KITTI", ", ".join(TRACKED_CLASSES))


class KittiTracking(TrackletSummaries):
    """Tracklets (one per scene and track id of the chosen classes) of a KITTI tracking tree.

    ``split``: "train" (scenes 0-16), "val" (17-18), "test" (19-20) or a list / string of
    scene indices, each of which must have a label file; "all" = every scene in ``label_02/``.

    ``missing="error"`` raises :class:`ScanError` for a missing/truncated scan; ``"flag"``
    returns an empty (0, 4) array and records ``(scene, frame)`` in ``missing_frames``.
    """

    name = "kitti"

    def __init__(
        self,
        root: str | Path,
        split: str | Sequence[int] = "train",
        category: str | Sequence[str] = "Car",
        legacy_calibration: bool = False,
        scan_cache_size: int = 8,
        missing: str = "error",
        max_tracklets: int | None = None,
        poses: str = "auto",
    ) -> None:
        self.root = Path(root)
        self.poses = ScenePoses(self.root, poses)
        self.split = split
        if not (self.root / "label_02").is_dir():
            raise DataError(f"{self.root}: not a KITTI tracking tree (no label_02/ folder)")
        if isinstance(split, str) and split.strip().lower() == "all":
            # every scene with a label file (a full KITTI tree: 0-20; a synthetic one: any)
            self.scenes = sorted(
                int(p.stem) for p in (self.root / "label_02").glob("*.txt") if p.stem.isdigit()
            )
        else:
            self.scenes = resolve_split(split)
        self.categories = resolve_categories(category)
        self.legacy_calibration = bool(legacy_calibration)
        self.scan_cache_size = max(0, int(scan_cache_size))
        self.missing = missing
        self.calibrations: dict[int, KittiCalibration] = {}
        self._scans = ScanCache(self.scan_cache_size, missing)
        self.missing_frames: set[tuple[int, int]] = self._scans.missing  # (scene, frame)
        self.tracklets: list[Tracklet] = []
        for scene in self.scenes:
            self.tracklets.extend(self._scene_tracklets(scene))
        if max_tracklets is not None:
            self.tracklets = self.tracklets[: int(max_tracklets)]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, config, split: str = "test", **kwargs) -> KittiTracking:
        """Build from a :class:`~mcstn.config.schema.DataConfig`; ``split`` "train"/"val"/"test"
        selects ``config.<split>_split``, anything else is used as the split itself."""
        if getattr(config, "dataset", "kitti") != "kitti":
            raise DataError(f"KittiTracking cannot read dataset {config.dataset!r}")
        chosen = getattr(config, f"{split}_split", split) if isinstance(split, str) else split
        options = dict(
            category=config.category,
            legacy_calibration=config.legacy_calibration,
            scan_cache_size=config.scan_cache_size,
            max_tracklets=config.max_tracklets,
            poses=config.poses,
        )
        options.update(kwargs)
        return cls(config.root, split=chosen, **options)

    def _scene_tracklets(self, scene: int) -> list[Tracklet]:
        label_path = self.root / "label_02" / f"{scene:04d}.txt"
        if not label_path.is_file():
            raise LabelError(f"{label_path}: label file of scene {scene} not found")
        labels = read_labels(label_path)
        calib = KittiCalibration.read(self.root / "calib" / f"{scene:04d}.txt")
        self.calibrations[scene] = calib
        groups: dict[tuple[int, str], list[KittiLabel]] = {}
        for label in labels:
            if label.type in self.categories:
                groups.setdefault((label.track_id, label.type), []).append(label)
        tracklets = []
        for (track_id, type_), group in sorted(groups.items()):
            group.sort(key=lambda lb: lb.frame)
            frames = [lb.frame for lb in group]
            if len(set(frames)) != len(frames):
                raise LabelError(f"{label_path}: track {track_id} ({type_}) repeats a frame")
            boxes = labels_to_boxes(group, calib, legacy=self.legacy_calibration)
            tracklets.append(Tracklet("kitti", scene, track_id, type_, frames, boxes))
        return tracklets

    # ------------------------------------------------------------------ scans
    def scan_path(self, scene: int, frame: int) -> Path:
        """Path of the scan of ``frame`` in ``scene`` (.bin, or .npy/.pcd when only those exist)."""
        base = self.root / "velodyne" / f"{int(scene):04d}" / f"{int(frame):06d}"
        for suffix in SCAN_SUFFIXES:
            path = base.with_suffix(suffix)
            if path.exists():
                return path
        return base.with_suffix(".bin")

    def load_scan(self, scene: int, frame: int) -> np.ndarray:
        """The whole scan (N, 4) float32 (x, y, z, reflectance) in the velodyne frame (m)."""
        key = (int(scene), int(frame))
        return self._scans.get(key, lambda: read_scan(self.scan_path(*key)))

    def load_points(self, tracklet: Tracklet, index: int) -> np.ndarray:
        """Points (N, 4) float32 of frame ``tracklet.frames[index]`` in its velodyne frame."""
        return self.load_scan(int(tracklet.scene), tracklet.frames[index])

    def scan_pose(self, tracklet: Tracklet, index: int) -> np.ndarray | None:
        """(4, 4) the sensor pose of frame ``tracklet.frames[index]`` (into the scene's first
        scan's frame; ``data.poses``, :mod:`mcstn.data.scene_poses`), or None."""
        return self.poses.pose(int(tracklet.scene), tracklet.frames[index])

    # ------------------------------------------------------------------ summaries
    def stats(self) -> dict[str, dict[str, int]]:
        """``{category: {"tracklets": n, "frames": m}}`` for every chosen category."""
        return self.category_counts(self.categories)

    def __repr__(self) -> str:
        return (
            f"KittiTracking(root={str(self.root)!r}, scenes={self.scenes}, "
            f"categories={self.categories}, tracklets={len(self.tracklets)})"
        )
