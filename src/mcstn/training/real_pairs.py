"""Real pairs in training (design §4.5): the mined tree of ``real_pairs.root`` split by object
into training and held-out tracklets, the mixed training samples, and the validation score
that counts the held-out real objects as one world beside the simulator's validation worlds."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import torch

from mcstn.config.schema import ExperimentConfig
from mcstn.data.mined import observed_lengths, split_by_object, track_objects
from mcstn.errors import DataError
from mcstn.samples.dataset import SampleDataset
from mcstn.samples.distractors import densest_views
from mcstn.samples.mixed import MixedSamples
from mcstn.samples.settings import SampleSettings
from mcstn.training.distributed import DistInfo
from mcstn.training.sample_sets import build_crop_cache, cache_directory
from mcstn.training.validation import tracking_scores, validation_tracklets


@dataclass
class RealPairs:
    """The mined tree's dataset and its tracklets, split by object."""

    dataset: Any  # KittiTracking over real_pairs.root
    train: list[Any]
    val: list[Any]
    track_objects: dict[int, int]  # track id -> mined object (mined.json)

    @property
    def objects(self) -> tuple[int, int]:
        """(training, held-out) object counts."""

        def count(tracklets: list[Any]) -> int:
            return len({(t.scene, self.track_objects[int(t.track_id)]) for t in tracklets})

        return count(self.train), count(self.val)


def open_real_pairs(cfg: ExperimentConfig) -> RealPairs | None:
    """The real pairs ``cfg.real_pairs`` names (None without ``real_pairs.root``)."""
    rp = cfg.real_pairs
    if rp.root is None:
        return None
    from mcstn.data.kitti import KittiTracking

    if not Path(rp.root).is_dir():
        raise DataError(f"real_pairs.root {rp.root}: no such folder (a tree of `mcstn mine`)")
    dataset = KittiTracking(rp.root, split="all", category=cfg.data.category)
    tracklets = [t for t in dataset.tracklets if len(t.frames) >= 2]
    if not tracklets:
        raise DataError(
            f"real_pairs.root {rp.root}: no mined {cfg.data.category} tracklet of 2 or more "
            "frames (mining finds cars and vans only)"
        )
    objects = track_objects(rp.root)
    train, val = split_by_object(tracklets, objects, rp.val_objects, rp.split_seed)
    if rp.min_observed_length > 0:
        seen = observed_lengths(rp.root)
        train = [t for t in train if seen[objects[int(t.track_id)]] >= rp.min_observed_length]
        if not train:
            raise DataError(
                f"real_pairs.min_observed_length {rp.min_observed_length} m leaves no mined "
                f"training object in {rp.root} (lower it)"
            )
    return RealPairs(dataset, train, val, objects)


def mix_real_pairs(
    cfg: ExperimentConfig,
    settings: SampleSettings,
    out_dir: Path,
    simulated: SampleDataset | None,
    real: RealPairs,
    dist: DistInfo,
    log: Callable[[str], None],
) -> MixedSamples:
    """The training samples: ``simulated`` and the real training tracklets' samples (their own
    crop cache, ``<cache>/real``; boxes moved by ``real_pairs.box_shift`` and ``box_shift_z``;
    ``real_pairs.passers`` of them with one of the 3 densest training cars driven past, design
    §4.9), ``real_pairs.fraction`` of each epoch real."""
    rp = cfg.real_pairs
    samples = replace(
        settings.samples, box_shift=rp.box_shift, box_shift_z=rp.box_shift_z, passers=rp.passers
    )
    shapes = densest_views(real.dataset, real.train, 3) if rp.passers > 0 else ()
    settings = replace(settings, samples=samples, passer_shapes=shapes)
    directory = cache_directory(cfg, out_dir) / "real"
    namespace = f"real|{Path(cfg.real_pairs.root).resolve()}"
    sources = [(real.dataset, real.train, "real")]
    cache = build_crop_cache(directory, namespace, settings, sources, dist, log)
    samples = SampleDataset(real.dataset, real.train, settings, cfg.train.seed, 2, cache)
    mixed = MixedSamples(simulated, samples, cfg.real_pairs.fraction, cfg.train.seed)
    n_train, n_val = real.objects
    log(
        f"real pairs: {len(samples)} samples of {len(real.train)} mined tracklets "
        f"({n_train} objects; {n_val} held out, {len(real.val)} tracklets), "
        f"{mixed.n_real} of {len(mixed)} positions an epoch real"
    )
    return mixed


def combined_scores(
    model: torch.nn.Module,
    sim_data: Any | None,
    real: RealPairs,
    cfg: ExperimentConfig,
    device: torch.device,
) -> dict[str, float]:
    """``val_success`` / ``val_precision``: the mean over the simulator's validation worlds
    (the scenes of the tracked val tracklets, each one world) and the held-out real objects
    (one world); each side's own numbers as ``val_<metric>_sim`` / ``val_<metric>_real``."""
    sides: list[tuple[str, dict[str, float], int]] = []  # (name, scores, worlds)
    if sim_data is not None:
        worlds = len({t.scene for t in validation_tracklets(sim_data, cfg)})
        sides.append(("sim", tracking_scores(model, sim_data, cfg, device), worlds))
    if real.val:
        held = tracking_scores(model, real.dataset, cfg, device, tracklets=real.val)
        sides.append(("real", held, 1))
    out: dict[str, float] = {}
    total = sum(worlds for _, _, worlds in sides)
    for key in ("val_success", "val_precision"):
        for name, scores, _ in sides:
            out[f"{key}_{name}"] = scores[key]
        if total:
            out[key] = sum(worlds * scores[key] for _, scores, worlds in sides) / total
    return out
