"""Run by ``torchrun --nproc_per_node 2`` from test_ddp.py (not a test module itself).

1. Gradient of one DDP step: each rank takes its shard (``epoch_batches``) of a fixed batch;
   the all-reduced gradient is saved per rank.
2. A short ``Trainer`` run through the real DDP path; final weights saved per rank.

Usage: ddp_worker.py OUT_DIR WORLD_ROOT CONFIG_YAML [--set ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch


def fixed_batch(n: int = 8):
    g = torch.Generator().manual_seed(123)
    template = torch.randn(n, 32, 3, generator=g) * torch.tensor([1.5, 0.8, 0.5])
    search = torch.randn(n, 64, 3, generator=g) * torch.tensor([2.0, 1.5, 0.6])
    gt = torch.randn(n, 4, generator=g) * torch.tensor([0.8, 0.8, 0.2, 0.05])
    size = torch.tensor([[1.7, 4.0, 1.5]]).repeat(n, 1)
    return template, search, gt, size


def main() -> None:
    out, config = Path(sys.argv[1]), sys.argv[3]  # argv[2]: world root (in the config)
    overrides = [a for a in sys.argv[4:] if a != "--set"]
    torch.set_num_threads(1)
    from mcstn.config import ModelConfig, load_experiment
    from mcstn.model import MCSTN, MCSTNLoss, encode_targets
    from mcstn.training import distributed as D
    from mcstn.training.trainer import Trainer

    info, device = D.init_distributed("cpu")
    assert info.world_size == 2 and info.backend == "gloo"
    # -- 1: one DDP gradient
    cfg = ModelConfig(point_channels=(16, 32), num_heads=4, search_points=64, template_points=32)
    torch.manual_seed(0)
    model = MCSTN(cfg)
    ddp = torch.nn.parallel.DistributedDataParallel(model)
    (mine,) = D.epoch_batches(8, 4, seed=0, epoch=0, rank=info.rank, world_size=2)
    mine = torch.as_tensor(mine)
    template, search, gt, size = fixed_batch()
    preds = ddp(template[mine], search[mine])
    loss, _ = MCSTNLoss(cfg)(preds, encode_targets(gt[mine], size[mine], cfg))
    loss.backward()
    grads = {n: p.grad.detach().clone() for n, p in model.named_parameters() if p.grad is not None}
    torch.save({"indices": mine, "grads": grads}, out / f"grads_rank{info.rank}.pt")
    # -- 2: the Trainer's DDP path
    exp = load_experiment(config, overrides)
    trainer = Trainer(exp, device="cpu")
    trainer.fit()
    state = {k: v.detach().clone() for k, v in trainer.model.state_dict().items()}
    torch.save(
        {"state": state, "steps": trainer.step_losses, "history": trainer.history},
        out / f"final_rank{info.rank}.pt",
    )
    D.cleanup()


if __name__ == "__main__":
    main()
