"""The paper's ablation studies (design §5, paper Tables IV-VIII) as runnable experiments.

A :class:`Study` is a list of :class:`Variant` s, each a set of ``--set`` overrides on top of a
base config. :func:`run_study` trains every (variant, seed) with the project's
:class:`~mcstn.training.trainer.Trainer`, evaluates its checkpoint (``best.pt``, else
``last.pt``) on the validation and the test split, and writes, in the study folder ``DIR``:

* ``DIR/<variant>/seed<k>/``: the trainer's files (``config.yaml`` = the variant's config,
  ``metrics.csv``, ``last.pt``, ``best.pt``, ...) and ``eval_val/`` / ``eval_test/`` (the files
  of ``mcstn eval --out``: summary.json, table.txt, result.json, ...);
* ``results.json`` (every run and the mean / sample std over seeds per variant), ``table.txt``,
  ``table.md``, ``table.tex`` (paper layout, next to the paper's numbers) and ``plot.png``.

Seed ``k`` of every variant trains with ``train.seed = base + k`` and tracks with
``tracker.seed = base + k``, so all variants see the same seeds. All variants share one crop
cache (``DIR/cache``) unless the base config names ``data.cache_dir``.

Resuming: a (variant, seed) whose two eval folders exist is finished and is not touched; one
with a ``last.pt`` is continued by the trainer's exact resume (or only evaluated when its
training had finished); the others are trained from scratch. Eval folders are written to a
temporary name and renamed, so a half-written evaluation never counts as finished.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcstn.config import ExperimentConfig, from_dict, merge_overrides, save_config, to_dict
from mcstn.errors import ConfigError, MCSTNError
from mcstn.evaluation.tables import paper_numbers as paper

SPLITS = ("val", "test")
EVAL_FILES = ("summary.json", "result.json", "config.yaml")


# --------------------------------------------------------------------------- studies
@dataclass(frozen=True)
class Variant:
    """One trained model of a study. ``name`` is its folder; ``row`` / ``column`` place it in
    the paper's table (``column`` None for one-column studies)."""

    name: str
    label: str
    overrides: tuple[str, ...]
    row: str
    column: str | None = None


@dataclass(frozen=True)
class Study:
    name: str
    title: str
    row_header: str
    variants: tuple[Variant, ...]
    description: str = ""

    @property
    def paper(self) -> dict[str, tuple[float, float]]:
        return paper.ABLATIONS.get(self.name, {})

    def variant(self, name: str) -> Variant:
        for v in self.variants:
            if v.name == name:
                return v
        raise ConfigError(f"study {self.name} has no variant {name!r}")


def _stages() -> Study:
    return Study(
        "stages",
        "Number of stages",
        "Stages",
        tuple(
            Variant(f"stages_{n}", f"{n} stage(s)", (f"model.num_stages={n}",), str(n))
            for n in (1, 2, 3, 4)
        ),
        "num_stages 1-4 (paper Table IV; best 2)",
    )


def _alpha() -> Study:
    return Study(
        "alpha",
        "Deep-supervision weight",
        "Weight (α)",
        tuple(
            Variant(
                f"alpha_{a:g}",
                f"α = {a:g}",
                (f"model.loss.deep_supervision_weight={a}",),
                f"{a:g}",
            )
            for a in (0.0, 0.1, 0.2, 0.3)
        ),
        "deep-supervision weight α in {0, 0.1, 0.2, 0.3} (paper Table V; α = 0: none)",
    )


def _correlation() -> Study:
    variants = []
    for n in (2, 3, 4):
        for kind, column in (("single", "Single correlation"), ("multi", "Multi-correlation")):
            variants.append(
                Variant(
                    f"{kind}_s{n}",
                    f"{n} stages / {column}",
                    (
                        f"model.num_stages={n}",
                        f"model.correlation={kind}",
                        # the paper removes deep supervision from both columns (fairness)
                        "model.loss.deep_supervision_weight=0.0",
                    ),
                    str(n),
                    column,
                )
            )
    return Study(
        "correlation",
        "Single vs multi-correlation",
        "Stages",
        tuple(variants),
        "cross-attention in every stage vs after the last only, 2-4 stages, α = 0 (paper Table VI)",
    )


def _fusion() -> Study:
    variants = []
    for n in (2, 3, 4):
        for kind, column in (("one_way", "Template → Search"), ("two_way", "Template ↔ Search")):
            variants.append(
                Variant(
                    f"{kind}_s{n}",
                    f"{n} stages / {column}",
                    (f"model.num_stages={n}", f"model.fusion={kind}"),
                    str(n),
                    column,
                )
            )
    return Study(
        "fusion",
        "One-way vs two-way fusion",
        "Stages",
        tuple(variants),
        "template kept intact vs an extra search -> template cross-attention, 2-4 stages "
        "(paper Table VII)",
    )


def _dense() -> Study:
    rows = (
        ("none", "No dense"),
        ("stages", "Stages only"),
        ("stages_localization", "Stages+Localization"),
    )
    return Study(
        "dense",
        "Dense connection",
        "Settings",
        tuple(Variant(f"dense_{k}", label, (f"model.dense={k}",), label) for k, label in rows),
        "dense connection none / stages only / stages + localization (paper Table VIII)",
    )


STUDIES: dict[str, Study] = {
    s.name: s for s in (_stages(), _alpha(), _correlation(), _fusion(), _dense())
}


def get_study(name: str) -> Study:
    if name not in STUDIES:
        raise ConfigError(f"unknown study {name!r} (known: {', '.join(STUDIES)})")
    return STUDIES[name]


def variant_config(
    base: ExperimentConfig, variant: Variant, seed_index: int, study_dir: str | Path
) -> ExperimentConfig:
    """The config of ``variant`` / seed ``seed_index``: base + the variant's overrides, seeds
    shifted by ``seed_index``, ``train.out_dir = study_dir/<variant>/seed<k>``, the study's
    shared crop cache (unless the base names one)."""
    study_dir = Path(study_dir)
    data = merge_overrides(to_dict(base), list(variant.overrides))
    data["train"]["seed"] = int(base.train.seed) + int(seed_index)
    data["tracker"]["seed"] = int(base.tracker.seed) + int(seed_index)
    data["train"]["out_dir"] = str(study_dir / variant.name / f"seed{seed_index}")
    if data["data"].get("cache_dir") is None:
        data["data"]["cache_dir"] = str(study_dir / "cache")
    try:
        return from_dict(ExperimentConfig, data)
    except ConfigError as exc:
        raise ConfigError(f"variant {variant.name}: {exc}") from None


# --------------------------------------------------------------------------- jobs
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
    from mcstn.model.checkpoints import load_network, with_test_time_fields
    from mcstn.training.resume import checkpoint_under_test

    cfg = job.config
    checkpoint = checkpoint_under_test(job.out_dir, cfg.train.test_checkpoint)
    model, ckpt_cfg = load_network(checkpoint, device)
    cfg.model = with_test_time_fields(ckpt_cfg.model, cfg.model)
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


# --------------------------------------------------------------------------- aggregation
def _stat(values: Sequence[float]) -> dict[str, Any]:
    n = len(values)
    if not n:
        return {"mean": None, "std": None, "n": 0, "values": []}
    mean = sum(values) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else 0.0
    return {"mean": mean, "std": std, "n": n, "values": list(values)}


def aggregate(
    study: Study,
    records: Sequence[dict[str, Any]],
    base: ExperimentConfig,
    seeds: int,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The content of ``results.json``: per variant its runs and mean / sample std over seeds
    of Success and Precision on each split, with the paper's (test) numbers."""
    variants = []
    for v in study.variants:
        runs = sorted((r for r in records if r["variant"] == v.name), key=lambda r: r["seed_index"])
        entry: dict[str, Any] = {
            "name": v.name,
            "label": v.label,
            "row": v.row,
            "column": v.column,
            "overrides": list(v.overrides),
            "paper": list(study.paper[v.name]) if v.name in study.paper else None,
            "runs": runs,
        }
        for split in SPLITS:
            done = [r[split] for r in runs if r.get(split)]
            entry[split] = {
                "success": _stat([d["success"] for d in done]),
                "precision": _stat([d["precision"] for d in done]),
                "frames": done[0]["frames"] if done else None,
            }
        variants.append(entry)
    return {
        "study": study.name,
        "title": study.title,
        "description": study.description,
        "row_header": study.row_header,
        "paper_table": paper.ABLATION_TABLES.get(study.name, ""),
        "dataset": base.data.dataset,
        "category": base.data.category,
        "splits": {s: getattr(base.data, f"{s}_split") for s in SPLITS},
        "iou_mode": base.eval.iou_mode,
        "seeds": seeds,
        "variants": variants,
        **(extra or {}),
    }


def write_outputs(results: dict[str, Any], study_dir: str | Path, plot: bool = True) -> dict:
    """results.json, table.txt / table.md / table.tex (and plot.png) in ``study_dir``."""
    from mcstn.evaluation.tables.ablation import ablation_tables, plot_ablation
    from mcstn.evaluation.tables.render import render

    study_dir = Path(study_dir)
    study_dir.mkdir(parents=True, exist_ok=True)
    tmp = study_dir / "results.json.tmp"
    tmp.write_text(json.dumps(results, indent=2, default=str))
    tmp.replace(study_dir / "results.json")
    tables = ablation_tables(results)
    paths = {"results": study_dir / "results.json"}
    for fmt, name in (("text", "table.txt"), ("markdown", "table.md"), ("latex", "table.tex")):
        (study_dir / name).write_text(render(tables, fmt))
        paths[fmt] = study_dir / name
    if plot:
        paths["plot"] = plot_ablation(results, study_dir / "plot.png")
    return paths


# --------------------------------------------------------------------------- runner
@dataclass
class StudyOutcome:
    results: dict[str, Any]
    records: list[dict[str, Any]]
    paths: dict[str, Path]
    failures: list[dict[str, Any]] = field(default_factory=list)

    def statuses(self) -> dict[str, str]:
        """``{"<variant>/seed<k>": status}``."""
        return {f"{r['variant']}/seed{r['seed_index']}": r["status"] for r in self.records}


def run_study(
    study: str | Study,
    base: ExperimentConfig,
    out_dir: str | Path,
    seeds: int = 1,
    workers: int = 1,
    device: str = "cpu",
    max_tracklets: int | None = None,
    on_step: Callable[[Job, int, float], None] | None = None,
    quiet: bool = False,
    extra: dict[str, Any] | None = None,
) -> StudyOutcome:
    """Run (or resume) every variant × seed of ``study`` and write the study's outputs.

    ``workers`` > 1 runs jobs in that many spawned processes (``on_step`` is then ignored).
    A failing job is recorded (status ``failed``) and the others still run; the outputs are
    written with what finished and the failures are returned (the CLI exits non-zero).
    KeyboardInterrupt stops at once; the next run resumes.
    """
    study = get_study(study) if isinstance(study, str) else study
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = plan_jobs(study, base, out_dir, seeds)
    save_config(base, out_dir / "base_config.yaml")
    meta = {"base_config": str(out_dir / "base_config.yaml"), **(extra or {})}
    records: dict[str, dict[str, Any]] = {}

    def done(job: Job, rec: dict[str, Any]) -> None:
        records[job.key] = rec
        results = aggregate(study, list(records.values()), base, seeds, meta)
        write_outputs(results, out_dir, plot=False)

    def failed(job: Job, exc: BaseException) -> None:
        msg = f"{type(exc).__name__}: {exc}"
        if not quiet:
            print(f"[{job.key}] failed: {msg}", file=sys.stderr, flush=True)
        done(job, job_record(job, "failed", msg))

    if workers <= 1:
        for job in jobs:
            try:
                done(job, run_job(job, device, max_tracklets, on_step, quiet))
            except (MCSTNError, RuntimeError, ValueError, OSError) as exc:
                failed(job, exc)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        pending = []
        for job in jobs:  # finished jobs need no process
            if is_finished(job.out_dir):
                done(job, run_job(job, device, max_tracklets, quiet=quiet))
            else:
                pending.append(job)
        pool = ProcessPoolExecutor(
            max_workers=min(workers, max(1, len(pending))), mp_context=mp.get_context("spawn")
        )
        try:
            futures = {
                pool.submit(
                    _worker,
                    {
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
                    },
                ): job
                for job in pending
            }
            for fut in as_completed(futures):
                job = futures[fut]
                try:
                    done(job, fut.result())
                except Exception as exc:  # noqa: BLE001 - a worker's error, reported per job
                    failed(job, exc)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    ordered = [records[j.key] for j in jobs if j.key in records]
    results = aggregate(study, ordered, base, seeds, meta)
    paths = write_outputs(results, out_dir, plot=True)
    failures = [r for r in ordered if r["status"] == "failed"]
    return StudyOutcome(results, ordered, paths, failures)


__all__ = [
    "STUDIES",
    "SPLITS",
    "Job",
    "Study",
    "StudyOutcome",
    "Variant",
    "aggregate",
    "evaluate_job",
    "get_study",
    "is_finished",
    "plan_jobs",
    "run_job",
    "run_study",
    "variant_config",
    "write_outputs",
]
