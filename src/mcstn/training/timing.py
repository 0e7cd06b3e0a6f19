"""A measured training-step time for time estimates (``mcstn reproduce --dry-run``) and the
benchmarks (``make bench``: float32 against bfloat16 training steps).

One step = forward + loss + backward + Adam update of a batch of ``train.batch_size`` random
samples (points uniform in the input cube, a car-sized target near the centre) on the chosen
device, with the config's network and training precision (``train.precision``, ``train.amp``;
:mod:`.precision`). Data loading is not part of it.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch

from mcstn.config import ExperimentConfig
from mcstn.training.precision import training_precision


def _random_batch(cfg: ExperimentConfig, device: torch.device, generator: torch.Generator):
    m, b = cfg.model, cfg.train.batch_size
    cube = torch.tensor(m.cube)

    def points(n: int) -> torch.Tensor:
        return ((torch.rand(b, n, 3, generator=generator) * 2 - 1) * cube).to(device)

    gt = (torch.rand(b, 4, generator=generator) - 0.5) * torch.tensor([1.0, 1.0, 0.4, 0.1])
    size = torch.tensor([1.6, 3.9, 1.5]).expand(b, 3)
    return points(m.template_points), points(m.search_points), gt.to(device), size.to(device)


def training_stepper(cfg: ExperimentConfig, device: str = "cpu") -> Callable[[], float]:
    """A fresh network and its Adam -> a function that makes one training step on a
    new random batch and returns its seconds (synced on CUDA; the batch is drawn untimed)."""
    from mcstn.model import MCSTN, MCSTNLoss, encode_targets

    dev = torch.device(device)
    gen = torch.Generator().manual_seed(0)
    model = MCSTN(cfg.model).to(dev).train()
    criterion = MCSTNLoss(cfg.model)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.train.lr)
    precision = training_precision(cfg.train, dev)
    scaler = precision.grad_scaler()

    def step() -> float:
        template, search, gt, size = _random_batch(cfg, dev, gen)
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        start = time.perf_counter()
        targets = encode_targets(gt, size, cfg.model)
        optimizer.zero_grad(set_to_none=True)
        with precision.autocast():
            preds = model(template, search)
        loss, _ = criterion([{k: v.float() for k, v in p.items()} for p in preds], targets)
        scaler.scale(loss).backward()
        scaler.step(optimizer)
        scaler.update()
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        return time.perf_counter() - start

    return step


def measure_step_seconds(
    cfg: ExperimentConfig, device: str = "cpu", steps: int = 2, warmup: int = 1
) -> float:
    """Median seconds of ``steps`` training steps after ``warmup`` unmeasured ones."""
    step = training_stepper(cfg, device)
    for _ in range(warmup):
        step()
    return float(statistics.median(step() for _ in range(max(1, steps))))


def interleaved_step_seconds(
    configs: dict[str, ExperimentConfig],
    device: str = "cpu",
    steps: int = 6,
    warmup: int = 1,
) -> dict[str, list[float]]:
    """Seconds of ``steps`` training steps of each config (name -> config, e.g. float32 and
    bfloat16), taken in turns (one step of each, then the next round), so a slow moment of a
    shared machine hits all of them alike; ``warmup`` unmeasured steps each first."""
    steppers = {name: training_stepper(cfg, device) for name, cfg in configs.items()}
    for step in steppers.values():
        for _ in range(warmup):
            step()
    times: dict[str, list[float]] = {name: [] for name in steppers}
    for _ in range(max(1, steps)):
        for name, step in steppers.items():
            times[name].append(step())
    return times


__all__ = ["interleaved_step_seconds", "measure_step_seconds", "training_stepper"]
