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

Modules: :mod:`.studies` (the studies and their variants' configs), :mod:`.jobs` (one run:
planning, resuming, training, evaluating, its record), :mod:`.results` (mean / std over seeds,
``results.json`` and the tables), :mod:`.runner` (:func:`run_study`, in turn or in processes).
"""

from mcstn.experiments.ablation.jobs import (
    SPLITS,
    Job,
    evaluate_job,
    is_finished,
    plan_jobs,
    run_job,
)
from mcstn.experiments.ablation.results import aggregate, write_outputs
from mcstn.experiments.ablation.runner import StudyOutcome, run_study
from mcstn.experiments.ablation.studies import (
    STUDIES,
    Study,
    Variant,
    get_study,
    variant_config,
)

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
