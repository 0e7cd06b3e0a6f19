"""``mcstn diagnose``: the zero-motion diagnostic (one tracking step on the template's own scan,
from the true box and from seeded displaced boxes) for the network and the non-learned
trackers, per class; a table and ``diagnose.json`` / ``cases.csv``."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mcstn.cli.common import (
    add_checkpoints_arg,
    add_config_args,
    add_device_arg,
    checkpoint_for_category,
    load_experiment_from_args,
    parse_checkpoints,
)
from mcstn.errors import ConfigError

DEFAULT_MAX_FRAMES = 4  # scans when neither --frames nor --max-frames is given


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "diagnose", help="zero-motion diagnostic: track in the template's own scan"
    )
    add_config_args(p, required=True)
    add_device_arg(p)
    add_checkpoints_arg(p, required=False, note="none: the non-learned trackers only")
    p.add_argument("--split", default="test", help="train / val / test / all or scenes 0,3-5")
    p.add_argument("--category", default=None, help="Car, Pedestrian, ... or all")
    p.add_argument("--frames", default=None, help="frame indices to test, e.g. 0,10,20,30")
    p.add_argument(
        "--max-frames",
        type=int,
        default=None,
        help=f"at most this many scans, evenly spread (default {DEFAULT_MAX_FRAMES} "
        "when --frames is not given)",
    )
    p.add_argument("--min-points", type=int, default=20, help="points inside the true box")
    p.add_argument("--offsets", type=int, default=2, help="displaced starts per object")
    p.add_argument(
        "--offset-sigma",
        default="0.5,0.5,0.1,5",
        help="std of the displacement: x,y,z in metres and yaw in degrees (box frame)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the displacements")
    p.add_argument("--no-baselines", action="store_true", help="the network only")
    p.add_argument(
        "--no-next-scan",
        action="store_true",
        help="skip the next-scan step (start on one scan, step once in the next from its true "
        "box; the network raw and with first-frame calibration)",
    )
    p.add_argument("--out", default="diagnose_out", help="output folder")
    p.set_defaults(func=run)


def parse_sigma(text: str) -> tuple[float, float, float, float]:
    """``"0.5,0.5,0.1,5"`` -> (0.5, 0.5, 0.1, 5.0); one value is used for x and y."""
    try:
        values = [float(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"--offset-sigma {text!r}: give numbers x,y,z,yaw") from None
    if len(values) == 1:
        values = [values[0], values[0], 0.0, 0.0]
    if len(values) != 4 or any(v < 0 for v in values):
        raise ConfigError(f"--offset-sigma {text!r}: give 1 or 4 non-negative numbers")
    return tuple(values)


def _methods(args, run_cfg, category: str, checkpoints: dict):
    """(the network (when a checkpoint covers ``category``) and the baselines by name, the
    checkpoint, the run's config with that network's model section)."""
    from mcstn.config import override_keys
    from mcstn.evaluation.diagnose import (
        CALIBRATED,
        NETWORK,
        TEST_TIME,
        baseline_boxes,
        network_boxes,
        tracker_boxes,
    )
    from mcstn.model.checkpoints import load_network, network_config_for_run
    from mcstn.tracking.baselines import baseline_trackers

    methods, source, cfg = {}, None, run_cfg
    if checkpoints:
        source = checkpoint_for_category(checkpoints, category, run_cfg.data.class_mapping)
        if source is None:
            raise ConfigError(f"no checkpoint given for category {category}")
        model, ckpt_cfg = load_network(source, args.device)
        keys = override_keys(args.overrides)
        cfg = network_config_for_run(ckpt_cfg, run_cfg, keys, str(source))

        def predict(cases, scans, model=model, calibrated=False):
            return network_boxes(model, cfg, cases, scans, args.device, calibrated)

        methods[NETWORK] = predict
        if not args.no_next_scan:  # test-time methods are measured on the next scan only
            methods[CALIBRATED] = lambda cases, scans: predict(cases, scans, calibrated=True)
            methods[TEST_TIME] = lambda cases, scans: tracker_boxes(
                model, cfg, cases, scans, args.device
            )
    if not args.no_baselines:
        for name, make in baseline_trackers().items():
            methods[name] = lambda cases, scans, make=make: baseline_boxes(
                make, cases, scans, cfg.tracker.seed
            )
    if not methods:
        raise ConfigError("nothing to diagnose: give --checkpoint or leave out --no-baselines")
    return methods, source, cfg


def run(args: argparse.Namespace) -> int:
    from mcstn.cli.eval_cmd import DATASET_CATEGORIES
    from mcstn.config import save_config
    from mcstn.data.registry import build_dataset
    from mcstn.evaluation.diagnose import DiagnosticOptions, diagnose_dataset, parse_index_list
    from mcstn.evaluation.diagnose_errors import format_diagnostic_table, write_case_rows

    t0 = time.perf_counter()
    cfg = run_cfg = load_experiment_from_args(args)
    checkpoints = parse_checkpoints(args.checkpoint)
    frames = parse_index_list(args.frames)
    options = DiagnosticOptions(
        frames=frames,
        max_frames=args.max_frames if args.max_frames or frames else DEFAULT_MAX_FRAMES,
        min_points=args.min_points,
        offsets=args.offsets,
        offset_sigma=parse_sigma(args.offset_sigma),
        seed=args.seed,
        next_scan=not args.no_next_scan,
    )
    category = args.category or cfg.data.category
    categories = DATASET_CATEGORIES[cfg.data.dataset] if category == "all" else [category]
    summary, rows, sources = {}, [], {}
    for cat in categories:
        dataset = build_dataset(cfg.data, args.split, cat)
        methods, sources[cat], cfg = _methods(args, run_cfg, cat, checkpoints)
        part, part_rows = diagnose_dataset(dataset, methods, options, cfg.eval.iou_mode)
        summary.update(part)
        rows.extend(part_rows)
        counts = part.get(cat, {})
        print(f"{cat}: {counts.get('objects', 0)} objects in {counts.get('scans', 0)} scans")
    title = (
        f"Zero-motion diagnostic: {cfg.data.dataset} {cfg.data.root}, split {args.split}, "
        f"IoU {cfg.eval.iou_mode}"
    )
    table = format_diagnostic_table(summary, title)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = {
        "meta": {
            "dataset": cfg.data.dataset,
            "root": cfg.data.root,
            "split": args.split,
            "categories": categories,
            "checkpoints": {c: str(s) for c, s in sources.items() if s is not None},
            "frames": frames,
            "max_frames": options.max_frames,
            "min_points": options.min_points,
            "offsets": options.offsets,
            "offset_sigma": list(options.offset_sigma),
            "seed": options.seed,
            "iou_mode": cfg.eval.iou_mode,
            "device": args.device,
        },
        "classes": summary,
        "table": table,
    }
    (out / "diagnose.json").write_text(json.dumps(report, indent=2, default=str))
    (out / "table.txt").write_text(table + "\n")
    write_case_rows(rows, out / "cases.csv")
    save_config(cfg, out / "config.yaml")  # the run's, with the (last class's) network
    print()
    print(table)
    print(
        f"wrote {out}/diagnose.json, table.txt, cases.csv, config.yaml "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    return 0
