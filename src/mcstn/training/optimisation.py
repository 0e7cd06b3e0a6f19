"""The network of a training run and what trains it (design §4): MCSTN initialised from
``train.seed`` (or fine-tuned from ``train.init_weights``), its loss, Adam, StepLR, the
precision of the forward (:mod:`.precision`: float32, bfloat16 autocast, or float16 AMP with
its gradient scaler on CUDA), optional gradient clipping and, under ``torchrun``, the
DistributedDataParallel wrapper; one optimiser step on a batch of samples."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from mcstn.config.schema import ExperimentConfig
from mcstn.model.targets import encode_targets
from mcstn.training.distributed import DistInfo
from mcstn.training.precision import TrainPrecision


@dataclass
class Optimisation:
    """``model``: the network (SyncBatchNorm under DDP on CUDA with ``train.sync_bn``);
    ``ddp``: what the training steps call (the DDP wrapper, or ``model`` itself);
    ``precision``: the arithmetic of the forward (the scaler is enabled for float16 only)."""

    model: torch.nn.Module
    ddp: torch.nn.Module
    criterion: torch.nn.Module
    optimizer: torch.optim.Optimizer
    scheduler: Any
    scaler: torch.amp.GradScaler
    cfg: ExperimentConfig
    device: torch.device
    precision: TrainPrecision

    def forward_loss(
        self, batch: dict[str, Any], net: torch.nn.Module | None = None
    ) -> tuple[torch.Tensor, dict[str, float]]:
        """Loss and its logging parts of a collated ``batch`` (template, search, gt,
        box_size) through ``net`` (default: ``ddp``)."""
        dev = self.device
        template = batch["template"].to(dev, non_blocking=True)
        search = batch["search"].to(dev, non_blocking=True)
        targets = encode_targets(batch["gt"].to(dev), batch["box_size"].to(dev), self.cfg.model)
        with self.precision.autocast():
            preds = (self.ddp if net is None else net)(template, search)
        preds = [{k: v.float() for k, v in p.items()} for p in preds]  # the loss in float32
        return self.criterion(preds, targets)

    def train_step(self, batch: dict[str, Any]) -> dict[str, float]:
        """One optimiser step on ``batch`` -> logging floats (loss parts)."""
        self.ddp.train()
        self.optimizer.zero_grad(set_to_none=True)
        loss, parts = self.forward_loss(batch)
        self.scaler.scale(loss).backward()
        if self.cfg.train.grad_clip:
            self.scaler.unscale_(self.optimizer)
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.train.grad_clip)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        return parts


def load_init_weights(
    model: torch.nn.Module, source: str, cfg: ExperimentConfig, log: Callable[[str], None]
) -> None:
    """Fine-tuning: start from the weights of ``source`` (a resumed run then restores
    its own checkpoint over them)."""
    from mcstn.model.checkpoints import (
        INPUT_FIELDS,
        checkpoint_model_config,
        load_checkpoint,
        load_model_weights,
        resolve_source,
    )

    path = resolve_source(source)
    ckpt = load_checkpoint(path)
    load_model_weights(model, ckpt, cfg, ignore=INPUT_FIELDS)
    log(f"initial weights from {path}")
    made_with = checkpoint_model_config(ckpt)
    for name in INPUT_FIELDS:
        theirs, mine = getattr(made_with, name), getattr(cfg.model, name)
        if theirs != mine:
            log(f"  they were trained with model.{name}={theirs}; this run uses {mine}")


def build_optimisation(
    cfg: ExperimentConfig,
    device: torch.device,
    dist: DistInfo,
    precision: TrainPrecision,
    log: Callable[[str], None],
) -> Optimisation:
    """The network on ``device`` and its optimisation as ``cfg.train`` says, its forward in
    ``precision`` (:func:`mcstn.training.precision.training_precision`)."""
    from mcstn.model import MCSTN, MCSTNLoss

    tc = cfg.train
    torch.manual_seed(tc.seed)
    model = MCSTN(cfg.model)
    if tc.init_weights:
        load_init_weights(model, tc.init_weights, cfg, log)
    model = model.to(device)
    if dist.enabled and device.type == "cuda" and tc.sync_bn:
        model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
    criterion = MCSTNLoss(cfg.model)
    optimizer = torch.optim.Adam(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    scheduler = torch.optim.lr_scheduler.StepLR(
        optimizer, step_size=tc.lr_step_epochs, gamma=tc.lr_decay
    )
    scaler = precision.grad_scaler()
    if dist.enabled:
        ids = [device.index] if device.type == "cuda" else None
        ddp = torch.nn.parallel.DistributedDataParallel(model, device_ids=ids)
    else:
        ddp = model
    return Optimisation(model, ddp, criterion, optimizer, scheduler, scaler, cfg, device, precision)
