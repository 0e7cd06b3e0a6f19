"""The training and validation samples of a run (design §4) over their crop cache.

The cache lives in ``data.cache_dir`` (default ``<train.out_dir>/cache``); every rank builds its
shard of it, and under DDP each then builds what it lacks (nodes without a shared folder).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mcstn.config.schema import ExperimentConfig
from mcstn.samples.cache import CropCache, build_cache_for
from mcstn.samples.dataset import SampleDataset
from mcstn.samples.settings import SampleSettings
from mcstn.training import distributed as D
from mcstn.training.validation import VAL_STREAM, validation_subset


@dataclass
class SampleSets:
    """``train`` samples, ``val`` samples (None without validation) and the indices (K,) of
    the val samples whose loss is measured."""

    train: SampleDataset
    val: SampleDataset | None
    val_indices: np.ndarray


def cache_directory(cfg: ExperimentConfig, out_dir: Path) -> Path:
    """The crop cache folder of a run: ``data.cache_dir``, else ``<train.out_dir>/cache``."""
    return Path(cfg.data.cache_dir) if cfg.data.cache_dir else out_dir / "cache"


def build_crop_cache(
    directory: Path,
    namespace: str,
    settings: SampleSettings,
    sources: list[tuple[Any, Any, str]],
    dist: D.DistInfo,
    log: Callable[[str], None],
) -> CropCache:
    """The crop cache in ``directory`` of every ``(dataset, tracklets, name)`` in
    ``sources``, built by all ranks (each its shard, then what it lacks)."""
    cache = CropCache(directory, settings, namespace)
    shard = (dist.rank, dist.world_size)
    for data, tracklets, name in sources:
        start = time.monotonic()
        n = build_cache_for(data, tracklets, cache, shard, log)
        if n:
            log(f"crop cache ({name}): {n} tracklets in {time.monotonic() - start:.1f} s")
    D.barrier(dist)
    if dist.enabled:  # nodes without a shared cache folder build what they lack
        for data, tracklets, _ in sources:
            build_cache_for(data, tracklets, cache, (0, 1), log)
    return cache


def prepare_sample_sets(
    cfg: ExperimentConfig,
    settings: SampleSettings,
    out_dir: Path,
    train_data: Any,
    val_data: Any | None,
    dist: D.DistInfo,
    log: Callable[[str], None],
) -> SampleSets:
    """Build the crop cache, then the sample datasets of ``train_data`` (random stream 0) and
    ``val_data`` (stream :data:`VAL_STREAM`)."""
    sources = [(train_data, train_data.tracklets, "train")]
    if val_data is not None:
        sources.append((val_data, val_data.tracklets, "val"))
    namespace = f"{cfg.data.dataset}|{cfg.data.root}|{cfg.data.legacy_calibration}"
    cache = build_crop_cache(cache_directory(cfg, out_dir), namespace, settings, sources, dist, log)
    seed = cfg.train.seed
    train = SampleDataset(train_data, train_data.tracklets, settings, seed, 0, cache)
    val = None
    val_indices = np.zeros(0, dtype=np.int64)
    if val_data is not None:
        val = SampleDataset(val_data, val_data.tracklets, settings, seed, VAL_STREAM, cache)
        val_indices = validation_subset(len(val), cfg.train.val_samples)
    log(
        f"samples: {len(train)} train "
        f"({len(train_data.tracklets)} tracklets), {len(val_indices)} val"
    )
    return SampleSets(train, val, val_indices)
