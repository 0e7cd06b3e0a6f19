"""The training loop: loss goes down, outputs, exact resume (epoch boundary and mid-epoch)."""

from __future__ import annotations

import csv

import pytest
import torch

from mcstn.errors import CheckpointError
from mcstn.model.checkpoints import load_checkpoint
from mcstn.training.trainer import Trainer

STEPS_PER_EPOCH = 7  # 2 tracklets × 7 frames × 4 candidates = 56 samples, batch 8


class Crash(RuntimeError):
    pass


def crash_at(step: int):
    def hook(global_step: int, loss: float) -> None:
        if global_step == step:
            raise Crash(f"simulated crash at step {step}")

    return hook


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def step_losses(out_dir) -> list[tuple[int, float]]:
    return [(int(r["global_step"]), float(r["loss"])) for r in read_csv(out_dir / "steps.csv")]


def assert_same_weights(a, b) -> None:
    wa, wb = load_checkpoint(a / "last.pt")["model"], load_checkpoint(b / "last.pt")["model"]
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k


@pytest.fixture(scope="module")
def reference(make_config, tmp_path_factory):
    """Uninterrupted 2-epoch run, mid-epoch checkpoint every 3 steps."""
    out = tmp_path_factory.mktemp("reference")
    cfg = make_config(out, "train.checkpoint_every_steps=3")
    history = Trainer(cfg).fit()
    return out, history


def test_two_epochs_loss_decreases_and_outputs(reference):
    out, history = reference
    assert [row["epoch"] for row in history] == [1, 2]
    assert history[1]["train_loss"] < history[0]["train_loss"]
    losses = step_losses(out)
    assert [s for s, _ in losses] == list(range(1, 2 * STEPS_PER_EPOCH + 1))
    assert all(torch.isfinite(torch.tensor(v)) for _, v in losses)
    rows = read_csv(out / "metrics.csv")
    assert len(rows) == 2
    for key in ("lr", "train_loss", "train_focal", "val_loss", "samples_per_s", "train_time_s"):
        assert key in rows[0] and rows[0][key] != ""
    assert "val_success" in rows[0] and 0.0 <= float(rows[0]["val_success"]) <= 100.0
    assert (out / "best.pt").is_file() and (out / "config.yaml").is_file()
    last = load_checkpoint(out / "last.pt")
    assert last["epoch"] == 2 and last["step_in_epoch"] == 0
    assert last["global_step"] == 2 * STEPS_PER_EPOCH
    assert last["metrics"]["best_key"] == "val_success"
    best = load_checkpoint(out / "best.pt")
    assert best["metrics"]["best"] == max(r["val_success"] for r in history)
    assert not list(out.glob(".*.tmp"))


def test_resume_mid_epoch_repeats_losses_exactly(reference, make_config, tmp_path):
    ref_out, ref_history = reference
    cfg = make_config(tmp_path, "train.checkpoint_every_steps=3")
    with pytest.raises(Crash):
        Trainer(cfg, on_step=crash_at(5)).fit()  # mid-epoch 1; last.pt is from step 3
    ckpt = load_checkpoint(tmp_path / "last.pt")
    assert (ckpt["epoch"], ckpt["step_in_epoch"], ckpt["global_step"]) == (0, 3, 3)
    history = Trainer(make_config(tmp_path, "train.checkpoint_every_steps=3"), resume=True).fit()
    assert step_losses(tmp_path) == step_losses(ref_out)  # bit-identical losses
    assert [r["train_loss"] for r in history] == [r["train_loss"] for r in ref_history]
    assert [r["val_loss"] for r in history] == [r["val_loss"] for r in ref_history]
    assert_same_weights(tmp_path, ref_out)


def test_resume_after_epoch_repeats_losses_exactly(reference, make_config, tmp_path):
    ref_out, ref_history = reference
    cfg = make_config(tmp_path, "train.checkpoint_every_steps=3")
    with pytest.raises(Crash):  # crash in the first step of epoch 2: last.pt = end of epoch 1
        Trainer(cfg, on_step=crash_at(STEPS_PER_EPOCH + 1)).fit()
    ckpt = load_checkpoint(tmp_path / "last.pt")
    assert (ckpt["epoch"], ckpt["step_in_epoch"]) == (1, 0)
    history = Trainer(make_config(tmp_path, "train.checkpoint_every_steps=3"), resume=True).fit()
    assert step_losses(tmp_path) == step_losses(ref_out)
    assert [r["train_loss"] for r in history] == [r["train_loss"] for r in ref_history]
    assert len(read_csv(tmp_path / "metrics.csv")) == 2
    assert_same_weights(tmp_path, ref_out)


def test_resume_without_checkpoint_is_clear_error(make_config, tmp_path):
    with pytest.raises(CheckpointError, match="nothing to resume"):
        Trainer(make_config(tmp_path), resume=True, val_data=False).fit()


def test_lr_schedule_and_grad_clip(make_config, tmp_path):
    cfg = make_config(
        tmp_path,
        "train.epochs=3",
        "train.lr_step_epochs=1",
        "train.lr_decay=0.5",
        "train.grad_clip=0.5",
        "train.max_steps_per_epoch=1",
    )
    history = Trainer(cfg, val_data=False).fit()
    assert [r["lr"] for r in history] == pytest.approx([1e-3, 5e-4, 2.5e-4])
    assert all(r["train_samples"] == 8 for r in history)
    assert "val_loss" not in history[0]
    assert not (tmp_path / "best.pt").exists()  # nothing to select on without validation


def test_worker_processes_give_the_same_losses(reference, make_config, tmp_path):
    ref_out, _ = reference
    cfg = make_config(tmp_path, "train.workers=2", "train.epochs=1", "train.max_steps_per_epoch=3")
    Trainer(cfg, val_data=False).fit()
    assert step_losses(tmp_path) == step_losses(ref_out)[:3]


def test_tensorboard_is_optional(make_config, tmp_path):
    cfg = make_config(tmp_path, "train.tensorboard=true", "train.epochs=1")
    cfg.train.max_steps_per_epoch = 1
    messages: list[str] = []
    Trainer(cfg, val_data=False, log=messages.append).fit()
    try:
        import torch.utils.tensorboard  # noqa: F401
    except ImportError:
        assert any("tensorboard is not installed" in m for m in messages)
    else:
        assert (tmp_path / "tb").is_dir()


def test_init_weights_start_from_a_checkpoint(reference, make_config, tmp_path):
    """Fine-tuning: the model starts from the given weights, not from design §2's init."""
    ref_out, _ = reference
    cfg = make_config(tmp_path / "ft", f"train.init_weights={ref_out / 'last.pt'}")
    trainer = Trainer(cfg)
    start = trainer.model.state_dict()
    for k, v in load_checkpoint(ref_out / "last.pt")["model"].items():
        assert torch.equal(start[k], v), k
    fresh = Trainer(make_config(tmp_path / "fresh")).model.state_dict()
    assert any(not torch.equal(start[k], fresh[k]) for k in start)


def test_init_weights_of_another_model_config_is_clear_error(reference, make_config, tmp_path):
    ref_out, _ = reference
    cfg = make_config(
        tmp_path / "bad", f"train.init_weights={ref_out / 'last.pt'}", "model.num_heads=2"
    )
    with pytest.raises(CheckpointError, match="num_heads"):
        Trainer(cfg)


def test_init_weights_may_be_fine_tuned_to_size_normalisation(reference, make_config, tmp_path):
    """``model.reference_length`` sets what the network sees, not its weights' shapes: a run may
    fine-tune weights made without it (design §1.1), and says so."""
    ref_out, _ = reference
    cfg = make_config(
        tmp_path / "ft",
        f"train.init_weights={ref_out / 'last.pt'}",
        "model.reference_length=3.9",
        "model.scale_height=false",
    )
    messages: list[str] = []
    trainer = Trainer(cfg, log=messages.append)
    start = trainer.model.state_dict()
    for k, v in load_checkpoint(ref_out / "last.pt")["model"].items():
        assert torch.equal(start[k], v), k
    assert any("model.reference_length=0.0; this run uses 3.9" in m for m in messages)
    assert any("model.scale_height=True; this run uses False" in m for m in messages)
