"""Checkpoints: round trip, corrupted files, config mismatches, atomic writes, export."""

from __future__ import annotations

import random
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from mcstn.config import ExperimentConfig, ModelConfig
from mcstn.errors import CheckpointError
from mcstn.model import MCSTN
from mcstn.model.checkpoints import (
    atomic_torch_save,
    export_weights,
    load_checkpoint,
    load_model_weights,
)
from mcstn.training.resume import capture_rng_states, restore_rng_states, save_checkpoint


def tiny_cfg(**model) -> ExperimentConfig:
    cfg = ExperimentConfig()
    options = dict(point_channels=(16, 32), num_heads=4, search_points=64, template_points=32)
    options.update(model)
    cfg.model = ModelConfig(**options)
    return cfg


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A checkpoint after one Adam step, with its model."""
    torch.manual_seed(0)
    cfg = tiny_cfg()
    model = MCSTN(cfg.model)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    sched = torch.optim.lr_scheduler.StepLR(opt, 6, 0.2)
    out = model(torch.randn(2, 32, 3), torch.randn(2, 64, 3))
    sum(p["heatmap"].sum() for p in out).backward()
    opt.step()
    path = tmp_path_factory.mktemp("ckpt") / "last.pt"
    save_checkpoint(
        path, model, opt, sched, 3, cfg, None, {"best": 1.5}, step_in_epoch=2, global_step=9
    )
    return path, model, cfg


def test_round_trip(trained):
    path, model, cfg = trained
    ckpt = load_checkpoint(path)
    assert ckpt["epoch"] == 3 and ckpt["step_in_epoch"] == 2 and ckpt["global_step"] == 9
    assert ckpt["config"]["model"]["point_channels"] == [16, 32]
    assert ckpt["metrics"]["best"] == 1.5 and ckpt["optimizer"]["state"]
    fresh = MCSTN(cfg.model)
    load_model_weights(fresh, ckpt, cfg)
    for k, v in model.state_dict().items():
        assert torch.equal(fresh.state_dict()[k], v)


def test_rng_states_round_trip():
    states = capture_rng_states()
    a = (torch.rand(3), np.random.rand(3), random.random())  # noqa: NPY002
    restore_rng_states(states)
    b = (torch.rand(3), np.random.rand(3), random.random())  # noqa: NPY002
    assert torch.equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "flip"])
def test_damaged_file_is_checkpoint_error(trained, tmp_path, damage):
    data = trained[0].read_bytes()
    bad = tmp_path / "bad.pt"
    if damage == "truncate":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        bad.write_bytes(b"\x00not a checkpoint" * 100)
    elif damage == "empty":
        bad.write_bytes(b"")
    else:  # the zip's central directory at the end is destroyed
        bad.write_bytes(data[:-200] + bytes(200))
    with pytest.raises(CheckpointError, match="bad.pt"):
        load_checkpoint(bad)


def test_missing_and_foreign_files(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "none.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not an mcstn checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")


class Evil:
    def __reduce__(self):
        return (print, ("code ran while loading",))


def test_loading_is_weights_only(tmp_path):
    torch.save(
        {"format": "mcstn-checkpoint", "model": {}, "config": {}, "x": Evil()}, tmp_path / "e.pt"
    )
    with pytest.raises(CheckpointError, match="corrupted"):
        load_checkpoint(tmp_path / "e.pt")


def test_other_config_names_the_fields(trained):
    path, _, _ = trained
    other = tiny_cfg(point_channels=(16, 48), num_stages=3)
    with pytest.raises(CheckpointError) as info:
        load_model_weights(MCSTN(other.model), path, other)
    message = str(info.value)
    assert "model.point_channels" in message and "model.num_stages" in message
    assert "[16, 32]" in message and "[16, 48]" in message
    # fields that do not shape the weights are not compared
    relaxed = tiny_cfg(search_points=1024, legacy_clamp=True)
    relaxed.model.loss.deep_supervision_weight = 0.3
    load_model_weights(MCSTN(relaxed.model), path, relaxed)


def test_writer_error_leaves_old_file_and_no_temp(trained, tmp_path, monkeypatch):
    path = tmp_path / "last.pt"
    atomic_torch_save({"format": "mcstn-checkpoint", "value": 1}, path)
    before = path.read_bytes()

    def broken_save(obj, fh):
        fh.write(b"PK\x03\x04 partial data")
        raise OSError("disk full")

    monkeypatch.setattr("mcstn.model.checkpoints.torch.save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        atomic_torch_save({"format": "mcstn-checkpoint", "value": 2}, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.pt"]


def test_killed_writer_leaves_complete_file(tmp_path):
    path = tmp_path / "last.pt"
    atomic_torch_save({"format": "mcstn-checkpoint", "value": torch.arange(5)}, path)
    script = textwrap.dedent(
        f"""
        import os, signal, torch
        import mcstn.model.checkpoints as C

        def dying_save(obj, fh):
            fh.write(b"PK\\x03\\x04" + bytes(100000))
            fh.flush()
            os.kill(os.getpid(), signal.SIGKILL)

        C.torch.save = dying_save
        state = {{"format": "mcstn-checkpoint", "value": torch.zeros(9)}}
        C.atomic_torch_save(state, {str(path)!r})
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120)
    assert proc.returncode == -9
    assert torch.equal(torch.load(path, weights_only=True)["value"], torch.arange(5))
    stale = list(tmp_path.glob(".last.pt.*.tmp"))
    assert len(stale) == 1  # the dead writer's temp file, never the target
    atomic_torch_save({"format": "mcstn-checkpoint", "value": torch.ones(2)}, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.pt"]  # stale temp removed


def test_export_weights_half(trained, tmp_path):
    path, model, cfg = trained
    out = export_weights(path, tmp_path / "mcstn_car.pt", half=True)
    assert out.stat().st_size < 0.7 * path.stat().st_size
    shipped = load_checkpoint(out)
    assert shipped["format"] == "mcstn-weights" and "optimizer" not in shipped
    floats = [v for v in shipped["state_dict"].values() if v.is_floating_point()]
    assert floats and all(v.dtype == torch.float16 for v in floats)
    fresh = MCSTN(cfg.model)
    load_model_weights(fresh, shipped, cfg)
    model.eval()
    fresh.eval()
    torch.manual_seed(1)
    t, s = torch.randn(2, 32, 3), torch.randn(2, 64, 3)
    with torch.no_grad():
        a, b = model(t, s)[-1]["heatmap"], fresh(t, s)[-1]["heatmap"]
    assert torch.allclose(a, b, atol=0.05, rtol=0.01)
    other = tiny_cfg(num_heads=8)
    with pytest.raises(CheckpointError, match="model.num_heads"):
        load_model_weights(MCSTN(other.model), out, other)


def test_checkpoint_under_test_follows_the_config(tmp_path):
    from mcstn.training.resume import checkpoint_under_test

    assert checkpoint_under_test(tmp_path, "best") == tmp_path / "last.pt"  # no best.pt yet
    (tmp_path / "best.pt").write_bytes(b"")
    assert checkpoint_under_test(tmp_path) == tmp_path / "best.pt"
    assert checkpoint_under_test(tmp_path, "last") == tmp_path / "last.pt"  # the release
    with pytest.raises(ValueError):
        checkpoint_under_test(tmp_path, "epoch40")
