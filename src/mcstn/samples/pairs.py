"""Training samples of design §4 and the per-tracklet on-disk crop cache.

A sample is built from three frames of one tracklet: the first frame 0, the previous annotated
frame i-1 and the current frame i (i >= 1). The current GT box moved by a random offset (in its
own canonical frame) is the *reference box*: the search points are the search region of that
box (its canonical frame) and the target is the GT box expressed in that frame. The template is
the first-frame GT crop plus the previous-frame crop (each in its own box's canonical frame).

Randomness: every sample draws from its own ``numpy.random.Generator`` seeded by
``SeedSequence([seed, stream, epoch, index])``, so a sample depends only on these four numbers
(not on worker count, order, or whether the crops come from the cache or the full scans).

Crop cache: per tracklet and frame, the scan points inside a vertical cylinder around the GT box
that contains every region any sample can crop from that frame (search region of any allowed
shift, any yaw; template of any allowed previous-box shift). Stored in the sensor frame as
float32, one ``.npy`` (M, 3) per tracklet (memory-mapped when read) plus a small ``.npz`` index
(per-frame offsets, boxes, frames, cache key). Crops from the cache equal crops from the scans.
"""

from __future__ import annotations

import hashlib
import logging
import re
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from torch.utils.data import Dataset

from mcstn.atomic import atomic_write
from mcstn.config.schema import ExperimentConfig, SampleConfig
from mcstn.errors import DataError
from mcstn.geometry.boxes import apply_offset, as_boxes, boxes_to_box_frame
from mcstn.geometry.crops import (
    CropSettings,
    crop_search_region,
    crop_template,
    sample_points,
    search_half_extent,
    template_half_extent,
)
from mcstn.samples.augment import augment_points, draw_augmentation, shift_ground

log = logging.getLogger(__name__)

CACHE_VERSION = 1
_EPS = 1e-3  # metres of slack on the cached region


# ----------------------------------------------------------------------------- settings


@dataclass(frozen=True)
class SampleSettings:
    """Everything sample generation needs (metres, degrees for the config's yaw numbers)."""

    samples: SampleConfig
    crop: CropSettings
    search_points: int = 1024
    template_points: int = 512

    @classmethod
    def from_config(cls, cfg: ExperimentConfig) -> SampleSettings:
        crop = CropSettings(
            scale=cfg.tracker.crop_scale,
            search_margin_xy=cfg.tracker.search_margin_xy,
            search_margin_z=cfg.tracker.search_margin_z,
            cube=tuple(cfg.model.cube),
        )
        return cls(cfg.samples, crop, cfg.model.search_points, cfg.model.template_points)


# ----------------------------------------------------------------------------- random offsets


def max_search_shift(box: np.ndarray) -> np.ndarray:
    """Largest |dx|, |dy|, |dz| (metres) a search offset can have for ``box`` after the
    replacement rule: max(min(l, 2), 1), max(min(w, 2), 1), max(min(h, 0.5), 0.5)."""
    box = as_boxes(box)
    return np.array(
        [max(min(box[4], 2.0), 1.0), max(min(box[3], 2.0), 1.0), max(min(box[5], 0.5), 0.5)]
    )


def draw_search_offset(
    rng: np.random.Generator, box: np.ndarray, sigma: Sequence[float]
) -> np.ndarray:
    """Offset (4,) = (dx, dy, dz m, dyaw rad) in ``box``'s canonical frame: Gaussian with
    ``sigma`` = (x, y, z m, yaw °); a component with |x| > min(l, 2), |y| > min(w, 2) or
    |z| > min(h, 0.5) is replaced by U(±1), U(±1), U(±0.5) m respectively (as the release)."""
    box = as_boxes(box)
    sigma = np.asarray(sigma, dtype=np.float64)
    draw = rng.normal(0.0, 1.0, size=4) * sigma
    limits = (min(box[4], 2.0), min(box[3], 2.0), min(box[5], 0.5))
    replacement = (1.0, 1.0, 0.5)
    for k in range(3):
        if abs(draw[k]) > limits[k]:
            draw[k] = rng.uniform(-replacement[k], replacement[k])
    draw[3] = np.deg2rad(draw[3])
    return draw


def draw_previous_offset(rng: np.random.Generator, shift: Sequence[float]) -> np.ndarray:
    """Offset (4,) of the previous box for candidates 1..: U(±shift[0] m) in x, y, z and
    U(±shift[1] °) yaw (returned in radians)."""
    m, deg = float(shift[0]), float(shift[1])
    out = np.empty(4)
    out[:3] = rng.uniform(-m, m, size=3)
    out[3] = np.deg2rad(rng.uniform(-deg, deg))
    return out


def cache_region(box: np.ndarray, settings: SampleSettings) -> tuple[float, float]:
    """(radius_xy, half_z) metres of the vertical cylinder around ``box`` centre that holds
    every point any sample can crop from this frame (search or template, any yaw)."""
    box = as_boxes(box)
    search = search_half_extent(box, settings.crop)
    shift = max_search_shift(box)
    template = template_half_extent(box, settings.crop)
    prev = float(settings.samples.previous_shift[0])
    radius = max(
        float(np.hypot(search[0], search[1]) + np.hypot(shift[0], shift[1])),
        float(np.hypot(template[0], template[1]) + np.hypot(prev, prev)),
    )
    half_z = max(float(search[2] + shift[2]), float(template[2] + prev))
    return radius + _EPS, half_z + _EPS


def crop_cylinder(points: np.ndarray, box: np.ndarray, radius: float, half_z: float) -> np.ndarray:
    """Points (M, 3) float32 (sensor frame) with xy distance < radius and |dz| < half_z."""
    points = np.asarray(points)
    xyz = points[:, :3]
    dx = xyz[:, 0] - box[0]
    dy = xyz[:, 1] - box[1]
    keep = (dx * dx + dy * dy < radius * radius) & (np.abs(xyz[:, 2] - box[2]) < half_z)
    return np.ascontiguousarray(xyz[keep], dtype=np.float32)


# ----------------------------------------------------------------------------- frame sources


class FrameSource(Protocol):
    """Points of one tracklet, frame by frame (position index into ``tracklet.frames``)."""

    boxes: np.ndarray  # (T, 7)

    def points(self, index: int) -> np.ndarray:  # (N, >=3) float32, sensor frame
        ...


class ScanFrames:
    """Frames read from the full scans of a dataset (no cache)."""

    def __init__(self, dataset: Any, tracklet: Any) -> None:
        self.dataset, self.tracklet = dataset, tracklet
        self.boxes = np.asarray(tracklet.boxes, dtype=np.float64)

    def points(self, index: int) -> np.ndarray:
        return self.dataset.load_points(self.tracklet, index)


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


# ----------------------------------------------------------------------------- one sample


@dataclass
class Sample:
    """One training pair. ``gt`` = (x, y, z m, yaw rad) of the GT in the search (reference
    box) frame; ``box_size`` = (w, l, h) m; ``reference`` = the shifted box (sensor frame)."""

    template: np.ndarray  # (template_points, 3) float32, template canonical frames
    search: np.ndarray  # (search_points, 3) float32, reference box canonical frame
    gt: np.ndarray  # (4,) float32
    box_size: np.ndarray  # (3,) float32
    reference: np.ndarray  # (7,) float64
    attempts: int


def make_sample(
    frames: FrameSource,
    index: int,
    candidate: int,
    rng: np.random.Generator,
    settings: SampleSettings,
) -> tuple[Sample | None, int]:
    """Build candidate ``candidate`` of annotated frame ``index`` -> (sample, attempts).
    Frame 0 (``samples.first_frame_samples``, the release) is its own previous frame.

    Redraws the offsets while the template or the search region has <= ``min_points`` points,
    at most ``max_redraws`` times; returns ``(None, attempts)`` when every draw failed.
    """
    if index < 0:
        raise ValueError(f"frame position must be >= 0, got {index}")
    cfg = settings.samples
    boxes = np.asarray(frames.boxes, dtype=np.float64)
    previous = max(index - 1, 0)
    gt, prev_gt, first_gt = boxes[index], boxes[previous], boxes[0]
    sigma = cfg.first_sigma if candidate == 0 else cfg.other_sigma
    scan, prev_scan = frames.points(index), frames.points(previous)
    first_part = crop_template(frames.points(0), first_gt, settings.crop)
    prev_part = crop_template(prev_scan, prev_gt, settings.crop) if candidate == 0 else None
    attempts = 0
    for _ in range(cfg.max_redraws + 1):
        attempts += 1
        reference = apply_offset(gt, draw_search_offset(rng, gt, sigma))
        search = crop_search_region(scan, reference, settings.crop)
        if candidate == 0:
            part = prev_part
        else:
            prev_box = apply_offset(prev_gt, draw_previous_offset(rng, cfg.previous_shift))
            part = crop_template(prev_scan, prev_box, settings.crop)
        n_template = len(first_part) + len(part)
        if len(search) <= cfg.min_points or n_template <= cfg.min_points:
            continue
        template = np.concatenate([first_part, part], axis=0)
        local = boxes_to_box_frame(gt, reference)
        target = np.array([local[0], local[1], local[2], local[6]], dtype=np.float32)
        size = np.array([gt[3], gt[4], gt[5]], dtype=np.float32)
        if cfg.augment.enabled:
            aug = draw_augmentation(rng, cfg.augment)
            # the box bottoms: the GT's in the search frame, each crop's own in the template
            search = shift_ground(search, float(target[2] - size[2] / 2), aug.ground_dz)
            template = shift_ground(template, float(-size[2] / 2), aug.ground_dz)
            search = augment_points(search, aug.keep_search, aug, rng)
            template = augment_points(template, aug.keep_template, aug, rng)
            target[:3] *= aug.scale
            size *= aug.scale
        search_xyz, _ = sample_points(search, settings.search_points, rng)
        template_xyz, _ = sample_points(template, settings.template_points, rng)
        return Sample(template_xyz, search_xyz, target, size, reference, attempts), attempts
    return None, attempts


def sample_rng(seed: int, stream: int, epoch: int, index: int) -> np.random.Generator:
    """The generator of one sample: a function of (seed, stream, epoch, index) only."""
    return np.random.default_rng(np.random.SeedSequence([seed, stream, epoch, index]))


# ----------------------------------------------------------------------------- crop cache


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


# ----------------------------------------------------------------------------- dataset


def sample_index(
    tracklets: Sequence[Any], candidates: int, first_frame: bool = False
) -> np.ndarray:
    """(N, 3) int64 rows (tracklet k, frame position i >= 1, or >= 0 with ``first_frame``,
    candidate c) in a fixed order."""
    start = 0 if first_frame else 1
    rows = [
        (k, i, c)
        for k, t in enumerate(tracklets)
        for i in range(start, len(t.frames))
        for c in range(candidates)
    ]
    return np.asarray(rows, dtype=np.int64).reshape(-1, 3)


class SampleDataset(Dataset):
    """``torch.utils.data.Dataset`` of design §4 samples over ``tracklets``.

    ``dataset[(epoch, i)]`` (or ``dataset[i]`` for epoch 0) returns a dict of numpy arrays
    (``template``, ``search``, ``gt``, ``box_size``, ``attempts``) or ``{"skipped": 1, ...}``
    when every redraw failed. Frames come from ``cache`` when given, else from the scans.
    ``stream`` separates the random streams of e.g. train (0) and validation (1) samples.
    """

    def __init__(
        self,
        dataset: Any,
        tracklets: Sequence[Any],
        settings: SampleSettings,
        seed: int = 0,
        stream: int = 0,
        cache: CropCache | None = None,
    ) -> None:
        self.dataset = dataset
        self.tracklets = list(tracklets)
        self.settings = settings
        self.seed = int(seed)
        self.stream = int(stream)
        self.cache = cache
        samples = settings.samples
        self.index = sample_index(
            self.tracklets, samples.candidates_per_frame, samples.first_frame_samples
        )

    def __len__(self) -> int:
        return len(self.index)

    def frames(self, k: int) -> FrameSource:
        tracklet = self.tracklets[k]
        if self.cache is not None:
            return self.cache.frames(tracklet)
        return ScanFrames(self.dataset, tracklet)

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, Any]:
        epoch, i = (0, key) if np.isscalar(key) else key
        i = int(i)
        k, pos, cand = (int(v) for v in self.index[i])
        rng = sample_rng(self.seed, self.stream, int(epoch), i)
        sample, attempts = make_sample(self.frames(k), pos, cand, rng, self.settings)
        if sample is None:
            return {"skipped": 1, "attempts": attempts, "index": i}
        return {
            "template": sample.template,
            "search": sample.search,
            "gt": sample.gt,
            "box_size": sample.box_size,
            "attempts": attempts,
            "index": i,
            "skipped": 0,
        }


def collate_samples(items: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Stack the non-skipped samples into tensors; ``skipped`` counts the rest."""
    items = list(items)
    kept = [it for it in items if not it["skipped"]]
    out: dict[str, Any] = {"skipped": len(items) - len(kept), "size": len(kept)}
    out["indices"] = [it["index"] for it in kept]
    for name in ("template", "search", "gt", "box_size"):
        if kept:
            out[name] = torch.from_numpy(np.stack([it[name] for it in kept]))
        else:
            out[name] = None
    return out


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
