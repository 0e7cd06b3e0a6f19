"""DistributedDataParallel on 2 CPU processes (gloo), launched with torchrun."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from mcstn.config import ModelConfig
from mcstn.model import MCSTN, MCSTNLoss, encode_targets
from mcstn.model.checkpoints import load_checkpoint
from mcstn.training.distributed import epoch_batches, epoch_order

HERE = Path(__file__).resolve().parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_epoch_batches_shard_like_distributed_sampler():
    n, bs = 23, 4
    one = epoch_batches(n, bs, seed=5, epoch=2)
    assert np.array_equal(np.concatenate(one), epoch_order(n, 5, 2))
    assert [len(b) for b in one] == [4, 4, 4, 4, 4, 3]
    ranks = [epoch_batches(n, bs, seed=5, epoch=2, rank=r, world_size=3) for r in range(3)]
    assert len({len(r) for r in ranks}) == 1  # same number of steps on every rank
    seen = np.concatenate([np.concatenate(r) for r in ranks])
    assert len(seen) == 24 and set(seen.tolist()) == set(range(n))  # padded by one, all covered
    assert not np.array_equal(epoch_order(n, 5, 2), epoch_order(n, 5, 3))
    assert np.array_equal(epoch_order(n, 5, 2), epoch_order(n, 5, 2))


@pytest.fixture(scope="module")
def ddp_run(kitti_world, make_overrides, tmp_path_factory):
    out = tmp_path_factory.mktemp("ddp")
    overrides = make_overrides(out / "run", "train.epochs=1", "train.max_steps_per_epoch=2")
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--master_addr",
        "127.0.0.1",
        "--master_port",
        str(free_port()),
        str(HERE / "ddp_worker.py"),
        str(out),
        str(kitti_world),
        str(HERE.parents[1] / "configs" / "synthetic_car_base.yaml"),
    ]
    for o in overrides:
        cmd += ["--set", o]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out, proc


def test_ddp_gradient_equals_single_process(ddp_run):
    out, _ = ddp_run
    ranks = [torch.load(out / f"grads_rank{r}.pt", weights_only=True) for r in range(2)]
    # both ranks hold the same (all-reduced) gradient
    for name, g in ranks[0]["grads"].items():
        assert torch.equal(g, ranks[1]["grads"][name]), name
    # single process: the mean of the gradients of the two shards of the same batch
    sys.path.insert(0, str(HERE))
    try:
        from ddp_worker import fixed_batch
    finally:
        sys.path.pop(0)
    template, search, gt, size = fixed_batch()
    cfg = ModelConfig(point_channels=(16, 32), num_heads=4, search_points=64, template_points=32)
    expected: dict[str, torch.Tensor] = {}
    for r in range(2):
        torch.manual_seed(0)
        model = MCSTN(cfg)
        idx = ranks[r]["indices"]
        preds = model(template[idx], search[idx])
        loss, _ = MCSTNLoss(cfg)(preds, encode_targets(gt[idx], size[idx], cfg))
        loss.backward()
        for n, p in model.named_parameters():
            if p.grad is not None:
                expected[n] = expected.get(n, 0) + p.grad / 2
    assert sorted(torch.cat([ranks[0]["indices"], ranks[1]["indices"]]).tolist()) == list(range(8))
    assert expected.keys() == ranks[0]["grads"].keys()
    for name, g in expected.items():
        torch.testing.assert_close(ranks[0]["grads"][name], g, rtol=1e-4, atol=1e-6)


def test_ddp_trainer_in_sync_and_rank0_writes(ddp_run):
    out, proc = ddp_run
    final = [torch.load(out / f"final_rank{r}.pt", weights_only=True) for r in range(2)]
    for k, v in final[0]["state"].items():
        if not k.endswith("num_batches_tracked"):
            assert torch.allclose(v, final[1]["state"][k], atol=1e-6), k
    assert len(final[0]["steps"]) == len(final[1]["steps"]) == 2
    run = out / "run"
    ckpt = load_checkpoint(run / "last.pt")
    assert ckpt["global_step"] == 2 and ckpt["epoch"] == 1
    for k, v in ckpt["model"].items():
        assert torch.equal(v, final[0]["state"][k]), k
    rows = final[0]["history"]
    assert rows[0]["train_samples"] == 2 * 2 * 8  # 2 steps × 2 ranks × batch 8
    assert "val_loss" in rows[0]
    assert (run / "metrics.csv").read_text().count("\n") == 2
    assert proc.stderr.count("epoch 1 done") == 1  # only rank 0 logs
