"""The dataset-independent tracklet type and the protocol every tracking dataset follows."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from mcstn.errors import DataError


def select_classes(
    category: str | Iterable[str],
    everything: Sequence[str],
    known: Sequence[str],
    dataset: str,
    accepted: str | None = None,
) -> tuple[str, ...]:
    """Class names a user asked for, in the dataset's spelling.

    ``category``: ``"all"`` (→ ``everything``), a comma-separated string or a list; names match
    ``known`` case-insensitively and repeats are dropped, first order kept. An unknown name is a
    DataError naming ``dataset`` and the ``accepted`` names (default: ``known``).
    """
    if isinstance(category, str):
        if category.strip().lower() == "all":
            return tuple(everything)
        names = [c.strip() for c in category.split(",") if c.strip()]
    else:
        names = [str(c) for c in category]
    by_lower = {c.lower(): c for c in known}
    out: list[str] = []
    for name in names:
        canonical = by_lower.get(name.lower())
        if canonical is None:
            hint = accepted if accepted is not None else ", ".join(known)
            raise DataError(f"unknown {dataset} class {name!r}: use one of {hint}")
        if canonical not in out:
            out.append(canonical)
    if not out:
        raise DataError(f"no class given in {category!r}")
    return tuple(out)


@dataclass
class Tracklet:
    """One object of one scene: ``boxes`` (T, 7) in each frame's velodyne/sensor frame, at the
    scene's frame indices ``frames`` (increasing; gaps possible where the object is unlabelled)."""

    dataset: str
    scene: int | str
    track_id: int | str
    category: str
    frames: list[int]
    boxes: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.frames = [int(f) for f in self.frames]
        self.boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 7)
        if len(self.frames) != len(self.boxes):
            raise ValueError(f"{len(self.frames)} frames but {len(self.boxes)} boxes")

    @property
    def id(self) -> str:
        return f"{self.scene}-{self.track_id}"

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def scored(self) -> np.ndarray:
        """Boolean (T,) of the frames that count in the metrics: ``meta["scored"]`` (nuScenes
        sweeps between key frames are tracked but not scored), else every frame."""
        scored = self.meta.get("scored")
        if scored is None:
            return np.ones(len(self), dtype=bool)
        return np.asarray(scored, dtype=bool).reshape(len(self))


@runtime_checkable
class TrackingDataset(Protocol):
    """What trackers, trainers and evaluators need from a dataset."""

    name: str
    tracklets: list[Tracklet]

    def load_points(self, tracklet: Tracklet, index: int) -> np.ndarray:
        """Points (N, >=3) float32 of frame ``tracklet.frames[index]``, in its sensor frame (m)."""
        ...


class TrackletSummaries:
    """Frame counts and per-category statistics shared by the dataset readers (which set
    ``self.tracklets``)."""

    tracklets: list[Tracklet]

    @property
    def num_frames(self) -> int:
        """Frames over all tracklets (one per box)."""
        return sum(len(t) for t in self.tracklets)

    def __len__(self) -> int:
        return len(self.tracklets)

    def category_counts(
        self,
        categories: Iterable[str] = (),
        extra: Callable[[Tracklet], dict[str, int]] | None = None,
    ) -> dict[str, dict[str, int]]:
        """``{category: {"tracklets", "frames", **the sums of extra(tracklet)}}``; the given
        ``categories`` are listed even when they have no tracklet."""
        out = {c: {"tracklets": 0, "frames": 0} for c in categories}
        for t in self.tracklets:
            row = out.setdefault(t.category, {"tracklets": 0, "frames": 0})
            row["tracklets"] += 1
            row["frames"] += len(t)
            for key, value in (extra(t) if extra else {}).items():
                row[key] = row.get(key, 0) + value
        return out
