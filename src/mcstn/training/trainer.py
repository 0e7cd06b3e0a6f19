"""The training loop of design §4: Adam, StepLR, optional gradient clipping, bfloat16 autocast
(``train.precision``) or float16 AMP (``train.amp``, CUDA only; :mod:`.precision`),
per-epoch validation (:mod:`.epoch_validation`), ``last.pt`` /
``best.pt`` checkpoints, exact resume (also mid-epoch), DDP through ``torchrun``.

Outputs in ``train.out_dir``: ``config.yaml``, ``metrics.csv`` (one row per epoch),
``steps.csv`` (global step, epoch, loss), ``last.pt``, ``best.pt``, ``cache/`` (crop cache unless
``data.cache_dir`` is set), ``tb/`` (TensorBoard, optional); see :mod:`.records`.

Reproducibility: the model is initialised from ``train.seed``; every sample is a function of
(seed, epoch, sample index) and the sample order of an epoch a function of (seed, epoch), so a
resumed run (from an epoch boundary or a mid-epoch checkpoint) repeats the uninterrupted run's
losses exactly on the same machine and thread count.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import torch
from torch.utils.data import DataLoader

from mcstn.config.base import save_config
from mcstn.config.schema import ExperimentConfig
from mcstn.errors import CheckpointError, ConfigError
from mcstn.model.checkpoints import load_checkpoint
from mcstn.samples.dataset import collate_samples
from mcstn.samples.settings import SampleSettings
from mcstn.training import distributed as D
from mcstn.training.epoch_sums import EpochSums
from mcstn.training.epoch_validation import EpochValidator
from mcstn.training.optimisation import build_optimisation
from mcstn.training.precision import training_precision
from mcstn.training.real_pairs import mix_real_pairs, open_real_pairs
from mcstn.training.records import (
    EpochProgress,
    epoch_summary,
    log_to_stderr,
    open_steps_log,
    write_epoch_scalars,
    write_metrics,
)
from mcstn.training.resume import (
    capture_rng_states,
    restore_training_state,
    resume_warnings,
    save_checkpoint,
)
from mcstn.training.sample_sets import prepare_sample_sets
from mcstn.training.validation import compare_with_best


def resolve_device(name: str) -> torch.device:
    dev = torch.device(name)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device {name!r} requested but CUDA is not available")
    return dev


def open_split(cfg: ExperimentConfig, split: str):
    """The dataset of ``cfg.data`` for ``split`` in ("train", "val", "test")."""
    from mcstn.data.registry import build_dataset

    return build_dataset(cfg.data, getattr(cfg.data, f"{split}_split"))


class Trainer:
    """Train MCSTN as ``cfg`` says.

    ``train_data`` / ``val_data``: tracking datasets (``.tracklets``, ``.load_points``); built
    from ``cfg.data`` when None. ``val_data=False`` disables validation. ``on_step(global_step,
    loss)`` is called after every batch (a test hook: raising there simulates a crash).
    """

    def __init__(
        self,
        cfg: ExperimentConfig,
        device: str = "cpu",
        resume: bool = False,
        train_data: Any = None,
        val_data: Any = None,
        on_step: Callable[[int, float], None] | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.cfg = cfg
        self.resume = resume
        self.on_step = on_step
        self.dist, self.device = D.init_distributed(str(resolve_device(device)))
        self.log = log or log_to_stderr
        if not self.dist.is_main:
            self.log = lambda msg: None
        tc = cfg.train
        if tc.threads:
            torch.set_num_threads(int(tc.threads))
        self.out_dir = Path(tc.out_dir)
        self.settings = SampleSettings.from_config(cfg)
        self.precision = training_precision(tc, self.device)
        self.amp = self.precision.scales_loss  # float16 AMP with its gradient scaler (CUDA)
        self.log(f"training precision: {self.precision.name} (train.precision={tc.precision})")

        self.net = net = build_optimisation(cfg, self.device, self.dist, self.precision, self.log)
        self.model, self.ddp, self.criterion = net.model, net.ddp, net.criterion  # (the same)
        self.optimizer, self.scheduler, self.scaler = net.optimizer, net.scheduler, net.scaler

        self.train_data = train_data if train_data is not None else open_split(cfg, "train")
        if val_data is None:
            val_data = open_split(cfg, "val")
        self.val_data = val_data or None
        self.real_pairs = open_real_pairs(cfg)  # mined real tracklets (design §4.5) or None
        self.start_epoch = 0
        self.start_step = 0
        self.global_step = 0
        self.history: list[dict[str, Any]] = []
        self.best: float | None = None
        self.best_key = "val_success"
        self.running: dict[str, Any] | None = None
        self.step_losses: list[tuple[int, float]] = []
        self._tb = None

    # ------------------------------------------------------------------ setup
    def _prepare_data(self) -> None:
        sets = prepare_sample_sets(
            self.cfg,
            self.settings,
            self.out_dir,
            self.train_data,
            self.val_data,
            self.dist,
            self.log,
        )
        self.train_samples = sets.train
        self.validator = EpochValidator(
            self.cfg,
            self.net,
            self.dist,
            self.device,
            self._loader,
            sets.val,
            sets.val_indices,
            self.val_data,
            self.real_pairs,
        )
        if self.real_pairs is not None:
            self.train_samples = mix_real_pairs(
                self.cfg,
                self.settings,
                self.out_dir,
                sets.train,
                self.real_pairs,
                self.dist,
                self.log,
            )

    def _restore(self) -> None:
        path = self.out_dir / "last.pt"
        if not path.is_file():
            raise CheckpointError(f"nothing to resume: {path} does not exist")
        ckpt = load_checkpoint(path, map_location="cpu")  # RNG states must stay on the CPU
        scaler = self.scaler if self.amp else None
        restore_training_state(ckpt, self.model, self.optimizer, self.scheduler, scaler, self.cfg)
        self.start_epoch = int(ckpt["epoch"])
        self.start_step = int(ckpt.get("step_in_epoch", 0))
        self.global_step = int(ckpt.get("global_step", 0))
        metrics = ckpt.get("metrics", {}) or {}
        self.history = list(metrics.get("history", []))
        self.best = metrics.get("best")
        self.best_key = metrics.get("best_key", self.best_key)
        running = metrics.get("running")
        if running and self.start_step > 0 and self.dist.is_main:
            self.running = running  # other ranks start from zero; sums are reduced at epoch end
        for warning in resume_warnings(ckpt.get("config", {}) or {}, self.cfg):
            self.log(warning)
        saved = metrics.get("precision")
        if saved is not None and saved != self.precision.name:
            self.log(
                f"warning: the checkpoint trained in {saved}, this run in "
                f"{self.precision.name}; the resumed run will not repeat the original exactly"
            )
        self.log(
            f"resumed from {path}: epoch {self.start_epoch + 1}, "
            f"step {self.start_step} (global {self.global_step})"
        )

    # ------------------------------------------------------------------ steps
    def _skip_batch(self, batch: dict[str, Any]) -> bool:
        """Whether to skip this step (empty batch here, or anywhere under DDP)."""
        empty = float(batch["size"] == 0)
        if self.dist.enabled:
            empty = D.all_reduce_sum([empty], self.dist, self._reduce_device)[0]
        return empty > 0

    @property
    def _reduce_device(self) -> torch.device:
        return D.reduce_device(self.dist, self.device)

    def train_step(self, batch: dict[str, Any]) -> dict[str, float]:
        """One optimiser step on ``batch`` -> logging floats (loss parts)."""
        return self.net.train_step(batch)

    def _loader(self, dataset, batches: list[list[tuple[int, int]]]) -> DataLoader:
        workers = int(self.cfg.train.workers)
        return DataLoader(
            dataset,
            batch_sampler=batches,
            collate_fn=collate_samples,
            num_workers=workers,
            pin_memory=self.device.type == "cuda",
            prefetch_factor=4 if workers else None,
        )

    # ------------------------------------------------------------------ outputs
    def _tensorboard(self):
        if self._tb is None and self.cfg.train.tensorboard and self.dist.is_main:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:
                self.log("warning: tensorboard is not installed (pip install mcstn[tensorboard])")
                self.cfg.train.tensorboard = False
                return None
            self._tb = SummaryWriter(str(self.out_dir / "tb"))
        return self._tb

    def _save(self, name: str, epoch: int, step_in_epoch: int, extra: dict | None = None) -> None:
        if not self.dist.is_main:
            return
        metrics = {
            "history": self.history,
            "best": self.best,
            "best_key": self.best_key,
            "latest": self.history[-1] if self.history else {},
            "precision": self.precision.name,  # what the steps computed in
        }
        metrics.update(extra or {})
        save_checkpoint(
            self.out_dir / name,
            self.model,
            self.optimizer,
            self.scheduler,
            epoch,
            self.cfg,
            capture_rng_states(),
            metrics,
            step_in_epoch=step_in_epoch,
            global_step=self.global_step,
            scaler=self.scaler,
        )

    # ------------------------------------------------------------------ main loop
    def fit(self) -> list[dict[str, Any]]:
        """Train for ``train.epochs`` epochs (from the checkpoint with ``resume``) -> history."""
        if self.dist.is_main:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            save_config(self.cfg, self.out_dir / "config.yaml")
        D.barrier(self.dist)
        if self.resume:
            self._restore()
        self._prepare_data()
        steps_log = None
        if self.dist.is_main:
            steps_log = open_steps_log(self.out_dir / "steps.csv", self.resume, self.global_step)
        if len(self.train_samples) == 0:
            raise ConfigError(
                "no training samples: the training split has no tracklet with >= 2 frames"
            )
        if self.cfg.train.validate_start and not self.resume:
            self._validate_start()
        try:
            for epoch in range(self.start_epoch, self.cfg.train.epochs):
                row, train_time = self._train_epoch(epoch, steps_log)
                due = self.validator.due(epoch)
                row.update(self.validator.numbers() if due else {"val_time_s": 0.0})
                row["train_time_s"] = train_time
                row["precision"] = self.precision.name
                self._finish_epoch(row)
        finally:
            if steps_log is not None:
                steps_log.close()
            if self._tb is not None:
                self._tb.close()
        return self.history

    def _train_epoch(self, epoch: int, steps_log: TextIO | None) -> tuple[dict[str, Any], float]:
        """The optimiser steps of ``epoch`` (0-based; from the resumed step) -> the start of
        its metrics row (epoch, lr, training numbers) and its training seconds."""
        tc = self.cfg.train
        batches = D.epoch_batches(
            len(self.train_samples),
            tc.batch_size,
            tc.seed,
            epoch,
            self.dist.rank,
            self.dist.world_size,
        )
        if tc.max_steps_per_epoch is not None:
            batches = batches[: tc.max_steps_per_epoch]
        first = self.start_step if epoch == self.start_epoch else 0
        sums = EpochSums.resumed(self.running)
        self.running = None
        lr = self.optimizer.param_groups[0]["lr"]
        progress = EpochProgress(
            epoch,
            tc.epochs,
            len(batches),
            first,
            self.dist.world_size,
            tc.log_every_s,
            sums.started,
        )
        plan = [[(epoch, int(i)) for i in b] for b in batches[first:]]
        for step, batch in enumerate(self._loader(self.train_samples, plan), start=first):
            loss = self._train_batch(batch, sums)
            self.global_step += 1
            self._record_step(epoch, step, loss, steps_log)
            now = time.monotonic()
            if self.dist.is_main and progress.due(step, now):
                self.log(progress.line(step, loss, sums.mean_loss(), lr, sums.samples, now))
                if steps_log is not None:
                    steps_log.flush()
            self._checkpoint_mid_epoch(epoch, step, len(batches), sums, steps_log)
            if self.on_step is not None:
                self.on_step(self.global_step, loss)
        self.scheduler.step()
        D.broadcast_buffers(self.model, self.dist)  # rank 0's BN statistics everywhere
        train, train_time = sums.train_metrics(self.dist, self._reduce_device)
        return {"epoch": epoch + 1, "lr": lr, **train}, train_time

    def _train_batch(self, batch: dict[str, Any], sums: EpochSums) -> float:
        """One step on ``batch`` unless it is skipped -> its loss (NaN when skipped)."""
        sums.skipped += batch["skipped"]
        if self._skip_batch(batch):
            return float("nan")
        parts = self.train_step(batch)
        sums.add(parts, batch["size"])
        return parts["loss"]

    def _record_step(self, epoch: int, step: int, loss: float, steps_log: TextIO | None) -> None:
        if steps_log is not None:
            steps_log.write(f"{self.global_step},{epoch},{step},{loss!r}\n")
        self.step_losses.append((self.global_step, loss))
        tb = self._tensorboard()
        if tb is not None and math.isfinite(loss):
            tb.add_scalar("train/loss_step", loss, self.global_step)

    def _checkpoint_mid_epoch(
        self, epoch: int, step: int, steps: int, sums: EpochSums, steps_log: TextIO | None
    ) -> None:
        """``last.pt`` after every ``train.checkpoint_every_steps`` global steps (not at an
        epoch's last step), with the epoch's sums so far."""
        every = self.cfg.train.checkpoint_every_steps
        if not (every and self.global_step % every == 0 and step + 1 < steps):
            return
        running = sums.running(self.dist, self._reduce_device)
        if steps_log is not None:
            steps_log.flush()
        self._save("last.pt", epoch, step + 1, {"running": running})
        if self.dist.enabled:  # ranks continue with zeroed local sums
            sums.continue_from(running, self.dist.is_main)

    def _validate_start(self) -> None:
        """Epoch 0: the starting weights validated, kept as ``best.pt`` until an epoch beats
        them (``train.validate_start``: fine-tuning that only loses ships nothing new)."""
        row = {"epoch": 0, **self.validator.numbers()}
        row["precision"] = self.precision.name
        self._finish_epoch(row)

    def _finish_epoch(self, row: dict[str, Any]) -> None:
        """History, ``metrics.csv``, TensorBoard and log line, ``last.pt`` and ``best.pt``."""
        self.history.append(row)
        improved = self._is_better(row)
        if self.dist.is_main:
            write_metrics(self.out_dir / "metrics.csv", self.history)
            tb = self._tensorboard()
            if tb is not None:
                write_epoch_scalars(tb, row)
            self.log(epoch_summary(row))
        self._save("last.pt", row["epoch"], 0)
        if improved:
            self._save("best.pt", row["epoch"], 0)
            self.log(f"new best {self.best_key} {self.best:.4f} -> {self.out_dir / 'best.pt'}")
        D.barrier(self.dist)

    def _is_better(self, row: dict[str, Any]) -> bool:
        """Whether ``row``'s epoch is the best so far (updates ``best`` / ``best_key``)."""
        better, self.best, self.best_key = compare_with_best(row, self.best, self.best_key)
        return better


def train(cfg: ExperimentConfig, device: str = "cpu", resume: bool = False, **kwargs) -> list[dict]:
    """Build a :class:`Trainer` and run it; tears down the process group afterwards."""
    trainer = Trainer(cfg, device=device, resume=resume, **kwargs)
    try:
        return trainer.fit()
    finally:
        D.cleanup()
