"""Where one forward pass goes: each part of the network against its own FLOP floor.

``python benchmarks/parts.py [--batch B] [--device cuda] [--threads N] [--rounds K] [--cold]
[--out FILE]`` times, on the inputs of the ``make bench`` model row (``example_inputs``: the
default config, a dense car-sized blob):

- the parts of ``MCSTN.forward`` in order: pillar encoder (both clouds), Siamese transformer
  backbone, BEV encoder, head neck, head outputs, each on the previous part's real output;
- the whole forward, and what it spends between the parts (whole − Σ parts);
- the backbone on 8 search and 4 template tokens: its cost that does not scale with the
  tokens (operator dispatch, thread hand-off), a lower bound on the backbone at any size.

Each row gives its FLOPs, its time (the best over rounds of a block median; the rows alternate
block by block so a slow moment of the machine hits all of them alike), its floor at the
matrix-multiply rate measured in the same run, the ratio to the floor and its share of the
whole forward. ``--cold`` adds each part after its caches are flushed (a 16 MiB buffer
written just before the call, the buffer's own time subtracted), as in a forward, where the
other parts evict a part's weights and activations. ``--out`` also writes the table as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from floor_rate import matmul_rate  # noqa: E402
from machine import machine_info, prepare_process  # noqa: E402
from timing import best_block_medians  # noqa: E402

from mcstn.config import ExperimentConfig  # noqa: E402
from mcstn.model import MCSTN  # noqa: E402
from mcstn.model.flops import example_inputs, flop_counter  # noqa: E402
from mcstn.model.pillars import Pillars  # noqa: E402


def count(fn) -> int:
    """FLOPs of one call of ``fn`` (``flop_counter``: matmuls and convolutions)."""
    with flop_counter() as counter:
        fn()
    return counter.get_total_flops()


def few_tokens(model: MCSTN, search: int, template: int, batch: int, device) -> tuple:
    """(search, template) Pillars with ``search`` and ``template`` tokens per sample."""
    dim, cells = model.cfg.feature_dim, model.cfg.grid_size**2

    def pillars(tokens: int) -> Pillars:
        offsets = torch.arange(batch, device=device)[:, None] * cells
        grid = torch.arange(tokens, device=device)[None, :].expand(batch, tokens)
        return Pillars(
            torch.randn(batch, tokens, dim, device=device),
            torch.ones(batch, tokens, dtype=torch.bool, device=device),
            grid + offsets,
        )

    return pillars(search), pillars(template)


def part_calls(model: MCSTN, batch: int, device) -> dict:
    """Name → zero-argument call of each part, each fed the previous part's output."""
    template, search = example_inputs(model.cfg, batch, device)
    encoder, backbone, bev, head = model.encoder, model.backbone, model.bev, model.head
    t, s = encoder.forward_pair(template, None, search, None)
    features = backbone(s, t)[-1]
    canvas = bev(features, s.cells)
    neck = head.neck(canvas)
    small_s, small_t = few_tokens(model, 8, 4, batch, device)
    return {
        "pillar encoder": lambda: encoder.forward_pair(template, None, search, None),
        "backbone": lambda: backbone(s, t),
        "BEV encoder": lambda: bev(features, s.cells),
        "head neck": lambda: head.neck(canvas),
        "head outputs": lambda: head.outputs(neck),
        "whole forward": lambda: model(template, search),
        "backbone, 8 + 4 tokens": lambda: backbone(small_s, small_t),
    }


PARTS = ("pillar encoder", "backbone", "BEV encoder", "head neck", "head outputs")


FLUSH_BYTES = 16 * 2**20  # more than this CPU's L2 (2 MiB per core) and the model's weights


def with_cold_caches(calls: dict, device) -> dict:
    """Each part after a flush of the caches, plus the flush alone (to subtract)."""
    buffer = torch.zeros(FLUSH_BYTES // 4, device=device)

    def flush():
        buffer.add_(1.0)

    def cold(fn):
        def call():
            flush()
            fn()

        return call

    return {**{f"{name}, cold": cold(calls[name]) for name in PARTS}, "cache flush": flush}


def measure(model: MCSTN, batch: int, rate: float, rounds: int, device, cold: bool = False) -> dict:
    """Per row: FLOPs, seconds (best block median), floor seconds, ratio, share of the whole;
    ``cold``: also each part after a cache flush (flush time subtracted)."""
    with torch.inference_mode():
        calls = part_calls(model, batch, device)
        flops = {name: count(fn) for name, fn in calls.items()}
        timed_calls = {**calls, **with_cold_caches(calls, device)} if cold else calls
        calls_per_block = max(3, 60 // batch)
        seconds = best_block_medians(timed_calls, rounds, calls_per_block, 3, device)
    if cold:
        flush = seconds.pop("cache flush")
        for name in PARTS:
            seconds[f"{name}, cold"] -= flush
            flops[f"{name}, cold"] = flops[name]
    rows = {}
    whole = seconds["whole forward"]
    for name in seconds:
        rows[name] = {
            "flops": flops[name],
            "seconds": seconds[name],
            "floor_seconds": flops[name] / rate,
            "share": seconds[name] / whole,
        }
    between = whole - sum(seconds[name] for name in PARTS)
    rows["between the parts"] = {"flops": 0, "seconds": between, "floor_seconds": 0.0}
    rows["between the parts"]["share"] = between / whole
    return rows


def format_rows(rows: dict, batch: int, rate: float) -> str:
    lines = [
        f"forward parts, batch {batch} (ms per call; floor at {rate / 1e9:.0f} GFLOP/s)",
        f"   {'part':24s} {'MFLOP':>8s} {'ms':>8s} {'floor':>8s} {'x floor':>8s} {'share':>6s}",
    ]
    for name, row in rows.items():
        floor = row["floor_seconds"]
        ratio = f"{row['seconds'] / floor:8.2f}" if floor > 0 else f"{'':8s}"
        lines.append(
            f"   {name:24s} {row['flops'] / 1e6:8.1f} {1000 * row['seconds']:8.3f}"
            f" {1000 * floor:8.3f} {ratio} {100 * row['share']:5.1f}%"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--batch", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--cold", action="store_true", help="also each part with cold caches")
    parser.add_argument("--out", default=None, help="also write the rows as JSON here")
    args = parser.parse_args(argv)
    device = prepare_process(parser, args)  # as the CLI and make bench run
    info = machine_info(device)
    print(f"{info['cpu']}, {info['threads']} threads, torch {info['torch']}, device {device}")
    torch.manual_seed(0)
    model = MCSTN(ExperimentConfig().model).to(device).eval()
    rate = matmul_rate(device)["rate"]
    rows = measure(model, args.batch, rate, args.rounds, device, args.cold)
    print(format_rows(rows, args.batch, rate))
    if args.out:
        report = {"machine": info, "batch": args.batch, "rate": rate, "rows": rows}
        Path(args.out).write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
