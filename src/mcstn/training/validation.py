"""Per-epoch validation of a training run (design §4): which val samples the loss is measured
on, their mean loss parts over all ranks, and the tracking Success / Precision of the model on
val tracklets; which epoch is the best."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import torch

from mcstn.config.schema import ExperimentConfig
from mcstn.evaluation.runner import evaluate_tracking, select_tracklets
from mcstn.training.distributed import DistInfo
from mcstn.training.epoch_sums import PART_KEYS, EpochSums

VAL_STREAM = 1  # random stream of validation samples (train samples use 0)


def validation_subset(n: int, limit: int | None) -> np.ndarray:
    """Indices (K,) int64 of the val samples whose loss is measured: all ``n``, or a fixed,
    evenly spread subset of about ``limit`` of them."""
    idx = np.arange(n, dtype=np.int64)
    if limit is not None and n > limit:
        idx = np.unique(np.linspace(0, n - 1, int(limit)).round().astype(np.int64))
    return idx


@torch.no_grad()
def mean_validation_loss(
    batches: Iterable[dict[str, Any]],
    forward_loss: Callable[[dict[str, Any]], tuple[torch.Tensor, dict[str, float]]],
    dist: DistInfo,
    device: torch.device,
) -> dict[str, float]:
    """``val_<part>``: the loss parts of this rank's collated val ``batches`` averaged over
    the samples of every rank (empty when there was none)."""
    sums = EpochSums()
    for batch in batches:
        if batch["size"] == 0:
            continue
        _, parts = forward_loss(batch)
        sums.add(parts, batch["size"])
    totals = sums.reduced(dist, device)
    count = totals[-2]
    if count == 0:
        return {}
    return {f"val_{k}": v / count for k, v in zip(PART_KEYS, totals[:-2])}


def tracking_scores(
    model: torch.nn.Module,
    data: Any,
    cfg: ExperimentConfig,
    device: torch.device,
    tracklets: list | None = None,
) -> dict[str, float]:
    """``val_success`` / ``val_precision`` (the Mean row) of ``model`` on ``tracklets`` of
    ``data`` (default: :func:`validation_tracklets`)."""
    model.eval()
    result = evaluate_tracking(
        model,
        data,
        cfg,
        device,
        tracklets=tracklets if tracklets is not None else validation_tracklets(data, cfg),
        progress=False,
    )
    summary = result.summary()
    rows = summary.get("categories", summary)  # {"categories": {..., "Mean": {...}}}
    mean = rows["Mean"]
    return {"val_success": float(mean["success"]), "val_precision": float(mean["precision"])}


def validation_tracklets(data: Any, cfg: ExperimentConfig) -> list:
    """The val tracklets tracked each epoch: ``train.val_tracklets`` of them, evenly spread."""
    return select_tracklets(data, cfg.train.val_tracklets)


def compare_with_best(
    row: dict[str, Any], best: float | None, best_key: str
) -> tuple[bool, float | None, str]:
    """Whether the epoch of metrics ``row`` beats ``best`` (the value of ``best_key``) ->
    (better, new best, new best key). Best = highest val Success; without tracking
    validation, lowest val loss (a Success, once seen, is never replaced by a loss)."""
    if "val_success" in row:
        if best_key != "val_success":
            best_key, best = "val_success", None
        value, higher = row["val_success"], True
    elif "val_loss" in row and not (best_key == "val_success" and best is not None):
        best_key = "val_loss"
        value, higher = row["val_loss"], False
    else:
        return False, best, best_key
    better = best is None or (value > best if higher else value < best)
    if better:
        best = float(value)
    return better, best, best_key
