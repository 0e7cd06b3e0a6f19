"""``mcstn train`` end to end on the tiny world (real KITTI reader, crop cache, tracking val)."""

from __future__ import annotations

from pathlib import Path

from mcstn.cli.main import main
from mcstn.model.checkpoints import load_checkpoint

CONFIG = str(Path(__file__).resolve().parents[2] / "configs" / "synthetic_car_base.yaml")


def args_for(overrides: list[str]) -> list[str]:
    out = []
    for o in overrides:
        out += ["--set", o]
    return out


def test_train_then_resume(make_overrides, tmp_path, capsys):
    sets = make_overrides(tmp_path / "run", "train.max_steps_per_epoch=2")
    assert main(["train", "--config", CONFIG, *args_for(sets), "--set", "train.epochs=1"]) == 0
    err = capsys.readouterr().err
    assert "samples/s" in err and "ETA" in err and "epoch 1 done" in err
    assert load_checkpoint(tmp_path / "run" / "last.pt")["epoch"] == 1
    assert main(["train", "--config", CONFIG, *args_for(sets), "--resume"]) == 0
    err = capsys.readouterr().err
    assert "resumed from" in err and "epoch 2 done" in err and "epoch 1 done" not in err
    ckpt = load_checkpoint(tmp_path / "run" / "last.pt")
    assert ckpt["epoch"] == 2 and ckpt["global_step"] == 4
    assert (tmp_path / "run" / "metrics.csv").read_text().count("\n") == 3


def test_typo_is_reported_by_name(tmp_path, capsys):
    code = main(["train", "--config", CONFIG, "--set", "train.epoch=1"])
    assert code == 1
    assert "unknown config key train.epoch" in capsys.readouterr().err


def test_resume_without_run_is_reported(make_overrides, tmp_path, capsys):
    sets = make_overrides(tmp_path / "none")
    assert main(["train", "--config", CONFIG, *args_for(sets), "--resume"]) == 1
    assert "nothing to resume" in capsys.readouterr().err
