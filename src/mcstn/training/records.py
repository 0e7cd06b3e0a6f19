"""What a training run writes about itself besides checkpoints (design §4).

``metrics.csv`` (one row per epoch), ``steps.csv`` (global step, epoch, step, loss), TensorBoard
scalars (optional), and the progress lines on stderr. Only rank 0 writes them.
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO


def log_to_stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def format_duration(seconds: float) -> str:
    """``h:mm:ss`` of ``seconds`` (``?`` when not finite)."""
    if not math.isfinite(seconds):
        return "?"
    seconds = int(max(seconds, 0))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}"


def write_metrics(path: Path, history: list[dict[str, Any]]) -> None:
    """``metrics.csv`` (atomically): one row per epoch, the columns of every row in order."""
    keys: list[str] = []
    for row in history:
        keys.extend(k for k in row if k not in keys)
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        for row in history:
            writer.writerow(row)
    tmp.replace(path)


def open_steps_log(path: Path, resume: bool, global_step: int) -> TextIO:
    """``steps.csv`` opened for appending steps; a resumed run keeps the rows up to
    ``global_step`` (the checkpoint's) and drops the steps done after it."""
    rows: list[str] = []
    if resume and path.is_file():
        for line in path.read_text().splitlines()[1:]:
            try:
                if int(line.split(",")[0]) <= global_step:
                    rows.append(line)
            except ValueError:
                continue
    fh = path.open("w")
    fh.write("global_step,epoch,step,loss\n")
    fh.writelines(r + "\n" for r in rows)
    fh.flush()
    return fh


def write_epoch_scalars(tb: Any, row: dict[str, Any]) -> None:
    """The numbers of an epoch's metrics row as TensorBoard scalars ``epoch/<name>``."""
    for k, v in row.items():
        if k != "epoch" and isinstance(v, int | float):
            tb.add_scalar(f"epoch/{k}", v, row["epoch"])
    tb.flush()


def epoch_summary(row: dict[str, Any]) -> str:
    """The log line of a finished epoch: every value of its metrics row."""
    return f"epoch {row['epoch']} done: " + ", ".join(
        f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
        for k, v in row.items()
        if k != "epoch"
    )


@dataclass
class EpochProgress:
    """The progress lines of one epoch (0-based ``epoch`` of ``epochs``; ``steps`` batches, the
    first ``first`` done before a resume): one every ``every_s`` seconds and at the last step.
    Times are ``time.monotonic()`` seconds from ``started``."""

    epoch: int
    epochs: int
    steps: int
    first: int
    world_size: int
    every_s: float
    started: float
    last: float = field(init=False)

    def __post_init__(self) -> None:
        self.last = self.started

    def due(self, step: int, now: float) -> bool:
        """Whether to print at ``step`` (0-based) at time ``now``; marks the time if so."""
        if now - self.last >= self.every_s or step + 1 == self.steps:
            self.last = now
            return True
        return False

    def line(self, step: int, loss: float, mean: float, lr: float, samples: int, now: float):
        """The progress line: losses, learning rate, samples/s (``samples`` trained on this
        rank since ``started``, times the world size) and the time left."""
        rate = samples * self.world_size / max(now - self.started, 1e-9)
        left = self.steps - step - 1
        per_step = (now - self.started) / max(step + 1 - self.first, 1)
        eta_epoch = left * per_step
        eta_all = eta_epoch + (self.epochs - self.epoch - 1) * self.steps * per_step
        return (
            f"epoch {self.epoch + 1}/{self.epochs} step {step + 1}/{self.steps} "
            f"loss {loss:.4f} (mean {mean:.4f}) lr {lr:.2e} "
            f"{rate:.1f} samples/s ETA epoch {format_duration(eta_epoch)} "
            f"total {format_duration(eta_all)}"
        )
