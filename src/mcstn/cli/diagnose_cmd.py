"""``mcstn diagnose``: the zero-motion diagnostic (one tracking step on the template's own scan,
from the true box and from seeded displaced boxes) for the network and the non-learned
trackers, per class; a table and ``diagnose.json`` / ``cases.csv``.

On a dataset (``--config``) or on your own scans (``--scans DIR --box x,y,z,w,l,h,yaw``: the
object's box in the first scan; ``--labels FILE``, a track JSON / CSV of its boxes in later
scans, adds the next-scan step), through :class:`OwnScans`, a one-tracklet dataset."""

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
    add_config_args(p, required=False)
    own = p.add_argument_group("your own scans (instead of --config's dataset)")
    own.add_argument(
        "--scans",
        default=None,
        help="a folder of scans (one per frame, by name) or a recording, as mcstn track reads",
    )
    own.add_argument("--topic", default=None, help="PointCloud2 topic of a recording")
    own.add_argument(
        "--box", default=None, help="the object's box in the first scan: x,y,z,w,l,h,yaw"
    )
    own.add_argument(
        "--labels",
        default=None,
        metavar="FILE",
        help="the object's boxes in later scans (a track JSON / CSV: frame,x,y,z,w,l,h,yaw): "
        "the next-scan step steps from them (without: the first scan only)",
    )
    add_device_arg(p)
    add_checkpoints_arg(p, required=False, note="none: the non-learned trackers only")
    p.add_argument("--split", default="test", help="train / val / test / all or scenes 0,3-5")
    p.add_argument(
        "--category", default=None, help="Car, Pedestrian, ... or all (--scans: the class, Car)"
    )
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


class OwnScans:
    """A user's scans as a tracking dataset of one tracklet (scene = the source's name, track
    0): the frames whose box is known, the given first box and the labelled later ones."""

    name = "scans"

    def __init__(self, scans, box, category: str, labels: dict[int, list] | None = None):
        import numpy as np

        from mcstn.data.tracklets import Tracklet

        self.scans = scans
        known = {0: np.asarray(box, dtype=np.float64)}
        for frame, later in sorted((labels or {}).items()):
            if frame <= 0:
                continue
            if frame >= len(scans):
                raise ConfigError(
                    f"--labels: frame {frame}, but {scans.source} holds {len(scans)} scans"
                )
            known[frame] = np.asarray(later, dtype=np.float64)
        frames = sorted(known)
        boxes = [known[f] for f in frames]
        self.tracklets = [Tracklet("scans", Path(scans.source).name, 0, category, frames, boxes)]

    def load_points(self, tracklet, index: int):
        return self.scans[tracklet.frames[index]]

    def scan_time(self, tracklet, index: int) -> float | None:
        times = self.scans.timestamps
        return times[tracklet.frames[index]] if times else None


def own_scans_dataset(args: argparse.Namespace, category: str) -> OwnScans:
    """The :class:`OwnScans` of ``--scans``, ``--box`` and ``--labels``."""
    from mcstn.cli.track_targets import parse_box
    from mcstn.data.recordings import open_scans
    from mcstn.data.track_files import read_tracks

    if args.box is None:
        raise ConfigError("--scans needs --box x,y,z,w,l,h,yaw: the object's box in the first scan")
    labels = None
    if args.labels:
        series = read_tracks(args.labels)
        if len(series) != 1:
            raise ConfigError(
                f"--labels {args.labels}: {len(series)} objects; give the file of one object"
            )
        labels = {int(row["frame"]): row["box"] for row in series[0].rows}
    return OwnScans(open_scans(args.scans, args.topic), parse_box(args.box), category, labels)


def _run_config(args: argparse.Namespace, checkpoints: dict):
    """The run's config: ``--config``'s; with ``--scans`` and no ``--config``, the config
    stored with the checkpoint (as mcstn track runs it), else the defaults; ``--set`` on top."""
    from mcstn.config import load_experiment

    if args.config is not None:
        return load_experiment_from_args(args)
    if args.scans is None:
        raise ConfigError(
            "--config is needed (a dataset's config), or --scans DIR --box x,y,z,w,l,h,yaw "
            "for your own scans"
        )
    source = checkpoint_for_category(checkpoints, args.category or "Car", {})
    if source is None:
        return load_experiment(None, args.overrides)
    from mcstn.model.checkpoints import load_network

    return load_network(source, "cpu", args.overrides)[1]


def run(args: argparse.Namespace) -> int:
    from mcstn.cli.eval_cmd import DATASET_CATEGORIES
    from mcstn.config import save_config
    from mcstn.data.registry import build_dataset
    from mcstn.evaluation.diagnose import diagnose_dataset
    from mcstn.evaluation.diagnose_errors import format_diagnostic_table, write_case_rows

    t0 = time.perf_counter()
    if args.scans is None and (args.box or args.labels):
        raise ConfigError("--box and --labels go with --scans (your own scans)")
    checkpoints = parse_checkpoints(args.checkpoint)
    cfg = run_cfg = _run_config(args, checkpoints)
    options = _options(args)
    own = args.scans is not None
    if own:
        category = args.category or "Car"
        if category == "all":
            raise ConfigError("--scans follows one object: --category names its class")
        dataset = own_scans_dataset(args, category)
        if not args.labels:  # no later box to step from: the first scan only
            options.next_scan, args.no_next_scan = False, True
    else:
        category = args.category or cfg.data.category
    categories = DATASET_CATEGORIES[cfg.data.dataset] if category == "all" else [category]
    summary, rows, sources = {}, [], {}
    for cat in categories:
        if not own:
            dataset = build_dataset(cfg.data, args.split, cat)
        methods, sources[cat], cfg = _methods(args, run_cfg, cat, checkpoints)
        part, part_rows = diagnose_dataset(dataset, methods, options, cfg.eval.iou_mode)
        summary.update(part)
        rows.extend(part_rows)
        counts = part.get(cat, {})
        print(f"{cat}: {counts.get('objects', 0)} objects in {counts.get('scans', 0)} scans")
        if own and not counts.get("objects"):
            _explain_empty(dataset, options.min_points)
    if own:
        title = f"Zero-motion diagnostic: scans {args.scans}, IoU {cfg.eval.iou_mode}"
    else:
        title = (
            f"Zero-motion diagnostic: {cfg.data.dataset} {cfg.data.root}, split {args.split}, "
            f"IoU {cfg.eval.iou_mode}"
        )
    table = format_diagnostic_table(summary, title)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = _meta(args, cfg, options, dataset if own else None, categories, sources)
    report = {"meta": meta, "classes": summary, "table": table}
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


def _options(args: argparse.Namespace):
    """The diagnostic's options from the command line."""
    from mcstn.evaluation.diagnose import DiagnosticOptions, parse_index_list

    frames = parse_index_list(args.frames)
    return DiagnosticOptions(
        frames=frames,
        max_frames=args.max_frames if args.max_frames or frames else DEFAULT_MAX_FRAMES,
        min_points=args.min_points,
        offsets=args.offsets,
        offset_sigma=parse_sigma(args.offset_sigma),
        seed=args.seed,
        next_scan=not args.no_next_scan,
    )


def _meta(args, cfg, options, own_dataset, categories, sources) -> dict:
    """What ``diagnose.json`` says about the run (``own_dataset``: the user's scans, or None)."""
    own = own_dataset is not None
    return {
        "dataset": "scans" if own else cfg.data.dataset,
        "root": args.scans if own else cfg.data.root,
        "split": None if own else args.split,
        **(
            {"box": own_dataset.tracklets[0].boxes[0].tolist(), "labels": args.labels}
            if own
            else {}
        ),
        "categories": categories,
        "checkpoints": {c: str(s) for c, s in sources.items() if s is not None},
        "frames": options.frames,
        "max_frames": options.max_frames,
        "min_points": options.min_points,
        "offsets": options.offsets,
        "offset_sigma": list(options.offset_sigma),
        "seed": options.seed,
        "iou_mode": cfg.eval.iou_mode,
        "device": args.device,
    }


def _explain_empty(dataset: OwnScans, minimum: int) -> None:
    """Why no case was made from the user's box: the points it holds in each known scan."""
    from mcstn.geometry import points_in_box

    t = dataset.tracklets[0]
    counts = [
        int(points_in_box(dataset.load_points(t, i)[:, :3], t.boxes[i]).sum())
        for i in range(len(t.frames))
    ]
    shown = ", ".join(f"scan {f}: {c}" for f, c in zip(t.frames, counts))
    print(
        f"      the box holds fewer than --min-points {minimum} scan points ({shown}); check "
        "its frame and order (x,y,z,w,l,h,yaw) or lower --min-points"
    )
