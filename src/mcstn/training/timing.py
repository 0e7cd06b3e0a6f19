"""A measured training-step time for time estimates (``mcstn reproduce --dry-run``).

One step = forward + loss + backward + Adam update of a batch of ``train.batch_size`` random
samples (points uniform in the input cube, a car-sized target near the centre) on the chosen
device, with the config's network and AMP setting. Data loading is not part of it.
"""

from __future__ import annotations

import statistics
import time

import torch

from mcstn.config import ExperimentConfig


def _random_batch(cfg: ExperimentConfig, device: torch.device, generator: torch.Generator):
    m, b = cfg.model, cfg.train.batch_size
    cube = torch.tensor(m.cube)

    def points(n: int) -> torch.Tensor:
        return ((torch.rand(b, n, 3, generator=generator) * 2 - 1) * cube).to(device)

    gt = (torch.rand(b, 4, generator=generator) - 0.5) * torch.tensor([1.0, 1.0, 0.4, 0.1])
    size = torch.tensor([1.6, 3.9, 1.5]).expand(b, 3)
    return points(m.template_points), points(m.search_points), gt.to(device), size.to(device)


def measure_step_seconds(
    cfg: ExperimentConfig, device: str = "cpu", steps: int = 2, warmup: int = 1
) -> float:
    """Median seconds of ``steps`` training steps after ``warmup`` unmeasured ones."""
    from mcstn.model import MCSTN, MCSTNLoss, encode_targets

    dev = torch.device(device)
    gen = torch.Generator().manual_seed(0)
    model = MCSTN(cfg.model).to(dev).train()
    criterion = MCSTNLoss(cfg.model)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.train.lr)
    amp = bool(cfg.train.amp and dev.type == "cuda")
    scaler = torch.amp.GradScaler("cuda", enabled=amp)
    times = []
    for k in range(warmup + max(1, steps)):
        template, search, gt, size = _random_batch(cfg, dev, gen)
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        start = time.perf_counter()
        targets = encode_targets(gt, size, cfg.model)
        optimizer.zero_grad(set_to_none=True)
        with torch.autocast(device_type="cuda", dtype=torch.float16, enabled=amp):
            preds = model(template, search)
        loss, _ = criterion([{k2: v.float() for k2, v in p.items()} for p in preds], targets)
        scaler.scale(loss).backward()
        scaler.step(optimizer)
        scaler.update()
        if dev.type == "cuda":
            torch.cuda.synchronize(dev)
        if k >= warmup:
            times.append(time.perf_counter() - start)
    return float(statistics.median(times))


__all__ = ["measure_step_seconds"]
