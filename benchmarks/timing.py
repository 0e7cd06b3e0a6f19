"""Timed calls (seconds, synced on CUDA): plain, best block medians of alternating variants,
blocks paired with a re-measured floor rate so a ratio does not drift with the machine, and
trackers taking turns tracklet by tracklet.
"""

from __future__ import annotations

import statistics
import time

import torch


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed(fn, runs: int, warmup: int, device: torch.device) -> list[float]:
    """Seconds per call of ``fn`` over ``runs`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    sync(device)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        sync(device)
        times.append(time.perf_counter() - start)
    return times


def best_block_medians(
    variants: dict, blocks: int, calls: int, warmup: int = 1, device="cpu"
) -> dict:
    """Per variant: the best (min) over ``blocks`` of the median of ``calls`` timed calls
    (``timed``, which syncs on CUDA), in seconds. Blocks alternate between the variants, so a
    slow moment of the machine hits all of them alike."""
    device = torch.device(device)
    medians: dict[str, list[float]] = {name: [] for name in variants}
    for fn in variants.values():
        timed(fn, 0, warmup, device)
    for _ in range(blocks):
        for name, fn in variants.items():
            medians[name].append(statistics.median(timed(fn, calls, 0, device)))
    return {name: min(values) for name, values in medians.items()}


def paired_with_rate(fn, flops: float, probe, blocks: int, per_block: int, device):
    """Time ``fn`` in ``blocks`` blocks, each right after a ``probe`` of the floor rate.
    → (all call times, per block: block median / (flops / rate just measured)). The ratio of
    two figures measured within the same second does not move with the machine's drift, as
    a median over minutes against the best rate of another minute does."""
    times, ratios = [], []
    for _ in range(blocks):
        rate = probe()
        block = timed(fn, per_block, 0, device)
        times += block
        ratios.append(statistics.median(block) / (flops / rate))
    return times, ratios


def paired_runs(fn, flops: float, probe, runs: int, device):
    """``paired_with_rate`` over ``runs`` calls in 8 blocks (1 block below 8 runs)."""
    blocks = 8 if runs >= 8 else 1
    return paired_with_rate(fn, flops, probe, blocks, runs // blocks, device)


def tracklet_seconds(tracker, tracklet, frames) -> tuple[float, float]:
    """Wall and CPU seconds (``time.process_time``) of ``tracker.track`` over every frame of
    ``tracklet`` after the first (``frames``: its scans), after ``init`` on the first."""
    tracker.init(frames[0], tracklet.boxes[0], seed=0)
    wall = cpu = 0.0
    for points in frames[1:]:
        wall_start, cpu_start = time.perf_counter(), time.process_time()
        tracker.track(points)
        wall += time.perf_counter() - wall_start
        cpu += time.process_time() - cpu_start
    return wall, cpu


def turns(names: list[str], tracklets, flip: bool):
    """(tracklet, name) in the order variants take turns: every name on each tracklet, the
    order reversed every other tracklet (and, with ``flip``, the other way round)."""
    for index, tracklet in enumerate(tracklets):
        for name in names if (index % 2 == 0) != flip else names[::-1]:
            yield tracklet, name


def tracking_round(trackers: dict, tracklets, scans: dict, flip: bool) -> dict[str, tuple]:
    """One round of ``trackers`` (by name) taking turns tracklet by tracklet, the order
    reversed every other tracklet (and, with ``flip``, the other way round): each tracker's
    mean (wall, CPU) milliseconds per step after init."""
    seconds = {name: [0.0, 0.0] for name in trackers}
    for tracklet, name in turns(list(trackers), tracklets, flip):
        wall, cpu = tracklet_seconds(trackers[name], tracklet, scans[tracklet.id])
        seconds[name][0] += wall
        seconds[name][1] += cpu
    steps = sum(len(scans[t.id]) - 1 for t in tracklets)
    return {name: (1e3 * wall / steps, 1e3 * cpu / steps) for name, (wall, cpu) in seconds.items()}
