"""Training in float32 against bfloat16 autocast (``train.precision``) on this machine.

Two measurements, in one process:

- ``step``: seconds per training step (forward + loss + backward + Adam, random batch) of the
  release network at the release batch size (``configs/synthetic_car_base.yaml``), float32
  and ``bf16-force`` in turns, one step of each per round (``mcstn.training.timing``);
- ``curve``: the per-step training loss of the same run (same seed, same batches) in float32
  and in bf16 on a small synthetic world (``mcstn.simulator``, reduced LiDAR), with the
  release network at a small batch; against two yardsticks of noise: float32 with another
  seed (other initial weights and batches), and float32 with the same seed on another thread
  count (the same batches, only float32's summation order differs).

Steps whose batch was skipped (every sample without enough points) have no loss (NaN) and are
left out of the comparisons; they fall on the same steps for the same seed.

Run: ``python benchmarks/train_precision.py [--threads 1] [--rounds 8] [--curve-steps 200]
[--curve-batch 4] [--skip-curve] [--skip-step] [--out PATH.json]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from mcstn.config import load_experiment
from mcstn.hardware import cpu_info, resolve_precision
from mcstn.training.timing import interleaved_step_seconds

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "synthetic_car_base.yaml"
SMOOTH = 20  # steps of the moving mean the curves are compared on


def step_times(rounds: int, threads: int | None) -> dict:
    """Median seconds per step, float32 and bf16, at the release batch size."""
    configs = {
        name: load_experiment(CONFIG, [f"train.precision={precision}"])
        for name, precision in (("fp32", "fp32"), ("bf16", "bf16-force"))
    }
    batch = configs["fp32"].train.batch_size
    times = interleaved_step_seconds(configs, steps=rounds, warmup=1)
    fp32, bf16 = (statistics.median(times[k]) for k in ("fp32", "bf16"))
    # paired: the two steps of a round saw the same moment of the machine
    ratios = [a / b for a, b in zip(times["fp32"], times["bf16"], strict=True)]
    return {
        "batch_size": batch,
        "threads": torch.get_num_threads(),
        "rounds": rounds,
        "fp32_step_s": fp32,
        "bf16_step_s": bf16,
        "speedup": statistics.median(ratios),  # median over rounds of fp32 / bf16
        "fp32_runs": times["fp32"],
        "bf16_runs": times["bf16"],
    }


def _world(root: Path) -> Path:
    from mcstn.simulator import LidarSensor, generate_world

    sensor = LidarSensor(n_azimuth=500)  # a quarter of the default columns, for speed
    generate_world(root, scenes=3, frames=25, seed=0, classes=("Car",), sensor=sensor)
    return root


def _losses(root: Path, out: Path, precision: str, seed: int, steps: int, batch: int, threads):
    from mcstn.data.kitti import KittiTracking
    from mcstn.training.trainer import Trainer

    cfg = load_experiment(
        CONFIG,
        [
            f"data.root={root}",
            f"data.cache_dir={root.parent / 'cache'}",  # the crops, shared by the runs
            "data.train_split='0-2'",
            f"train.precision={precision}",
            f"train.seed={seed}",
            f"train.batch_size={batch}",
            "train.epochs=1",
            f"train.max_steps_per_epoch={steps}",
            "train.checkpoint_every_steps=null",
            "train.log_every_s=1000",
            f"train.threads={threads}",
            f"train.out_dir={out}",
        ],
    )
    data = KittiTracking(root, split="0-2", category="Car")
    Trainer(cfg, train_data=data, val_data=False, log=lambda msg: None).fit()
    with (out / "steps.csv").open(newline="") as fh:
        return np.array([float(r["loss"]) for r in csv.DictReader(fh)])


def _smooth(x: np.ndarray) -> np.ndarray:
    return np.convolve(x, np.ones(SMOOTH) / SMOOTH, mode="valid")


def _block_means(x: np.ndarray) -> np.ndarray:
    """Means of consecutive blocks of ``SMOOTH`` steps (skipped steps left out)."""
    n = len(x) // SMOOTH * SMOOTH
    return np.nanmean(x[:n].reshape(-1, SMOOTH), axis=1)


def _compare(a: np.ndarray, b: np.ndarray) -> dict:
    """How far loss curve ``b`` is from ``a`` (steps where both have a loss)."""
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    both = np.isfinite(a) & np.isfinite(b)
    diff = np.abs(a - b)[both]
    blocks = np.abs(_block_means(a) - _block_means(b))
    return {
        "steps": int(both.sum()),
        "mean_abs_step_diff": float(diff.mean()),
        "median_abs_step_diff": float(np.median(diff)),
        f"mean_abs_diff_of_{SMOOTH}_step_means": float(blocks.mean()),
        f"max_abs_diff_of_{SMOOTH}_step_means": float(blocks.max()),
        "final_loss_a": float(np.nanmean(a[-SMOOTH:])),
        "final_loss_b": float(np.nanmean(b[-SMOOTH:])),
    }


def loss_curves(steps: int, batch: int) -> dict:
    """fp32 seed 0 against bf16 seed 0, fp32 seed 1 and fp32 seed 0 on another thread count;
    same world and config."""
    threads = torch.get_num_threads()
    other = 2 if threads == 1 else 1
    with tempfile.TemporaryDirectory() as tmp:
        root = _world(Path(tmp) / "world")
        runs = {
            name: _losses(root, Path(tmp) / name, precision, seed, steps, batch, n)
            for name, precision, seed, n in (
                ("fp32_seed0", "fp32", 0, threads),
                ("bf16_seed0", "bf16-force", 0, threads),
                ("fp32_seed1", "fp32", 1, threads),
                (f"fp32_seed0_{other}_threads", "fp32", 0, other),
            )
        }
    return {
        "batch_size": batch,
        "threads": threads,
        "bf16_vs_fp32": _compare(runs["fp32_seed0"], runs["bf16_seed0"]),
        "fp32_seed1_vs_seed0": _compare(runs["fp32_seed0"], runs["fp32_seed1"]),
        f"fp32_{other}_threads_vs_{threads}": _compare(
            runs["fp32_seed0"], runs[f"fp32_seed0_{other}_threads"]
        ),
        f"block_means_{SMOOTH}": {k: _block_means(v).tolist() for k, v in runs.items()},
        "losses": {k: v.tolist() for k, v in runs.items()},
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--rounds", type=int, default=8, help="timed steps of each precision")
    parser.add_argument("--curve-steps", type=int, default=200)
    parser.add_argument("--curve-batch", type=int, default=4)
    parser.add_argument("--skip-step", action="store_true")
    parser.add_argument("--skip-curve", action="store_true")
    parser.add_argument("--out", default=None, help="also write the results as JSON here")
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    cpu = cpu_info()
    results: dict = {
        "cpu": cpu.as_dict(),
        "torch": torch.__version__,
        "bf16_native": resolve_precision("bf16", "cpu") == "bf16",
    }
    print(cpu.describe(), f"| {torch.get_num_threads()} threads | torch {torch.__version__}")
    if not args.skip_step:
        results["step"] = step = step_times(args.rounds, args.threads)
        print(
            f"step (batch {step['batch_size']}): fp32 {step['fp32_step_s']:.2f} s, "
            f"bf16 {step['bf16_step_s']:.2f} s (medians of {args.rounds}) -> "
            f"{step['speedup']:.2f}x (median of the rounds' ratios)",
            flush=True,
        )
    if not args.skip_curve:
        results["curve"] = curve = loss_curves(args.curve_steps, args.curve_batch)
        for key, value in curve.items():
            if key.endswith(("_vs_fp32", "_vs_seed0")) or "_threads_vs_" in key:
                print(key, json.dumps(value))
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
