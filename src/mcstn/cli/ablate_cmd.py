"""``mcstn ablate``: train and evaluate every variant of one of the paper's ablation studies."""

from __future__ import annotations

import argparse
import sys

from mcstn.cli.common import add_overrides_arg, add_threads_arg


def register(subparsers) -> None:
    from mcstn.experiments.ablation import STUDIES

    p = subparsers.add_parser(
        "ablate",
        help="run an ablation study of the paper (design §5)",
        description=(
            "Train every variant of a study, evaluate each on the val and test splits and "
            "write DIR/results.json, DIR/table.{txt,md,tex} (paper layout, next to the paper's "
            "numbers) and DIR/plot.png. Runs go to DIR/<variant>/seed<k>/. Re-running the "
            "same command resumes: finished runs are skipped, half-trained ones continue from "
            "their last.pt. Studies: "
            + "; ".join(f"{s.name}: {s.description}" for s in STUDIES.values())
        ),
    )
    p.add_argument("--study", required=True, choices=sorted(STUDIES))
    p.add_argument(
        "--base-config", "--config", dest="config", required=True, help="base YAML config"
    )
    add_overrides_arg(p, help="override a base config value for every variant (repeatable)")
    p.add_argument("--out", required=True, help="study folder")
    p.add_argument("--seeds", type=int, default=1, help="seeds per variant (mean ± std)")
    p.add_argument("--workers", type=int, default=1, help="variants trained in parallel")
    p.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, ...")
    add_threads_arg(p)
    p.add_argument(
        "--max-tracklets", type=int, default=None, help="evaluate at most this many tracklets"
    )
    p.add_argument("--dry-run", action="store_true", help="list the runs and their configs only")
    p.add_argument("--quiet", action="store_true", help="no training log on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mcstn.config import load_experiment, to_dict
    from mcstn.evaluation.tables.ablation import ablation_tables
    from mcstn.experiments.ablation import get_study, is_finished, plan_jobs, run_study

    study = get_study(args.study)
    base = load_experiment(args.config, args.overrides)
    if args.dry_run:
        for job in plan_jobs(study, base, args.out, args.seeds):
            state = "finished" if is_finished(job.out_dir) else "to run"
            m = to_dict(job.config.model)
            print(
                f"{job.key}: {state}; {' '.join(job.variant.overrides)}; num_stages "
                f"{m['num_stages']} correlation {m['correlation']} fusion {m['fusion']} "
                f"dense {m['dense']} alpha {m['loss']['deep_supervision_weight']} "
                f"seed {job.config.train.seed} -> {job.out_dir}"
            )
        return 0
    outcome = run_study(
        study,
        base,
        args.out,
        seeds=args.seeds,
        workers=args.workers,
        device=args.device,
        max_tracklets=args.max_tracklets,
        quiet=args.quiet,
        extra={"command": " ".join(sys.argv), "config": args.config, "overrides": args.overrides},
    )
    counts: dict[str, int] = {}
    for status in outcome.statuses().values():
        counts[status] = counts.get(status, 0) + 1
    print(ablation_tables(outcome.results)[0].text())
    print(f"runs: {', '.join(f'{n} {s}' for s, n in counts.items())}")
    print(f"wrote {', '.join(str(p) for p in outcome.paths.values())}")
    if outcome.failures:
        for r in outcome.failures:
            print(f"failed: {r['variant']}/seed{r['seed_index']}: {r['error']}", file=sys.stderr)
        return 1
    return 0
