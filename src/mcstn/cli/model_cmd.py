"""``mcstn model``: inspect the network (layer table, parameter count, FLOPs, named configs)
and list the shipped weights."""

from __future__ import annotations

import argparse

from mcstn.cli.common import add_config_args, add_device_arg, load_experiment_from_args


def register(subparsers) -> None:
    parser = subparsers.add_parser("model", help="inspect the network")
    sub = parser.add_subparsers(dest="model_command", metavar="ACTION")

    p = sub.add_parser("summary", help="layer table with parameter counts and FLOPs")
    add_config_args(p)
    add_device_arg(p)
    p.add_argument("--name", help="a registered model name instead of the config's model section")
    p.add_argument("--depth", type=int, default=3, help="module nesting shown (default 3)")
    p.add_argument("--batch-size", type=int, default=1, help="batch of the counted forward")
    p.add_argument("--no-flops", action="store_true", help="skip the FLOP count")
    p.set_defaults(func=_summary)

    p = sub.add_parser("list", help="registered model names")
    p.set_defaults(func=_list)

    p = sub.add_parser("weights", help="the weights shipped in the package (--checkpoint NAME)")
    p.set_defaults(func=_weights)

    parser.set_defaults(func=lambda args: _help(parser))


def _help(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _summary(args: argparse.Namespace) -> int:
    import torch

    from mcstn.model import create_model, summary

    if args.name:
        model = create_model(args.name)
    else:
        model = create_model(load_experiment_from_args(args).model)
    model = model.to(torch.device(args.device))
    cfg = model.cfg
    print(
        f"model {cfg.name}: {cfg.num_stages} stage(s), {cfg.correlation} correlation, "
        f"{cfg.fusion} fusion, dense={cfg.dense}, template={cfg.template_update}"
    )
    print(summary(model, depth=args.depth, flops=not args.no_flops, batch_size=args.batch_size))
    return 0


def _list(args: argparse.Namespace) -> int:
    from mcstn.model import list_models
    from mcstn.model.registry import _REGISTRY

    for name in list_models():
        doc = (_REGISTRY[name].__doc__ or "").strip().splitlines()
        print(f"{name:<24} {doc[0] if doc else ''}")
    return 0


def _weights(args: argparse.Namespace) -> int:
    from mcstn.model.checkpoints import pretrained_models

    models = pretrained_models()
    print(f"{'name':<24} {'class':<12} {'epoch':>5}  {'val Success':>11}  file")
    notes = []
    for name, entry in sorted(models.items()):
        best = entry.get("best_val")
        best_text = f"{best:.1f}" if isinstance(best, int | float) else "-"
        print(
            f"{name:<24} {entry.get('category', '-'):<12} {entry.get('epoch', '-'):>5}  "
            f"{best_text:>11}  {entry.get('file', '-')}"
        )
        notes.append(f"  {name}: {validation_set(name)}")
    print(
        "val Success: the best validation Success of training (one-pass, 0-100), at the epoch "
        "shown, which chose the weights; measured on the checkpoint's validation split:"
    )
    print("\n".join(notes))
    print("  (simulated scans: not a KITTI or real-LiDAR result; MODEL_CARD.md has the rest)")
    print("use one with --checkpoint NAME (mcstn track, eval, diagnose, export)")
    return 0


def validation_set(name: str) -> str:
    """What a shipped checkpoint's validation Success was measured on, from its stored
    config: dataset, split, root, class, the tracklet cap and the IoU mode."""
    from mcstn.model.checkpoints import config_from_checkpoint, load_checkpoint, resolve_source

    try:
        path = resolve_source(name)
        cfg = config_from_checkpoint(load_checkpoint(path), str(path))
    except Exception as exc:  # a listing must not fail on one unreadable file
        return f"unknown ({type(exc).__name__}: {exc})"
    data, cap = cfg.data, getattr(cfg.train, "val_tracklets", None)
    scenes = "scenes" if data.dataset == "kitti" else "split"
    tracklets = f"up to {cap} {data.category} tracklets" if cap else f"every {data.category}"
    return (
        f"{tracklets} of {data.dataset} {scenes} {data.val_split} of {data.root} "
        f"(3D IoU {cfg.eval.iou_mode})"
    )
