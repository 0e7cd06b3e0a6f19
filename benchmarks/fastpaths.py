"""Before/after of the inference fast paths, measured in one process, interleaved.

``python benchmarks/fastpaths.py [--device cuda] [--threads N] [--blocks K]`` times the
network three ways on the same weights and inputs, alternating the variants block by block so
that a slow moment of the machine hits all of them alike, and prints the best block median per
variant (ms):

- ``plain``: every fast path off (``fused_inference(False)``), full forward: BatchNorm as
  separate ops, ConvTranspose2d, three output heads, two encoder passes;
- ``fused``: the eval fast paths on (folded BatchNorm, matmul deconvolution, merged output
  heads, one joint encoder pass, cached stacked attention weights), full forward;
- ``tracking``: ``fused`` plus ``forward_peak`` (offset and z at the heatmap peak only), the
  call the Tracker makes.

Inputs: a real search region (the Tracker's crop of a 120k-point synthetic scan), the dense
random input of ``make bench`` (B = 1) and a batch of 32 of it (ms per frame). Then the first
BEV conv from the pillars against the dense conv, by pillar count (where the sparse form pays).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import prepare_process  # noqa: E402
from timing import best_block_medians  # noqa: E402
from workload import realistic_scan, tracking_inputs  # noqa: E402

from mcstn.config import ExperimentConfig  # noqa: E402
from mcstn.model import MCSTN  # noqa: E402
from mcstn.model.fastpath import fused_inference  # noqa: E402
from mcstn.model.flops import example_inputs  # noqa: E402


def interleaved(variants: dict, calls: int, blocks: int, device="cpu") -> dict[str, float]:
    """Best block median (ms) per variant under inference mode; blocks alternate between the
    variants (``best_block_medians``)."""
    with torch.inference_mode():
        best = best_block_medians(variants, blocks, calls, 3, torch.device(device))
    return {name: 1000 * seconds for name, seconds in best.items()}


def sparse_crossover(model: MCSTN, blocks: int, batches=(1, 32), device="cpu") -> None:
    """The first BEV conv from the pillars (``sparse_conv_bn_relu``) against the dense conv of
    the scattered canvas, at several pillar counts per sample, for one sample and a batch
    (per-frame times)."""
    from mcstn.model.bev import scatter_to_bev, sparse_conv_bn_relu

    cfg, block = model.cfg, model.bev.convs[0]
    g, c = cfg.grid_size, cfg.feature_dim
    print(f"{'batch':>5s} {'pillars':>8s} {'sparse':>8s} {'dense':>8s}  (first BEV conv, ms/frame)")
    generator = torch.Generator().manual_seed(0)
    for batch in batches:
        for pillars in (128, 256, 384, 512, 640, 768, 896):
            cells = torch.stack(
                [
                    torch.randperm(g * g, generator=generator)[:pillars].sort().values + b * g * g
                    for b in range(batch)
                ]
            )  # (batch, pillars) flat canvas cells
            features = torch.randn(batch, pillars, c, generator=generator).to(device)
            cells = cells.to(device)

            def dense(features=features, cells=cells):
                canvas = scatter_to_bev(features, cells, g)
                block(canvas.contiguous(memory_format=torch.channels_last))

            result = interleaved(
                {
                    "sparse": lambda f=features, k=cells: sparse_conv_bn_relu(
                        f, k, block, g, model.bev._sparse_kernel
                    ),
                    "dense": dense,
                },
                20 if batch == 1 else 2,
                blocks,
                device,
            )
            row = f"{result['sparse'] / batch:8.3f} {result['dense'] / batch:8.3f}"
            print(f"{batch:5d} {pillars:8d} {row}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--blocks", type=int, default=8)
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)  # as the CLI and make bench run
    cfg = ExperimentConfig()
    torch.manual_seed(0)
    model = MCSTN(cfg.model).to(device).eval()
    rng = np.random.default_rng(0)
    box = np.array([12.0, 2.0, -0.98, 1.6, 3.9, 1.5, 0.3])
    scans = [realistic_scan(rng, box + [0.5 * i, 0, 0, 0, 0, 0, 0]) for i in range(2)]
    boxes = [box + [0.5 * i, 0, 0, 0, 0, 0, 0] for i in range(2)]
    cases = {
        "real search region (B=1)": (tracking_inputs(cfg, scans, boxes, device), 1, 20),
        "dense random input (B=1)": (example_inputs(cfg.model, 1, device), 1, 20),
        "dense random input (B=32, per frame)": (example_inputs(cfg.model, 32, device), 32, 2),
    }
    threads = torch.get_num_threads()
    print(f"torch {torch.__version__}, {threads} threads, device {device}; best block median, ms")
    print(f"{'input':38s} {'plain':>8s} {'fused':>8s} {'tracking':>8s}")
    for name, (inputs, batch, calls) in cases.items():

        def plain(inputs=inputs):
            with fused_inference(False):
                model(*inputs)

        result = interleaved(
            {
                "plain": plain,
                "fused": lambda inputs=inputs: model(*inputs),
                "tracking": lambda inputs=inputs: model.forward_peak(*inputs),
            },
            calls,
            args.blocks,
            device,
        )
        row = " ".join(f"{result[k] / batch:8.2f}" for k in ("plain", "fused", "tracking"))
        print(f"{name:38s} {row}")
    sparse_crossover(model, args.blocks, device=device)
    return 0


if __name__ == "__main__":
    sys.exit(main())
