"""A training process killed with SIGKILL mid-epoch resumes from its last complete checkpoint
and then repeats the uninterrupted run's losses exactly."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from mcstn.model.checkpoints import load_checkpoint
from mcstn.training.trainer import Trainer

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "synthetic_car_base.yaml"


def _losses(out_dir: Path) -> list[tuple[int, float]]:
    with open(out_dir / "steps.csv", newline="") as fh:
        return [(int(r["global_step"]), float(r["loss"])) for r in csv.DictReader(fh)]


def test_sigkill_mid_epoch_then_resume(make_config, make_overrides, tmp_path):
    reference = tmp_path / "reference"
    Trainer(make_config(reference, "train.checkpoint_every_steps=2")).fit()

    killed = tmp_path / "killed"
    overrides = make_overrides(killed, "train.checkpoint_every_steps=2")
    script = textwrap.dedent(
        f"""
        import os, signal
        from mcstn.config import load_experiment
        from mcstn.training.trainer import Trainer

        def die(step, loss):
            if step == 5:  # mid-epoch 1 (7 steps per epoch); last.pt holds step 4
                os.kill(os.getpid(), signal.SIGKILL)

        Trainer(load_experiment({str(CONFIG)!r}, {overrides!r}), on_step=die).fit()
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    ckpt = load_checkpoint(killed / "last.pt")  # complete, readable
    assert (ckpt["epoch"], ckpt["step_in_epoch"], ckpt["global_step"]) == (0, 4, 4)
    assert not [p for p in killed.iterdir() if p.name.endswith(".tmp")]

    Trainer(make_config(killed, "train.checkpoint_every_steps=2"), resume=True).fit()
    assert _losses(killed) == _losses(reference)
