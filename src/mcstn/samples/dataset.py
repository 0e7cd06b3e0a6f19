"""The ``torch.utils.data.Dataset`` of the training samples (design §4) and its collate.

A sample is addressed by (epoch, index); its frames come from the crop cache
(:mod:`.cache`) when one is given, else from the dataset's full scans.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from mcstn.samples.cache import CropCache
from mcstn.samples.pairs import FrameSource, ScanFrames, make_sample, sample_rng
from mcstn.samples.settings import SampleSettings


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
