"""The training loop of design §4: Adam, StepLR, optional gradient clipping and AMP (CUDA only),
per-epoch validation (loss on val samples + tracking Success/Precision), ``last.pt`` /
``best.pt`` checkpoints, exact resume (also mid-epoch), DDP through ``torchrun``.

Outputs in ``train.out_dir``: ``config.yaml``, ``metrics.csv`` (one row per epoch),
``steps.csv`` (global step, epoch, loss), ``last.pt``, ``best.pt``, ``cache/`` (crop cache unless
``data.cache_dir`` is set), ``tb/`` (TensorBoard, optional).

Reproducibility: the model is initialised from ``train.seed``; every sample is a function of
(seed, epoch, sample index) and the sample order of an epoch a function of (seed, epoch), so a
resumed run (from an epoch boundary or a mid-epoch checkpoint) repeats the uninterrupted run's
losses exactly on the same machine and thread count.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader

from mcstn.config.base import save_config, to_dict
from mcstn.config.schema import ExperimentConfig
from mcstn.errors import CheckpointError, ConfigError
from mcstn.evaluation.runner import evaluate_tracking
from mcstn.model.checkpoints import load_checkpoint, load_model_weights
from mcstn.samples.pairs import (
    CropCache,
    SampleDataset,
    SampleSettings,
    build_cache_for,
    collate_samples,
)
from mcstn.training import distributed as D
from mcstn.training.resume import capture_rng_states, restore_rng_states, save_checkpoint

VAL_STREAM = 1  # random stream of validation samples (train samples use 0)


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _fmt_time(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(max(seconds, 0))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}"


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
        self.log = log or _log
        if not self.dist.is_main:
            self.log = lambda msg: None
        tc = cfg.train
        if tc.threads:
            torch.set_num_threads(int(tc.threads))
        self.out_dir = Path(tc.out_dir)
        self.settings = SampleSettings.from_config(cfg)
        self.amp = bool(tc.amp and self.device.type == "cuda")

        from mcstn.model import MCSTN, MCSTNLoss, encode_targets

        self._encode_targets = encode_targets
        torch.manual_seed(tc.seed)
        model = MCSTN(cfg.model)
        if tc.init_weights:
            self._load_init_weights(model, tc.init_weights)
        model = model.to(self.device)
        if self.dist.enabled and self.device.type == "cuda" and tc.sync_bn:
            model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
        self.model = model
        self.criterion = MCSTNLoss(cfg.model)
        self.optimizer = torch.optim.Adam(
            model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay
        )
        self.scheduler = torch.optim.lr_scheduler.StepLR(
            self.optimizer, step_size=tc.lr_step_epochs, gamma=tc.lr_decay
        )
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.amp)
        if self.dist.enabled:
            ids = [self.device.index] if self.device.type == "cuda" else None
            self.ddp = torch.nn.parallel.DistributedDataParallel(model, device_ids=ids)
        else:
            self.ddp = model

        self.train_data = train_data if train_data is not None else open_split(cfg, "train")
        if val_data is None:
            val_data = open_split(cfg, "val")
        self.val_data = val_data or None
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
    def _load_init_weights(self, model, source: str) -> None:
        """Fine-tuning: start from the weights of ``source`` (a resumed run then restores
        its own checkpoint over them)."""
        from mcstn.model.checkpoints import load_checkpoint, load_model_weights, resolve_source

        path = resolve_source(source)
        load_model_weights(model, load_checkpoint(path), self.cfg)
        self.log(f"initial weights from {path}")

    def _prepare_data(self) -> None:
        cfg = self.cfg
        cache_dir = Path(cfg.data.cache_dir) if cfg.data.cache_dir else self.out_dir / "cache"
        namespace = f"{cfg.data.dataset}|{cfg.data.root}|{cfg.data.legacy_calibration}"
        cache = CropCache(cache_dir, self.settings, namespace)
        shard = (self.dist.rank, self.dist.world_size)
        sources = [(self.train_data, "train")]
        if self.val_data is not None:
            sources.append((self.val_data, "val"))
        for data, name in sources:
            start = time.monotonic()
            n = build_cache_for(data, data.tracklets, cache, shard, self.log)
            if n:
                self.log(f"crop cache ({name}): {n} tracklets in {time.monotonic() - start:.1f} s")
        D.barrier(self.dist)
        if self.dist.enabled:  # nodes without a shared cache folder build what they lack
            for data, _ in sources:
                build_cache_for(data, data.tracklets, cache, (0, 1), self.log)
        seed = cfg.train.seed
        self.train_samples = SampleDataset(
            self.train_data, self.train_data.tracklets, self.settings, seed, 0, cache
        )
        self.val_samples = None
        self.val_indices = np.zeros(0, dtype=np.int64)
        if self.val_data is not None:
            self.val_samples = SampleDataset(
                self.val_data, self.val_data.tracklets, self.settings, seed, VAL_STREAM, cache
            )
            n = len(self.val_samples)
            limit = cfg.train.val_samples
            idx = np.arange(n, dtype=np.int64)
            if limit is not None and n > limit:  # a fixed, evenly spread subset
                idx = np.unique(np.linspace(0, n - 1, int(limit)).round().astype(np.int64))
            self.val_indices = idx
        self.log(
            f"samples: {len(self.train_samples)} train "
            f"({len(self.train_data.tracklets)} tracklets), {len(self.val_indices)} val"
        )

    def _restore(self) -> None:
        path = self.out_dir / "last.pt"
        if not path.is_file():
            raise CheckpointError(f"nothing to resume: {path} does not exist")
        ckpt = load_checkpoint(path, map_location="cpu")  # RNG states must stay on the CPU
        load_model_weights(self.model, ckpt, self.cfg)
        if ckpt.get("optimizer"):
            self.optimizer.load_state_dict(ckpt["optimizer"])
        if ckpt.get("scheduler"):
            self.scheduler.load_state_dict(ckpt["scheduler"])
        if ckpt.get("scaler") and self.amp:
            self.scaler.load_state_dict(ckpt["scaler"])
        restore_rng_states(ckpt.get("rng", {}))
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
        old = ckpt.get("config", {}) or {}
        now = to_dict(self.cfg)
        for section, key in (("train", "seed"), ("train", "batch_size"), ("samples", None)):
            a = (old.get(section) or {}) if key is None else (old.get(section) or {}).get(key)
            b = now[section] if key is None else now[section][key]
            if a != b:
                self.log(
                    f"warning: {section}{'.' + key if key else ''} differs from the "
                    "checkpoint's; the resumed run will not repeat the original exactly"
                )
        self.log(
            f"resumed from {path}: epoch {self.start_epoch + 1}, "
            f"step {self.start_step} (global {self.global_step})"
        )

    # ------------------------------------------------------------------ steps
    def _forward_loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        dev = self.device
        template = batch["template"].to(dev, non_blocking=True)
        search = batch["search"].to(dev, non_blocking=True)
        targets = self._encode_targets(
            batch["gt"].to(dev), batch["box_size"].to(dev), self.cfg.model
        )
        with torch.autocast(device_type="cuda", dtype=torch.float16, enabled=self.amp):
            preds = self.ddp(template, search)
        preds = [{k: v.float() for k, v in p.items()} for p in preds]
        return self.criterion(preds, targets)

    def _skip_batch(self, batch: dict[str, Any]) -> bool:
        """Whether to skip this step (empty batch here, or anywhere under DDP)."""
        empty = float(batch["size"] == 0)
        if self.dist.enabled:
            empty = D.all_reduce_sum([empty], self.dist, self._reduce_device)[0]
        return empty > 0

    @property
    def _reduce_device(self) -> torch.device:
        return self.device if self.dist.backend == "nccl" else torch.device("cpu")

    def train_step(self, batch: dict[str, Any]) -> dict[str, float]:
        """One optimiser step on ``batch`` -> logging floats (loss parts)."""
        self.ddp.train()
        self.optimizer.zero_grad(set_to_none=True)
        loss, parts = self._forward_loss(batch)
        self.scaler.scale(loss).backward()
        if self.cfg.train.grad_clip:
            self.scaler.unscale_(self.optimizer)
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.train.grad_clip)
        self.scaler.step(self.optimizer)
        self.scaler.update()
        return parts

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

    # ------------------------------------------------------------------ validation
    @torch.no_grad()
    def validation_loss(self) -> dict[str, float]:
        """Mean loss parts over the fixed val-sample subset (eval mode: last stage only)."""
        if self.val_samples is None or len(self.val_indices) == 0:
            return {}
        self.model.eval()
        mine = self.val_indices[
            D.shard_indices(len(self.val_indices), self.dist.rank, self.dist.world_size)
        ]
        bs = self.cfg.train.batch_size
        batches = [[(0, int(i)) for i in mine[s : s + bs]] for s in range(0, len(mine), bs)]
        sums: dict[str, float] = {}
        count = 0
        for batch in self._loader(self.val_samples, batches):
            if batch["size"] == 0:
                continue
            dev = self.device
            targets = self._encode_targets(
                batch["gt"].to(dev), batch["box_size"].to(dev), self.cfg.model
            )
            with torch.autocast(device_type="cuda", dtype=torch.float16, enabled=self.amp):
                preds = self.model(batch["template"].to(dev), batch["search"].to(dev))
            preds = [{k: v.float() for k, v in p.items()} for p in preds]
            _, parts = self.criterion(preds, targets)
            n = batch["size"]
            for k in ("loss", "focal", "offset", "z"):
                sums[k] = sums.get(k, 0.0) + parts[k] * n
            count += n
        keys = ("loss", "focal", "offset", "z")
        totals = D.all_reduce_sum(
            [sums.get(k, 0.0) for k in keys] + [count], self.dist, self._reduce_device
        )
        count = totals[-1]
        if count == 0:
            return {}
        return {f"val_{k}": v / count for k, v in zip(keys, totals[:-1])}

    def validation_tracking(self) -> dict[str, float]:
        """Success / Precision (Mean row) on ``train.val_tracklets`` val tracklets (rank 0)."""
        if self.val_data is None or not self.dist.is_main:
            return {}
        self.model.eval()
        result = evaluate_tracking(
            self.model,
            self.val_data,
            self.cfg,
            self.device,
            max_tracklets=self.cfg.train.val_tracklets,
            progress=False,
        )
        summary = result.summary()
        rows = summary.get("categories", summary)  # {"categories": {..., "Mean": {...}}}
        mean = rows["Mean"]
        return {"val_success": float(mean["success"]), "val_precision": float(mean["precision"])}

    # ------------------------------------------------------------------ logging
    def _write_metrics(self) -> None:
        keys: list[str] = []
        for row in self.history:
            keys.extend(k for k in row if k not in keys)
        path = self.out_dir / "metrics.csv"
        tmp = path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=keys)
            writer.writeheader()
            for row in self.history:
                writer.writerow(row)
        tmp.replace(path)

    def _open_steps_log(self):
        path = self.out_dir / "steps.csv"
        rows: list[str] = []
        if self.resume and path.is_file():  # drop steps done after the checkpoint
            for line in path.read_text().splitlines()[1:]:
                try:
                    if int(line.split(",")[0]) <= self.global_step:
                        rows.append(line)
                except ValueError:
                    continue
        fh = path.open("w")
        fh.write("global_step,epoch,step,loss\n")
        fh.writelines(r + "\n" for r in rows)
        fh.flush()
        return fh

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
        cfg, tc = self.cfg, self.cfg.train
        if self.dist.is_main:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            save_config(cfg, self.out_dir / "config.yaml")
        D.barrier(self.dist)
        if self.resume:
            self._restore()
        self._prepare_data()
        steps_fh = self._open_steps_log() if self.dist.is_main else None
        n_train = len(self.train_samples)
        if n_train == 0:
            raise ConfigError(
                "no training samples: the training split has no tracklet with >= 2 frames"
            )
        world = self.dist.world_size
        part_keys = ("loss", "focal", "offset", "z")
        try:
            for epoch in range(self.start_epoch, tc.epochs):
                batches = D.epoch_batches(
                    n_train, tc.batch_size, tc.seed, epoch, self.dist.rank, world
                )
                if tc.max_steps_per_epoch is not None:
                    batches = batches[: tc.max_steps_per_epoch]
                first = self.start_step if epoch == self.start_epoch else 0
                run = self.running or {}
                self.running = None
                sums = dict(run.get("sums", {}))
                count = float(run.get("count", 0.0))
                skipped = float(run.get("skipped", 0.0))
                elapsed_before = float(run.get("time", 0.0))
                lr = self.optimizer.param_groups[0]["lr"]
                epoch_start = time.monotonic()
                last_print = epoch_start
                done_samples = 0
                plan = [[(epoch, int(i)) for i in b] for b in batches[first:]]
                for step, batch in enumerate(self._loader(self.train_samples, plan), start=first):
                    skipped += batch["skipped"]
                    if not self._skip_batch(batch):
                        parts = self.train_step(batch)
                        n = batch["size"]
                        for k in part_keys:
                            sums[k] = sums.get(k, 0.0) + parts[k] * n
                        count += n
                        done_samples += n
                        loss = parts["loss"]
                    else:
                        loss = float("nan")
                    self.global_step += 1
                    if steps_fh is not None:
                        steps_fh.write(f"{self.global_step},{epoch},{step},{loss!r}\n")
                    self.step_losses.append((self.global_step, loss))
                    tb = self._tensorboard()
                    if tb is not None and math.isfinite(loss):
                        tb.add_scalar("train/loss_step", loss, self.global_step)
                    now = time.monotonic()
                    if self.dist.is_main and (
                        now - last_print >= tc.log_every_s or step + 1 == len(batches)
                    ):
                        last_print = now
                        rate = done_samples * world / max(now - epoch_start, 1e-9)
                        left = len(batches) - step - 1
                        per_step = (now - epoch_start) / max(step + 1 - first, 1)
                        eta_epoch = left * per_step
                        eta_all = eta_epoch + (tc.epochs - epoch - 1) * len(batches) * per_step
                        mean = sums.get("loss", 0.0) / max(count, 1)
                        self.log(
                            f"epoch {epoch + 1}/{tc.epochs} step {step + 1}/{len(batches)} "
                            f"loss {loss:.4f} (mean {mean:.4f}) lr {lr:.2e} "
                            f"{rate:.1f} samples/s ETA epoch {_fmt_time(eta_epoch)} "
                            f"total {_fmt_time(eta_all)}"
                        )
                        if steps_fh is not None:
                            steps_fh.flush()
                    every = tc.checkpoint_every_steps
                    if every and self.global_step % every == 0 and step + 1 < len(batches):
                        keys = list(part_keys)  # same order on every rank
                        red = D.all_reduce_sum(
                            [sums.get(k, 0.0) for k in keys] + [count, skipped],
                            self.dist,
                            self._reduce_device,
                        )
                        running = {
                            "sums": dict(zip(keys, red[:-2])),
                            "count": red[-2],
                            "skipped": red[-1],
                            "time": elapsed_before + time.monotonic() - epoch_start,
                        }
                        if steps_fh is not None:
                            steps_fh.flush()
                        self._save("last.pt", epoch, step + 1, {"running": running})
                        if self.dist.enabled:  # ranks continue with zeroed local sums
                            if self.dist.is_main:
                                sums = dict(running["sums"])
                                count, skipped = running["count"], running["skipped"]
                            else:
                                sums, count, skipped = {k: 0.0 for k in keys}, 0.0, 0.0
                    if self.on_step is not None:
                        self.on_step(self.global_step, loss)
                self.scheduler.step()
                D.broadcast_buffers(self.model, self.dist)  # rank 0's BN statistics everywhere
                keys = list(part_keys)
                red = D.all_reduce_sum(
                    [sums.get(k, 0.0) for k in keys] + [count, skipped],
                    self.dist,
                    self._reduce_device,
                )
                train_time = elapsed_before + time.monotonic() - epoch_start
                row: dict[str, Any] = {"epoch": epoch + 1, "lr": lr}
                total = max(red[-2], 1.0)
                for k, v in zip(keys, red[:-2]):
                    row[f"train_{k}"] = v / total
                row["train_samples"] = int(red[-2])
                row["skipped"] = int(red[-1])
                row["samples_per_s"] = red[-2] / max(train_time, 1e-9)
                val_start = time.monotonic()
                if (epoch + 1) % max(tc.val_every, 1) == 0 or epoch + 1 == tc.epochs:
                    row.update(self.validation_loss())
                    row.update(self.validation_tracking())
                row["train_time_s"] = train_time
                row["val_time_s"] = time.monotonic() - val_start
                self.history.append(row)
                improved = self._is_better(row)
                if self.dist.is_main:
                    self._write_metrics()
                    tb = self._tensorboard()
                    if tb is not None:
                        for k, v in row.items():
                            if k != "epoch" and isinstance(v, int | float):
                                tb.add_scalar(f"epoch/{k}", v, epoch + 1)
                        tb.flush()
                    self.log(
                        f"epoch {epoch + 1} done: "
                        + ", ".join(
                            f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                            for k, v in row.items()
                            if k != "epoch"
                        )
                    )
                self._save("last.pt", epoch + 1, 0)
                if improved:
                    self._save("best.pt", epoch + 1, 0)
                    self.log(
                        f"new best {self.best_key} {self.best:.4f} -> {self.out_dir / 'best.pt'}"
                    )
                D.barrier(self.dist)
        finally:
            if steps_fh is not None:
                steps_fh.close()
            if self._tb is not None:
                self._tb.close()
        return self.history

    def _is_better(self, row: dict[str, Any]) -> bool:
        """Best = highest val Success; without tracking validation, lowest val loss."""
        if "val_success" in row:
            if self.best_key != "val_success":
                self.best_key, self.best = "val_success", None
            value, higher = row["val_success"], True
        elif "val_loss" in row and not (self.best_key == "val_success" and self.best is not None):
            self.best_key = "val_loss"
            value, higher = row["val_loss"], False
        else:
            return False
        better = self.best is None or (value > self.best if higher else value < self.best)
        if better:
            self.best = float(value)
        return better


def train(cfg: ExperimentConfig, device: str = "cpu", resume: bool = False, **kwargs) -> list[dict]:
    """Build a :class:`Trainer` and run it; tears down the process group afterwards."""
    trainer = Trainer(cfg, device=device, resume=resume, **kwargs)
    try:
        return trainer.fit()
    finally:
        D.cleanup()
