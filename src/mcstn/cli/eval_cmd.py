"""``mcstn eval``: one-pass evaluation of a checkpoint on a dataset split (design §7)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from mcstn.cli.common import (
    add_checkpoints_arg,
    add_config_args,
    add_device_arg,
    checkpoint_for_category,
    load_experiment_from_args,
    parse_checkpoints,
)
from mcstn.errors import ConfigError

if TYPE_CHECKING:
    from mcstn.config import ExperimentConfig

# the classes "--category all" evaluates, per dataset
DATASET_CATEGORIES = {
    "kitti": ["Car", "Pedestrian", "Van", "Cyclist"],
    "nuscenes": ["car", "pedestrian", "truck", "bicycle"],
    "waymo": ["vehicle", "pedestrian"],
}


def register(subparsers) -> None:
    p = subparsers.add_parser("eval", help="evaluate a checkpoint (Success / Precision)")
    add_config_args(p, required=True)
    add_device_arg(p)
    add_checkpoints_arg(p, required=True)
    p.add_argument("--split", default="test", help="train / val / test / all")
    p.add_argument("--category", default=None, help="Car, Pedestrian, Van, Cyclist or all")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--max-tracklets", type=int, default=None)
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument(
        "--baselines",
        action="store_true",
        help="also track the same tracklets with every non-learned tracker (previous box, "
        "Kalman, registration) and compare them in one table",
    )
    p.add_argument(
        "--rerun", metavar="FILE.rrd", default=None, help="also write a Rerun recording ([viz])"
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=1,
        metavar="N",
        help="evaluate with N point-sampling seeds (tracker.seed, +1, ...): one folder "
        "seed_<s>/ each, and mean ± std per class and Mean in seeds.txt / seeds.json",
    )
    p.set_defaults(func=run)


def run_seeds(args: argparse.Namespace) -> int:
    """``--seeds N``: the single-seed evaluation once per seed, then mean ± std."""
    from mcstn.evaluation.results import EvaluationResult
    from mcstn.evaluation.seeds import SeedStatistics, seed_list, write_seed_statistics

    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    base = load_experiment_from_args(args).tracker.seed
    seeds, out, results, code = seed_list(base, args.seeds), Path(args.out), [], 0
    for seed in seeds:
        print(f"--- sampling seed {seed}")
        one = argparse.Namespace(**vars(args))
        one.seeds, one.out = 1, str(out / f"seed_{seed}")
        one.overrides = [*args.overrides, f"tracker.seed={seed}"]
        code = run(one)
        if code:
            return code
        results.append(EvaluationResult.from_json(Path(one.out) / "result.json"))
    stats = SeedStatistics.from_results(results, seeds)
    write_seed_statistics(stats, out, title=f"MCSTN, {args.split}")
    print(stats.table(title=f"MCSTN, {args.split}, over seeds"))
    print(f"wrote {out / 'seeds.txt'}")
    return code


@dataclass
class CategoryRuns:
    """What the per-class loop of one evaluation produced."""

    cfg: ExperimentConfig  # the run's config with the last class's network (written out)
    results: list = field(default_factory=list)  # EvaluationResult per class
    baselines: dict = field(default_factory=dict)  # baseline name -> per-class results
    dataset: object = None  # the last class's dataset (KITTI result files)


def evaluate_categories(args: argparse.Namespace, run_cfg: ExperimentConfig) -> CategoryRuns:
    """Track every class of ``--category`` with its checkpoint (and the baselines)."""
    from mcstn.config import override_keys
    from mcstn.data.registry import build_dataset
    from mcstn.evaluation.runner import evaluate_tracking, select_tracklets
    from mcstn.model.checkpoints import load_network, network_config_for_run

    checkpoints = parse_checkpoints(args.checkpoint)
    category = args.category or run_cfg.data.category
    categories = DATASET_CATEGORIES[run_cfg.data.dataset] if category == "all" else [category]
    runs = CategoryRuns(run_cfg)
    for cat in categories:
        model_category = run_cfg.data.class_mapping.get(cat, cat)
        source = checkpoint_for_category(checkpoints, cat, run_cfg.data.class_mapping)
        if source is None:
            raise ConfigError(f"no checkpoint given for category {cat}")
        model, ckpt_cfg = load_network(source, args.device)
        keys = override_keys(args.overrides)
        runs.cfg = cfg = network_config_for_run(ckpt_cfg, run_cfg, keys, str(source))
        runs.dataset = dataset = build_dataset(cfg.data, args.split, cat)
        print(
            f"{cat}: {len(dataset.tracklets)} tracklets, "
            f"{sum(len(t) for t in dataset.tracklets)} frames ({args.split}), model {source}"
        )
        tracklets = select_tracklets(dataset, args.max_tracklets)
        meta = {"checkpoint": str(source), "model_category": model_category}
        result = evaluate_tracking(
            model,
            dataset,
            cfg,
            args.device,
            tracklets=tracklets,
            progress=not args.quiet,
            meta=meta,
        )
        if cfg.data.dataset != "kitti":
            result.notes.append(f"class mapping: {cat} -> KITTI-trained {model_category} model")
        if hasattr(dataset, "difficulties"):  # Waymo LiDAR-SOT easy / medium / hard
            result.meta["difficulties"] = dataset.difficulties()
        runs.results.append(result)
        if result.meta.get("interrupted"):
            break
        if args.baselines:
            for name, part in run_baselines(dataset, cfg, tracklets, not args.quiet).items():
                runs.baselines.setdefault(name, []).append(part)
    return runs


def merged_result(args: argparse.Namespace, runs: CategoryRuns):
    """One result over every class, with the run's meta (data, split, checkpoints, fps)."""
    from mcstn.evaluation.results import EvaluationResult

    cfg, results = runs.cfg, runs.results
    merged = EvaluationResult.merged(results)
    merged.meta.update(
        {
            "dataset": cfg.data.dataset,
            "root": cfg.data.root,
            "split": args.split,
            "checkpoints": {
                str(k or "*"): v for k, v in parse_checkpoints(args.checkpoint).items()
            },
            "fps": [r.meta.get("fps") for r in results],
            "interrupted": any(r.meta.get("interrupted") for r in results),
        }
    )
    difficulties = {k: v for r in results for k, v in r.meta.get("difficulties", {}).items()}
    if difficulties:
        merged.meta["difficulties"] = difficulties
    return merged


def run(args: argparse.Namespace) -> int:
    if getattr(args, "seeds", 1) != 1:
        return run_seeds(args)
    from mcstn.evaluation.outputs import write_evaluation
    from mcstn.evaluation.tables.comparison import format_comparison_table

    run_cfg = load_experiment_from_args(args)
    if args.rerun:
        from mcstn.viz.rerun import import_rerun

        import_rerun()  # fail before evaluating when rerun-sdk is missing
    runs = evaluate_categories(args, run_cfg)
    cfg, merged = runs.cfg, merged_result(args, runs)
    baseline_results = {name: merge_parts(parts) for name, parts in runs.baselines.items()}
    title = f"{cfg.data.dataset} {args.split} ({cfg.data.root})"
    out = write_evaluation(merged, Path(args.out), cfg, baseline_results, title=title)
    if cfg.data.dataset == "kitti":
        from mcstn.data.kitti_results import write_kitti_results

        write_kitti_results(merged, runs.dataset, out / "kitti_results")
    print(merged.table(title=f"{cfg.data.dataset} {args.split}", method_name="MCSTN"))
    print(merged.table(mode="legacy" if cfg.eval.iou_mode == "exact" else "exact"))
    print(f"frames/s: {', '.join(f'{f:.1f}' for f in merged.meta['fps'])}")
    if baseline_results:
        print()
        print(format_comparison_table({"MCSTN": merged, **baseline_results}, title=title))
        rates = {name: r.meta.get("fps") for name, r in baseline_results.items()}
        print("baseline frames/s: " + ", ".join(f"{n} {f:.0f}" for n, f in rates.items()))
    print(f"wrote {out}")
    if args.rerun:
        from mcstn.viz.rerun import write_evaluation_recording

        write_evaluation_recording(
            args.rerun, {"MCSTN": merged, **baseline_results}, cfg, args.split
        )
    if merged.meta["interrupted"]:
        print("evaluation was interrupted: the files hold the tracklets finished before it")
        return 130
    return 0


def run_baselines(dataset, cfg, tracklets, progress: bool = True) -> dict:
    """Every non-learned tracker on ``tracklets``: name -> EvaluationResult."""
    from mcstn.evaluation.runner import evaluate_baseline
    from mcstn.tracking.baselines import baseline_trackers

    return {
        name: evaluate_baseline(make, name, dataset, cfg, tracklets, progress)
        for name, make in baseline_trackers().items()
    }


def merge_parts(parts: list):
    """One result from per-category results; ``meta["fps"]`` = all frames / all seconds."""
    from mcstn.evaluation.results import EvaluationResult

    merged = EvaluationResult.merged(parts)
    seconds = sum(p.num_frames() / p.meta["fps"] for p in parts if p.meta.get("fps"))
    merged.meta["fps"] = merged.num_frames() / seconds if seconds else 0.0
    return merged
