"""The loss sums of one training epoch on one rank, and their reduction over the ranks.

A mid-epoch checkpoint stores the reduced sums as ``metrics["running"]`` (``sums`` per loss
part, ``count``, ``skipped``, ``time`` seconds); a run resumed from it continues them on rank 0
(other ranks start from zero: sums are reduced at the epoch's end).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import torch

from mcstn.training import distributed as D

PART_KEYS = ("loss", "focal", "offset", "z")  # the loss parts summed (same order on every rank)


@dataclass
class EpochSums:
    """This rank's sums over an epoch's steps: loss part × batch size (``sums``), samples
    (``count``), skipped samples; ``before_s``: training seconds of the epoch before a resume,
    ``started``: ``time.monotonic()`` at the (re)start, ``samples``: samples since then."""

    sums: dict[str, float] = field(default_factory=dict)
    count: float = 0.0
    skipped: float = 0.0
    before_s: float = 0.0
    started: float = field(default_factory=time.monotonic)
    samples: int = 0

    @classmethod
    def resumed(cls, running: dict[str, Any] | None) -> EpochSums:
        """The sums an epoch starts from: a checkpoint's ``running`` dict, or zero."""
        run = running or {}
        return cls(
            dict(run.get("sums", {})),
            float(run.get("count", 0.0)),
            float(run.get("skipped", 0.0)),
            float(run.get("time", 0.0)),
        )

    def add(self, parts: dict[str, float], n: int) -> None:
        """Add one batch of ``n`` samples with mean loss parts ``parts``."""
        for k in PART_KEYS:
            self.sums[k] = self.sums.get(k, 0.0) + parts[k] * n
        self.count += n
        self.samples += n

    def mean_loss(self) -> float:
        return self.sums.get("loss", 0.0) / max(self.count, 1)

    def elapsed_s(self) -> float:
        """Training seconds of the epoch so far (also before a resume)."""
        return self.before_s + time.monotonic() - self.started

    def reduced(self, dist: D.DistInfo, device: torch.device) -> list[float]:
        """[sum per part in ``PART_KEYS`` order..., count, skipped] over all ranks."""
        values = [self.sums.get(k, 0.0) for k in PART_KEYS] + [self.count, self.skipped]
        return D.all_reduce_sum(values, dist, device)

    def running(self, dist: D.DistInfo, device: torch.device) -> dict[str, Any]:
        """The reduced sums as a checkpoint's ``running`` dict (a collective: every rank)."""
        red = self.reduced(dist, device)
        return {
            "sums": dict(zip(PART_KEYS, red[:-2])),
            "count": red[-2],
            "skipped": red[-1],
            "time": self.elapsed_s(),
        }

    def continue_from(self, running: dict[str, Any], is_main: bool) -> None:
        """After a mid-epoch checkpoint under DDP: rank 0 holds the reduced sums, the other
        ranks start again from zero (so the epoch's final reduction counts every step once)."""
        if is_main:
            self.sums = dict(running["sums"])
            self.count, self.skipped = running["count"], running["skipped"]
        else:
            self.sums, self.count, self.skipped = {k: 0.0 for k in PART_KEYS}, 0.0, 0.0

    def train_metrics(self, dist: D.DistInfo, device: torch.device) -> tuple[dict, float]:
        """The metrics row's training part (mean loss parts, samples, skipped, samples/s) and
        the epoch's training seconds (a collective: every rank)."""
        red = self.reduced(dist, device)
        train_time = self.elapsed_s()
        row: dict[str, Any] = {}
        total = max(red[-2], 1.0)
        for k, v in zip(PART_KEYS, red[:-2]):
            row[f"train_{k}"] = v / total
        row["train_samples"] = int(red[-2])
        row["skipped"] = int(red[-1])
        row["samples_per_s"] = red[-2] / max(train_time, 1e-9)
        return row, train_time
