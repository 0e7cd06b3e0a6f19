"""A whole study: every (variant, seed) run in turn or in spawned processes, a failing run
recorded and the others still run, the study's outputs rewritten after every run."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcstn.config import ExperimentConfig, save_config
from mcstn.errors import MCSTNError
from mcstn.experiments.ablation.jobs import (
    Job,
    _worker,
    is_finished,
    job_record,
    plan_jobs,
    run_job,
    worker_payload,
)
from mcstn.experiments.ablation.results import aggregate, write_outputs
from mcstn.experiments.ablation.studies import Study, get_study


@dataclass
class StudyOutcome:
    results: dict[str, Any]
    records: list[dict[str, Any]]
    paths: dict[str, Path]
    failures: list[dict[str, Any]] = field(default_factory=list)

    def statuses(self) -> dict[str, str]:
        """``{"<variant>/seed<k>": status}``."""
        return {f"{r['variant']}/seed{r['seed_index']}": r["status"] for r in self.records}


@dataclass
class _Records:
    """The records of the runs so far; each new one rewrites ``results.json`` and the tables
    in ``out_dir`` (no plot), so an interrupted study leaves what it had finished."""

    study: Study
    base: ExperimentConfig
    seeds: int
    meta: dict[str, Any]
    out_dir: Path
    quiet: bool
    by_key: dict[str, dict[str, Any]] = field(default_factory=dict)

    def done(self, job: Job, rec: dict[str, Any]) -> None:
        self.by_key[job.key] = rec
        records = list(self.by_key.values())
        results = aggregate(self.study, records, self.base, self.seeds, self.meta)
        write_outputs(results, self.out_dir, plot=False)

    def failed(self, job: Job, exc: BaseException) -> None:
        msg = f"{type(exc).__name__}: {exc}"
        if not self.quiet:
            print(f"[{job.key}] failed: {msg}", file=sys.stderr, flush=True)
        self.done(job, job_record(job, "failed", msg))


def _run_in_turn(
    jobs: list[Job],
    records: _Records,
    device: str,
    max_tracklets: int | None,
    on_step: Callable[[Job, int, float], None] | None,
    quiet: bool,
) -> None:
    """Every job in this process, in order."""
    for job in jobs:
        try:
            records.done(job, run_job(job, device, max_tracklets, on_step, quiet))
        except (MCSTNError, RuntimeError, ValueError, OSError) as exc:
            records.failed(job, exc)


def _run_in_processes(
    jobs: list[Job],
    records: _Records,
    workers: int,
    device: str,
    max_tracklets: int | None,
    quiet: bool,
) -> None:
    """The unfinished jobs in up to ``workers`` spawned processes (finished ones need none);
    KeyboardInterrupt cancels the pending ones at once."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pending = []
    for job in jobs:  # finished jobs need no process
        if is_finished(job.out_dir):
            records.done(job, run_job(job, device, max_tracklets, quiet=quiet))
        else:
            pending.append(job)
    pool = ProcessPoolExecutor(
        max_workers=min(workers, max(1, len(pending))), mp_context=mp.get_context("spawn")
    )
    try:
        futures = {
            pool.submit(_worker, worker_payload(job, device, max_tracklets, quiet, workers)): job
            for job in pending
        }
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                records.done(job, fut.result())
            except Exception as exc:  # noqa: BLE001 - a worker's error, reported per job
                records.failed(job, exc)
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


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
    records = _Records(study, base, seeds, meta, out_dir, quiet)
    if workers <= 1:
        _run_in_turn(jobs, records, device, max_tracklets, on_step, quiet)
    else:
        _run_in_processes(jobs, records, workers, device, max_tracklets, quiet)
    ordered = [records.by_key[j.key] for j in jobs if j.key in records.by_key]
    results = aggregate(study, ordered, base, seeds, meta)
    paths = write_outputs(results, out_dir, plot=True)
    failures = [r for r in ordered if r["status"] == "failed"]
    return StudyOutcome(results, ordered, paths, failures)
