"""The trainer's outputs besides checkpoints: steps.csv on resume, metrics.csv, progress."""

from __future__ import annotations

import csv

from mcstn.training.records import (
    EpochProgress,
    epoch_summary,
    format_duration,
    open_steps_log,
    write_metrics,
)


def test_resumed_steps_log_keeps_the_steps_up_to_the_checkpoint(tmp_path):
    path = tmp_path / "steps.csv"
    path.write_text("global_step,epoch,step,loss\n1,0,0,2.5\n2,0,1,2.0\n3,0,2,1.5\nbad\n")
    with open_steps_log(path, resume=True, global_step=2) as fh:
        fh.write("3,0,2,1.25\n")
    assert path.read_text() == "global_step,epoch,step,loss\n1,0,0,2.5\n2,0,1,2.0\n3,0,2,1.25\n"
    open_steps_log(path, resume=False, global_step=2).close()
    assert path.read_text() == "global_step,epoch,step,loss\n"


def test_metrics_rows_share_the_union_of_columns(tmp_path):
    history = [{"epoch": 1, "train_loss": 2.0}, {"epoch": 2, "train_loss": 1.0, "val_loss": 3.0}]
    write_metrics(tmp_path / "metrics.csv", history)
    with open(tmp_path / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["epoch", "train_loss", "val_loss"]
    assert rows[0]["val_loss"] == "" and rows[1]["val_loss"] == "3.0"
    assert epoch_summary(history[1]) == "epoch 2 done: train_loss 1, val_loss 3"


def test_progress_lines_every_interval_and_at_the_last_step():
    progress = EpochProgress(0, 2, steps=4, first=0, world_size=1, every_s=10.0, started=100.0)
    assert not progress.due(0, 105.0) and progress.due(1, 110.0) and not progress.due(2, 115.0)
    assert progress.due(3, 111.0)  # the last step always prints
    line = progress.line(1, 1.5, 2.0, 1e-3, samples=16, now=110.0)
    assert line.startswith("epoch 1/2 step 2/4 loss 1.5000 (mean 2.0000) lr 1.00e-03 1.6 samp")
    assert line.endswith("ETA epoch 0:00:10 total 0:00:30")
    assert format_duration(3725.9) == "1:02:05" and format_duration(float("nan")) == "?"
