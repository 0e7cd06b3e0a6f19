"""Multi-process training helpers (``torchrun``): process-group set-up from the environment,
deterministic per-epoch sharding of sample indices, and small collective wrappers.

Run ``torchrun --nproc_per_node N -m mcstn.cli.main train ...`` (or ``--nnodes``/``--node_rank``
for several nodes; then ``train.out_dir`` must be on a file system every node sees). Only rank 0
writes checkpoints and logs. Backend: nccl on CUDA, gloo otherwise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist


@dataclass(frozen=True)
class DistInfo:
    """Where this process stands: ``rank`` of ``world_size``, ``local_rank`` on its node."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    backend: str | None = None

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def env_info() -> DistInfo:
    """Rank / world size / local rank from RANK, WORLD_SIZE, LOCAL_RANK (defaults: 0, 1, 0)."""
    return DistInfo(
        rank=int(os.environ.get("RANK", 0)),
        world_size=int(os.environ.get("WORLD_SIZE", 1)),
        local_rank=int(os.environ.get("LOCAL_RANK", 0)),
    )


def init_distributed(device: str = "cpu") -> tuple[DistInfo, torch.device]:
    """Join the process group described by the environment (no-op for a single process).

    Returns the info and this process's device: ``cuda:LOCAL_RANK`` when ``device`` is CUDA and
    several processes run, else ``device`` itself.
    """
    info = env_info()
    dev = torch.device(device)
    if not info.enabled:
        return info, dev
    cuda = dev.type == "cuda"
    backend = "nccl" if cuda else "gloo"
    if cuda:
        dev = torch.device("cuda", info.local_rank)
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        dist.init_process_group(backend=backend, rank=info.rank, world_size=info.world_size)
    return DistInfo(info.rank, info.world_size, info.local_rank, backend), dev


def cleanup() -> None:
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def barrier(info: DistInfo) -> None:
    if info.enabled and dist.is_initialized():
        dist.barrier()


def reduce_device(info: DistInfo, device: torch.device) -> torch.device:
    """Where reductions run: ``device`` under NCCL (it reduces GPU tensors only), else the
    CPU (gloo)."""
    return device if info.backend == "nccl" else torch.device("cpu")


def all_reduce_sum(values: list[float], info: DistInfo, device: torch.device) -> list[float]:
    """Element-wise sum of ``values`` over all processes (float64)."""
    if not info.enabled:
        return list(values)
    t = torch.tensor(values, dtype=torch.float64, device=device)
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return t.cpu().tolist()


def broadcast_buffers(module: torch.nn.Module, info: DistInfo) -> None:
    """Copy rank 0's buffers (BatchNorm running statistics) to every process. DDP does this
    at the start of each forward, so after the last training step ranks differ until now."""
    if not info.enabled:
        return
    for buf in module.buffers():
        dist.broadcast(buf, src=0)


def broadcast_object(obj, info: DistInfo):
    """``obj`` of rank 0 on every process."""
    if not info.enabled:
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def epoch_order(n: int, seed: int, epoch: int, shuffle: bool = True) -> np.ndarray:
    """Sample order of one epoch: a permutation of range(n), a function of (seed, epoch) only."""
    if not shuffle:
        return np.arange(n, dtype=np.int64)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED, int(epoch)]))
    return rng.permutation(n).astype(np.int64)


def epoch_batches(
    n: int,
    batch_size: int,
    seed: int,
    epoch: int,
    rank: int = 0,
    world_size: int = 1,
    shuffle: bool = True,
    drop_last: bool = False,
) -> list[np.ndarray]:
    """This rank's batches of one epoch (``DistributedSampler`` + ``BatchSampler`` semantics).

    The epoch order is padded (wrapping around) to a multiple of ``world_size`` (or cut with
    ``drop_last``); rank r takes positions r, r + W, ... and cuts them into batches of
    ``batch_size`` (the last one may be smaller). Every rank gets the same number of batches.
    """
    order = epoch_order(n, seed, epoch, shuffle)
    if n == 0:
        return []
    if drop_last:
        order = order[: (n // world_size) * world_size]
    else:
        total = -(-n // world_size) * world_size
        if total > n:
            order = np.concatenate([order, np.resize(order, total - n)])
    mine = order[rank::world_size]
    return [mine[s : s + batch_size] for s in range(0, len(mine), batch_size)]


def shard_indices(n: int, rank: int, world_size: int) -> np.ndarray:
    """Indices rank ``rank`` handles in an unshuffled pass (round-robin, not padded)."""
    return np.arange(rank, n, world_size, dtype=np.int64)
