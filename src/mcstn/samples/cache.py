"""The per-tracklet on-disk crop cache of the training samples (design §4).

Per tracklet and frame, the scan points inside a vertical cylinder around the GT box that
contains every region any sample can crop from that frame (search region of any allowed
shift, any yaw; template of any allowed previous-box shift). Stored in the sensor frame as
float32, one ``.npy`` (M, 3) per tracklet (memory-mapped when read) plus a small ``.npz`` index
(per-frame offsets, boxes, frames, cache key). Crops from the cache equal crops from the scans.
"""

from __future__ import annotations

import hashlib
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mcstn.atomic import atomic_write
from mcstn.errors import DataError
from mcstn.geometry.boxes import as_boxes
from mcstn.geometry.crops import search_half_extent, template_half_extent
from mcstn.samples.offsets import max_search_shift
from mcstn.samples.settings import SampleSettings

CACHE_VERSION = 1
_EPS = 1e-3  # metres of slack on the cached region


# ----------------------------------------------------------------------------- cached region


def cache_region(box: np.ndarray, settings: SampleSettings) -> tuple[float, float]:
    """(radius_xy, half_z) metres of the vertical cylinder around ``box`` centre that holds
    every point any sample can crop from this frame (search or template, any yaw)."""
    box = as_boxes(box)
    search = search_half_extent(box, settings.crop)
    shift = max_search_shift(box)
    template = template_half_extent(box, settings.crop)
    prev = float(settings.samples.previous_shift[0])
    moved = float(np.hypot(settings.samples.box_shift, settings.samples.box_shift))
    radius = max(
        float(np.hypot(search[0], search[1]) + np.hypot(shift[0], shift[1])),
        float(np.hypot(template[0], template[1]) + np.hypot(prev, prev)),
    )
    half_z = max(float(search[2] + shift[2]), float(template[2] + prev))
    lifted = float(settings.samples.box_shift_z)
    return radius + moved + _EPS, half_z + lifted + _EPS


def crop_cylinder(points: np.ndarray, box: np.ndarray, radius: float, half_z: float) -> np.ndarray:
    """Points (M, 3) float32 (sensor frame) with xy distance < radius and |dz| < half_z."""
    points = np.asarray(points)
    xyz = points[:, :3]
    dx = xyz[:, 0] - box[0]
    dy = xyz[:, 1] - box[1]
    keep = (dx * dx + dy * dy < radius * radius) & (np.abs(xyz[:, 2] - box[2]) < half_z)
    return np.ascontiguousarray(xyz[keep], dtype=np.float32)


# ----------------------------------------------------------------------------- cache


@dataclass
class CachedFrames:
    """Cached points of one tracklet: ``data[offsets[i]:offsets[i+1]]`` is frame i (sensor
    frame, float32)."""

    data: np.ndarray  # (M, 3) float32 (memory-mapped when read from disk)
    offsets: np.ndarray  # (T + 1,) int64
    boxes: np.ndarray  # (T, 7) float64
    frames: np.ndarray  # (T,) int64

    def points(self, index: int) -> np.ndarray:
        return self.data[self.offsets[index] : self.offsets[index + 1]]

    def __len__(self) -> int:
        return len(self.boxes)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


class CropCache:
    """Per-tracklet crop cache in ``directory`` (see the module docstring).

    ``namespace`` identifies the data (e.g. dataset root + calibration mode); it enters the
    cache key together with the tracklet's boxes and the crop numbers, so a stale entry is
    never read.
    """

    def __init__(
        self, directory: str | Path, settings: SampleSettings, namespace: str = ""
    ) -> None:
        self.directory = Path(directory)
        self.settings = settings
        self.namespace = namespace
        self._open: dict[str, CachedFrames] = {}

    # -- keys and paths
    def key(self, tracklet: Any) -> str:
        h = hashlib.sha1()
        s = self.settings
        text = (
            f"v{CACHE_VERSION}|{self.namespace}|{tracklet.id}|{s.crop}|"
            f"{s.samples.previous_shift}|{list(tracklet.frames)}"
            + (f"|shift {s.samples.box_shift}" if s.samples.box_shift else "")
            + (f"|shift_z {s.samples.box_shift_z}" if s.samples.box_shift_z else "")
        )
        h.update(text.encode())
        h.update(np.ascontiguousarray(tracklet.boxes, dtype=np.float64).tobytes())
        return h.hexdigest()[:16]

    def paths(self, tracklet: Any) -> tuple[Path, Path]:
        stem = f"{_safe(str(tracklet.id))}-{self.key(tracklet)}"
        return self.directory / f"{stem}.points.npy", self.directory / f"{stem}.index.npz"

    def has(self, tracklet: Any) -> bool:
        points_path, index_path = self.paths(tracklet)
        return points_path.is_file() and index_path.is_file()

    # -- building
    def build(
        self,
        dataset: Any,
        tracklets: Sequence[Any],
        shard: tuple[int, int] = (0, 1),
        progress: Callable[[int, int], None] | None = None,
    ) -> int:
        """Cache every tracklet of ``tracklets`` not cached yet (this shard: position %
        world == rank). Scans are read once per scene and frame; memory holds the crops of
        one scene at a time. Returns the number of tracklets written."""
        self.directory.mkdir(parents=True, exist_ok=True)
        rank, world = shard
        todo = [t for k, t in enumerate(tracklets) if k % world == rank and not self.has(t)]
        by_scene: dict[Any, list[Any]] = {}
        for t in todo:
            by_scene.setdefault((getattr(t, "dataset", ""), t.scene), []).append(t)
        done = 0
        for group in by_scene.values():
            users: dict[int, list[tuple[int, int]]] = {}  # frame -> [(tracklet k, position)]
            for k, t in enumerate(group):
                for pos, frame in enumerate(t.frames):
                    users.setdefault(int(frame), []).append((k, pos))
            parts: list[list[np.ndarray | None]] = [[None] * len(t.frames) for t in group]
            for frame in sorted(users):
                k0, pos0 = users[frame][0]
                scan = dataset.load_points(group[k0], pos0)
                for k, pos in users[frame]:
                    box = as_boxes(group[k].boxes[pos])
                    radius, half_z = cache_region(box, self.settings)
                    parts[k][pos] = crop_cylinder(scan, box, radius, half_z)
            for k, t in enumerate(group):
                self._write(t, parts[k])
                parts[k] = []
                done += 1
                if progress is not None:
                    progress(done, len(todo))
        return done

    def _write(self, tracklet: Any, parts: list[np.ndarray]) -> None:
        points_path, index_path = self.paths(tracklet)
        counts = np.array([len(p) for p in parts], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        data = np.concatenate(parts, axis=0) if parts else np.zeros((0, 3), np.float32)
        data = np.ascontiguousarray(data, dtype=np.float32).reshape(-1, 3)
        atomic_write(points_path, lambda fh: np.save(fh, data))
        atomic_write(
            index_path,
            lambda fh: np.savez(
                fh,
                offsets=offsets,
                boxes=np.asarray(tracklet.boxes, dtype=np.float64),
                frames=np.asarray(tracklet.frames, dtype=np.int64),
                key=np.array(self.key(tracklet)),
                version=np.array(CACHE_VERSION),
            ),
        )

    # -- reading
    def frames(self, tracklet: Any) -> CachedFrames:
        """The cached frames of ``tracklet`` (memory-mapped; kept open)."""
        key = str(tracklet.id)
        cached = self._open.get(key)
        if cached is not None:
            return cached
        points_path, index_path = self.paths(tracklet)
        if not (points_path.is_file() and index_path.is_file()):
            raise DataError(
                f"crop cache has no entry for tracklet {tracklet.id} in {self.directory}"
            )
        try:
            with np.load(index_path) as index:
                offsets = index["offsets"].astype(np.int64)
                boxes = index["boxes"].astype(np.float64)
                frame_ids = index["frames"].astype(np.int64)
            data = np.load(points_path, mmap_mode="r")
        except (OSError, ValueError, KeyError, EOFError) as exc:
            raise DataError(f"{index_path}: unreadable crop cache entry ({exc})") from None
        if data.ndim != 2 or data.shape[1] != 3 or offsets[-1] != len(data):
            raise DataError(f"{points_path}: crop cache entry does not match its index")
        cached = CachedFrames(data, offsets, boxes, frame_ids)
        self._open[key] = cached
        return cached

    def __getstate__(self) -> dict:  # workers re-open the memory maps themselves
        state = dict(self.__dict__)
        state["_open"] = {}
        return state


def build_cache_for(
    dataset: Any,
    tracklets: Sequence[Any],
    cache: CropCache,
    shard: tuple[int, int] = (0, 1),
    log_fn: Callable[[str], None] | None = None,
) -> int:
    """Build ``cache`` for ``tracklets`` with a short progress report every ~10 s."""
    start = time.monotonic()
    last = [start]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if log_fn is not None and now - last[0] > 10:
            last[0] = now
            log_fn(f"crop cache: {done}/{total} tracklets ({now - start:.0f} s)")

    return cache.build(dataset, tracklets, shard=shard, progress=progress)
