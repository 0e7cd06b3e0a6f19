"""``mcstn export``: write a trained network as ONNX (optional extra ``onnx``)."""

from __future__ import annotations

import argparse

from mcstn.cli.common import add_threads_arg


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "export",
        help="export a network to ONNX",
        description="Export a checkpoint (or a shipped model name) to ONNX with dynamic point, "
        "pillar and batch axes. The pillar assignment runs before the graph "
        "(mcstn.export.onnx.pillar_inputs); see docs in mcstn/export/onnx.py.",
    )
    parser.add_argument("--checkpoint", required=True, help="checkpoint, weights file or name")
    parser.add_argument("--onnx", required=True, help="output .onnx path")
    parser.add_argument("--device", default="cpu", help="device to load the weights on")
    add_threads_arg(parser)
    parser.add_argument("--opset", type=int, default=None, help="ONNX opset (default 18)")
    parser.add_argument(
        "--no-check", action="store_true", help="skip the onnxruntime vs PyTorch comparison"
    )
    parser.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    import torch

    from mcstn.export.onnx import (
        OPSET,
        OnnxNetwork,
        export_onnx,
        max_abs_difference,
    )
    from mcstn.model.checkpoints import load_network
    from mcstn.model.flops import example_inputs

    model, cfg = load_network(args.checkpoint, args.device)
    path = export_onnx(model, args.onnx, opset=args.opset or OPSET)
    print(f"wrote {path} (opset {args.opset or OPSET}, dynamic points/pillars/batch)")
    if not args.no_check:
        net = OnnxNetwork(path, cfg.model)
        template, search = example_inputs(cfg.model, 2, "cpu", seed=1)
        with torch.no_grad():
            ref = model.cpu().eval()(template, search)[-1]
        diff = max_abs_difference(ref, net(template, search)[-1])
        print(f"onnxruntime vs PyTorch: max abs difference {diff:.2e}")
    return 0
