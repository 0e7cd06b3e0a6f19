"""Training precision (``train.precision``, ``train.amp``): resolution, bf16 autocast steps,
records and exact resume in bf16 (tiny model; runs on CPUs without native bf16 too)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import torch

import mcstn.hardware as hardware
from mcstn.config import ExperimentConfig, load_experiment
from mcstn.errors import ConfigError
from mcstn.model import model_config
from mcstn.model.checkpoints import load_checkpoint
from mcstn.training.distributed import DistInfo
from mcstn.training.optimisation import build_optimisation
from mcstn.training.precision import TrainPrecision, training_precision
from mcstn.training.timing import interleaved_step_seconds
from mcstn.training.trainer import Trainer

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _cpu(native: bool) -> hardware.CpuInfo:
    flags = ("avx2", "avx512_bf16") if native else ("avx2",)
    return hardware.CpuInfo("test CPU", flags, "AVX2", native)


def _config(precision: str, *, amp: bool = False) -> ExperimentConfig:
    cfg = ExperimentConfig()
    cfg.model = model_config("mcstn_tiny")
    cfg.train.precision, cfg.train.amp, cfg.train.batch_size = precision, amp, 2
    return cfg


def test_config_parses_the_precisions_and_refuses_others():
    assert ExperimentConfig().train.precision == "bf16"  # bf16 where native, else float32
    for value in ("fp32", "bf16", "bf16-force"):
        cfg = load_experiment(None, [f"train.precision={value}"])
        assert cfg.train.precision == value
    with pytest.raises(ConfigError, match="train.precision"):
        load_experiment(None, ["train.precision=fp16"])


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.stem)
def test_paper_configs_train_in_float32_and_shipped_weights_in_bf16(path):
    """The paper's recipes (KITTI, nuScenes, Waymo) train in float32; the configs of the
    shipped weights in bf16 where the CPU computes it natively."""
    expected = "bf16" if path.stem.startswith("synthetic_") else "fp32"
    assert load_experiment(path).train.precision == expected


@pytest.mark.parametrize(
    ("precision", "amp", "device", "native", "expected"),
    [
        ("fp32", False, "cpu", True, "fp32"),
        ("bf16", False, "cpu", True, "bf16"),
        ("bf16", False, "cpu", False, "fp32"),  # no native bf16: float32, said once
        ("bf16-force", False, "cpu", False, "bf16"),
        ("fp32", True, "cpu", True, "fp32"),  # amp is CUDA only
        ("fp32", True, "cuda", True, "fp16"),  # today's CUDA AMP
        ("bf16-force", True, "cuda", True, "bf16"),  # bf16 replaces amp, no scaler
    ],
)
def test_training_precision_resolves_per_device(
    monkeypatch, precision, amp, device, native, expected
):
    monkeypatch.setattr(hardware, "cpu_info", lambda: _cpu(native))
    resolved = training_precision(_config(precision, amp=amp).train, device)
    assert resolved == TrainPrecision(expected, device)
    assert resolved.scales_loss == (expected == "fp16")


def test_fallback_names_the_training_setting(monkeypatch, caplog):
    monkeypatch.setattr(hardware, "cpu_info", lambda: _cpu(False))
    monkeypatch.setattr(hardware, "_said", set())
    with caplog.at_level("WARNING", logger="mcstn.hardware"):
        training_precision(_config("bf16").train, "cpu")
    assert "train.precision=bf16" in caplog.text and "running float32" in caplog.text


def _batch(cfg: ExperimentConfig) -> dict:
    gen = torch.Generator().manual_seed(1)
    b, m = cfg.train.batch_size, cfg.model
    return {
        "template": torch.rand(b, m.template_points, 3, generator=gen) * 2 - 1,
        "search": (torch.rand(b, m.search_points, 3, generator=gen) * 2 - 1) * 2,
        "gt": torch.tensor([[0.3, -0.2, 0.05, 0.02]]).repeat(b, 1),
        "box_size": torch.tensor([[1.6, 3.9, 1.5]]).repeat(b, 1),
    }


def _one_step(precision: str) -> tuple[float, list[bool], torch.nn.Module]:
    """One optimiser step of a tiny MCSTN -> its loss, whether each conv ran under bf16
    autocast, and the network after the step."""
    cfg = _config(precision)
    net = build_optimisation(
        cfg, torch.device("cpu"), DistInfo(), training_precision(cfg.train, "cpu"), print
    )
    seen: list[bool] = []

    def hook(module, inputs, output):
        autocast = torch.is_autocast_enabled("cpu")
        seen.append(autocast and torch.get_autocast_dtype("cpu") == torch.bfloat16)

    for module in net.model.modules():
        if isinstance(module, torch.nn.Conv2d):
            module.register_forward_hook(hook)
    parts = net.train_step(_batch(cfg))
    return parts["loss"], seen, net.model


def test_bf16_step_runs_under_autocast_and_stays_close_to_fp32():
    loss32, seen32, model32 = _one_step("fp32")
    loss16, seen16, model16 = _one_step("bf16-force")
    assert seen16 and all(seen16) and not any(seen32)
    assert math.isfinite(loss16) and loss16 == pytest.approx(loss32, rel=0.01)
    lr = ExperimentConfig().train.lr  # Adam's first step moves each weight by at most ~lr
    for (name, p32), p16 in zip(model32.named_parameters(), model16.parameters(), strict=True):
        assert p16.dtype == torch.float32, name  # the weights stay float32
        assert torch.isfinite(p16).all(), name
        assert (p16 - p32).abs().max() <= 2 * lr + 1e-6, name


def test_interleaved_step_times_cover_every_config():
    configs = {"fp32": _config("fp32"), "bf16": _config("bf16-force")}
    times = interleaved_step_seconds(configs, steps=2, warmup=0)
    assert set(times) == {"fp32", "bf16"}
    assert all(len(v) == 2 and min(v) > 0 for v in times.values())


def _losses(out_dir) -> list[tuple[int, float]]:
    with (out_dir / "steps.csv").open(newline="") as fh:
        return [(int(r["global_step"]), float(r["loss"])) for r in csv.DictReader(fh)]


def test_bf16_resume_mid_epoch_repeats_losses_exactly(make_config, tmp_path):
    extra = ("train.precision=bf16-force", "train.epochs=1", "train.checkpoint_every_steps=3")
    reference, resumed = tmp_path / "reference", tmp_path / "resumed"
    history = Trainer(make_config(reference, *extra), val_data=False).fit()
    assert history[0]["precision"] == "bf16"
    with (reference / "metrics.csv").open(newline="") as fh:
        assert next(csv.DictReader(fh))["precision"] == "bf16"
    assert load_checkpoint(reference / "last.pt")["metrics"]["precision"] == "bf16"

    def crash(step: int, loss: float) -> None:
        if step == 5:
            raise RuntimeError("simulated crash")

    with pytest.raises(RuntimeError, match="simulated crash"):
        Trainer(make_config(resumed, *extra), val_data=False, on_step=crash).fit()
    Trainer(make_config(resumed, *extra), resume=True, val_data=False).fit()
    assert _losses(resumed) == _losses(reference)  # bit-identical losses
    a, b = (load_checkpoint(d / "last.pt")["model"] for d in (reference, resumed))
    assert all(torch.equal(a[k], b[k]) for k in a)

    lines: list[str] = []  # resuming that bf16 checkpoint in float32 says it will differ
    extra32 = ("train.precision=fp32", "train.epochs=2", "train.max_steps_per_epoch=1")
    Trainer(make_config(resumed, *extra32), resume=True, val_data=False, log=lines.append).fit()
    assert any("trained in bf16, this run in fp32" in line for line in lines)
