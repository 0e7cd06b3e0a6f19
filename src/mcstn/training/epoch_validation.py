"""What the trainer validates after an epoch (design §4.4, §4.5): the loss parts on the fixed
val-sample subset and the tracking Success / Precision of the val tracklets (with real pairs,
the simulated worlds and the held-out real objects together), and when."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader

from mcstn.config.schema import ExperimentConfig
from mcstn.training import distributed as D
from mcstn.training.optimisation import Optimisation
from mcstn.training.real_pairs import RealPairs, combined_scores
from mcstn.training.validation import mean_validation_loss, tracking_scores


@dataclass
class EpochValidator:
    """The validation of one run. ``loader(dataset, batches)`` builds the trainer's
    DataLoader; ``val_samples`` / ``val_indices``: the val-sample set and its fixed subset;
    ``val_data``: the simulated val dataset (None: none); ``real_pairs``: the mined objects
    (None: no real pairs)."""

    cfg: ExperimentConfig
    net: Optimisation
    dist: D.DistInfo
    device: torch.device
    loader: Callable[[Any, list[list[tuple[int, int]]]], DataLoader]
    val_samples: Any | None
    val_indices: np.ndarray
    val_data: Any | None
    real_pairs: RealPairs | None

    @torch.no_grad()
    def loss(self) -> dict[str, float]:
        """Mean loss parts over the fixed val-sample subset (eval mode: last stage only)."""
        if self.val_samples is None or len(self.val_indices) == 0:
            return {}
        model = self.net.model
        model.eval()
        mine = self.val_indices[
            D.shard_indices(len(self.val_indices), self.dist.rank, self.dist.world_size)
        ]
        bs = self.cfg.train.batch_size
        batches = [[(0, int(i)) for i in mine[s : s + bs]] for s in range(0, len(mine), bs)]
        forward = functools.partial(self.net.forward_loss, net=model)
        loaded = self.loader(self.val_samples, batches)
        return mean_validation_loss(
            loaded, forward, self.dist, D.reduce_device(self.dist, self.device)
        )

    def tracking(self) -> dict[str, float]:
        """Success / Precision (Mean row) on ``train.val_tracklets`` val tracklets (rank 0);
        with real pairs, the mean of the simulated worlds and the held-out real objects."""
        if not self.dist.is_main:
            return {}
        model = self.net.model
        if self.real_pairs is not None:
            return combined_scores(model, self.val_data, self.real_pairs, self.cfg, self.device)
        if self.val_data is None:
            return {}
        return tracking_scores(model, self.val_data, self.cfg, self.device)

    def due(self, epoch: int) -> bool:
        """Whether ``epoch`` (0-based) is validated: every ``train.val_every`` epochs and the
        last."""
        tc = self.cfg.train
        return (epoch + 1) % max(tc.val_every, 1) == 0 or epoch + 1 == tc.epochs

    def numbers(self) -> dict[str, float]:
        """Loss parts and tracking scores, with ``val_time_s``."""
        start = time.monotonic()
        row = {**self.loss(), **self.tracking()}
        row["val_time_s"] = time.monotonic() - start
        return row
