"""One (variant, seed) of a study as a :class:`Job`: planning, the finished / resumable
tests, training (or resuming) and evaluating it, and its record in ``results.json``.

A job's folder is ``DIR/<variant>/seed<k>/``; it is finished when both its eval folders
(``eval_val/``, ``eval_test/``) hold :data:`EVAL_FILES`. Eval folders are written to a
temporary name and renamed, so a half-written evaluation never counts as finished.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcstn.config import ExperimentConfig, from_dict, save_config, to_dict
from mcstn.errors import ConfigError
from mcstn.experiments.ablation.studies import Study, Variant, variant_config

SPLITS = ("val", "test")  # every run is evaluated on both
EVAL_FILES = ("summary.json", "result.json", "config.yaml")


@dataclass
class Job:
    """One (variant, seed) of a study."""

    variant: Variant
    seed_index: int
    config: ExperimentConfig

    @property
    def out_dir(self) -> Path:
        return Path(self.config.train.out_dir)

    @property
    def key(self) -> str:
        return f"{self.variant.name}/seed{self.seed_index}"


def plan_jobs(
    study: Study, base: ExperimentConfig, study_dir: str | Path, seeds: int = 1
) -> list[Job]:
    """Every (variant, seed) of ``study``, variants in the paper's order, seeds inner."""
    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {seeds}")
    return [
        Job(v, k, variant_config(base, v, k, study_dir))
        for v in study.variants
        for k in range(seeds)
    ]


def eval_dir(out_dir: str | Path, split: str) -> Path:
    return Path(out_dir) / f"eval_{split}"


def is_finished(out_dir: str | Path) -> bool:
    """Whether both eval folders of a run exist (the finished-variant test)."""
    return all(
        (eval_dir(out_dir, split) / name).is_file() for split in SPLITS for name in EVAL_FILES
    )


# config sections/keys that decide a trained model (a resumed run must not differ in them)
_IGNORED_TRAIN_KEYS = (
    "threads",
    "workers",
    "log_every_s",
    "tensorboard",
    "out_dir",
    "amp",
    "precision",  # arithmetic, like amp (a resume in another precision warns)
    "checkpoint_every_steps",
)


def _identity(cfg_dict: dict[str, Any]) -> dict[str, Any]:
    train = {k: v for k, v in (cfg_dict.get("train") or {}).items() if k not in _IGNORED_TRAIN_KEYS}
    data = {k: v for k, v in (cfg_dict.get("data") or {}).items() if k != "cache_dir"}
    return {
        "model": cfg_dict.get("model"),
        "data": data,
        "samples": cfg_dict.get("samples"),
        "train": train,
        "tracker": cfg_dict.get("tracker"),
    }


def _check_same_config(job: Job) -> None:
    import yaml

    path = job.out_dir / "config.yaml"
    if not path.is_file():
        return
    old = yaml.safe_load(path.read_text()) or {}
    # normalise through the dataclasses (lists vs tuples, defaults of newer fields)
    try:
        old = to_dict(from_dict(ExperimentConfig, old))
    except ConfigError:
        pass
    a, b = _identity(old), _identity(to_dict(job.config))
    if a != b:
        diff = [
            f"{sec}.{k}"
            for sec in a
            for k in sorted(set(a[sec] or {}) | set(b[sec] or {}))
            if (a[sec] or {}).get(k) != (b[sec] or {}).get(k)
        ]
        raise ConfigError(
            f"{job.out_dir} was run with another config (differs in {', '.join(diff)}); "
            "use a new --out folder or delete that run"
        )


def _split_row(summary_path: Path) -> dict[str, Any]:
    data = json.loads(summary_path.read_text())
    rows = data["summary"]["categories"]
    mean = rows["Mean"]
    return {
        "success": float(mean["success"]),
        "precision": float(mean["precision"]),
        "frames": int(mean["frames"]),
        "tracklets": int(mean["tracklets"]),
        "iou_mode": data["summary"].get("iou_mode", "exact"),
        "checkpoint": (data.get("meta") or {}).get("checkpoint"),
    }


def job_record(job: Job, status: str, error: str | None = None) -> dict[str, Any]:
    """What ``results.json`` holds of one run (metrics read back from its eval folders)."""
    rec: dict[str, Any] = {
        "variant": job.variant.name,
        "seed_index": job.seed_index,
        "train_seed": job.config.train.seed,
        "out_dir": str(job.out_dir),
        "status": status,
    }
    if error:
        rec["error"] = error
    for split in SPLITS:
        path = eval_dir(job.out_dir, split) / "summary.json"
        rec[split] = _split_row(path) if path.is_file() else None
    return rec


def _file_logger(job: Job, quiet: bool, prefix: bool) -> Callable[[str], None]:
    job.out_dir.mkdir(parents=True, exist_ok=True)
    log_path = job.out_dir / "ablate.log"

    def log(msg: str) -> None:
        with log_path.open("a") as fh:
            fh.write(msg + "\n")
        if not quiet:
            print(f"[{job.key}] {msg}" if prefix else msg, file=sys.stderr, flush=True)

    return log


def _trained_epochs(path: Path) -> int:
    from mcstn.model.checkpoints import load_checkpoint

    data = load_checkpoint(path)
    return int(data.get("epoch", 0)) if not data.get("step_in_epoch") else -1


def evaluate_job(
    job: Job,
    device: str = "cpu",
    max_tracklets: int | None = None,
    log: Callable[[str], None] | None = None,
) -> None:
    """Evaluate a trained run on the val and test splits into ``eval_val/`` / ``eval_test/``."""
    from mcstn.data.registry import build_dataset
    from mcstn.evaluation.outputs import write_evaluation
    from mcstn.evaluation.runner import evaluate_tracking
    from mcstn.model.checkpoints import load_network, network_config_for_run
    from mcstn.training.resume import checkpoint_under_test

    checkpoint = checkpoint_under_test(job.out_dir, job.config.train.test_checkpoint)
    model, ckpt_cfg = load_network(checkpoint, device)
    # the job's whole config made this network: a model field that differs is an error
    cfg = network_config_for_run(ckpt_cfg, job.config, ["model"], str(checkpoint))
    for split in SPLITS:
        final = eval_dir(job.out_dir, split)
        if all((final / name).is_file() for name in EVAL_FILES):
            continue
        split_name = getattr(cfg.data, f"{split}_split")
        dataset = build_dataset(cfg.data, split_name, cfg.data.category)
        start = time.monotonic()
        result = evaluate_tracking(
            model,
            dataset,
            cfg,
            device,
            max_tracklets=max_tracklets,
            progress=False,
            meta={"checkpoint": str(checkpoint), "variant": job.variant.name},
        )
        if result.meta.get("interrupted"):
            raise KeyboardInterrupt
        result.meta.update(
            {"dataset": cfg.data.dataset, "root": cfg.data.root, "split": split_name}
        )
        tmp = final.with_name(final.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        write_evaluation(result, tmp, cfg)
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
        if log:
            log(
                f"{split} ({split_name}): Success {result.success():.1f} "
                f"Precision {result.precision():.1f} over {result.num_frames()} frames "
                f"({time.monotonic() - start:.1f} s) -> {final}"
            )


def run_job(
    job: Job,
    device: str = "cpu",
    max_tracklets: int | None = None,
    on_step: Callable[[Job, int, float], None] | None = None,
    quiet: bool = False,
    prefix_log: bool = False,
) -> dict[str, Any]:
    """Train (or resume) and evaluate one run unless it is finished -> its record.

    Status: ``finished`` (skipped), ``trained`` (from scratch), ``resumed`` (from
    ``last.pt``) or ``evaluated`` (training had finished, only the evaluation was missing).
    """
    if is_finished(job.out_dir):
        _check_same_config(job)
        return job_record(job, "finished")
    from mcstn.training.trainer import train

    log = _file_logger(job, quiet, prefix_log)
    last = job.out_dir / "last.pt"
    status = "trained"
    if last.is_file():
        _check_same_config(job)
        status = "evaluated" if _trained_epochs(last) >= job.config.train.epochs else "resumed"
    else:
        save_config(job.config, job.out_dir / "config.yaml")
    log(f"{job.key}: {status if status != 'trained' else 'training'} -> {job.out_dir}")
    if status != "evaluated":
        hook = None
        if on_step is not None:

            def hook(step: int, loss: float) -> None:
                on_step(job, step, loss)

        train(job.config, device=device, resume=status == "resumed", on_step=hook, log=log)
    evaluate_job(job, device, max_tracklets, log)
    return job_record(job, status)


def worker_payload(
    job: Job, device: str, max_tracklets: int | None, quiet: bool, workers: int
) -> dict[str, Any]:
    """``job`` and its run settings as plain data for a spawned process (:func:`_worker`)."""
    return {
        "config": to_dict(job.config),
        "variant": {
            "name": job.variant.name,
            "label": job.variant.label,
            "overrides": job.variant.overrides,
            "row": job.variant.row,
            "column": job.variant.column,
        },
        "seed_index": job.seed_index,
        "device": device,
        "max_tracklets": max_tracklets,
        "quiet": quiet,
        "workers": workers,
    }


def _worker(payload: dict[str, Any]) -> dict[str, Any]:
    """Process-pool entry point: rebuild the job from plain data and run it."""
    import torch

    cfg = from_dict(ExperimentConfig, payload["config"])
    if cfg.train.threads is None:
        torch.set_num_threads(max(1, (os.cpu_count() or 1) // max(1, payload["workers"])))
    job = Job(Variant(**payload["variant"]), payload["seed_index"], cfg)
    return run_job(
        job, payload["device"], payload["max_tracklets"], quiet=payload["quiet"], prefix_log=True
    )
