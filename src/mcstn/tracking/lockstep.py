"""Many tracklets tracked in lockstep: one batched forward pass per step for all active
tracklets, refilling free slots as tracklets end. Results equal one-at-a-time tracking:
both run the same pipeline (:mod:`mcstn.tracking.pipeline`), each tracklet has its own random
streams, and the network treats samples independently in eval mode."""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import torch

from mcstn.config import ExperimentConfig
from mcstn.model.compiled import compile_network
from mcstn.progress import Progress
from mcstn.tracking.pipeline import Pipeline
from mcstn.tracking.state import TrackState, check_points


def tracklet_seed(seed: int, tracklet_id: str) -> np.random.Generator:
    """The generator of one tracklet: a function of the seed and the tracklet's id only."""
    return np.random.default_rng([seed, zlib.crc32(str(tracklet_id).encode())])


@dataclass
class TrackletRun:
    """Predictions for one tracklet (frame 0 = the given first box)."""

    tracklet: object  # mcstn.data.tracklets.Tracklet
    boxes: list[np.ndarray] = field(default_factory=list)  # (7,) each, sensor frame
    scores: list[float] = field(default_factory=list)
    search_points: list[int] = field(default_factory=list)
    no_points: list[bool] = field(default_factory=list)
    missing_scan: list[bool] = field(default_factory=list)

    def add(self, box, score, search_points, no_points, missing) -> None:
        self.boxes.append(np.asarray(box, dtype=np.float64))
        self.scores.append(float(score))
        self.search_points.append(int(search_points))
        self.no_points.append(bool(no_points))
        self.missing_scan.append(bool(missing))

    @property
    def complete(self) -> bool:
        return len(self.boxes) == len(self.tracklet.frames)


@dataclass
class LockstepOutcome:
    runs: list[TrackletRun]  # complete runs only
    interrupted: bool = False
    frames: int = 0
    seconds: float = 0.0  # wall time of the whole run
    network_seconds: float = 0.0  # of which in the batched network calls (lockstep only)

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0


def scan_time(dataset, tracklet, index: int) -> float | None:
    """The time (seconds) of ``tracklet``'s ``index``-th scan where the dataset records it
    (an optional ``scan_time(tracklet, index)`` method), else None: the nominal rate."""
    timer = getattr(dataset, "scan_time", None)
    return None if timer is None else timer(tracklet, index)


def scan_pose(dataset, tracklet, index: int) -> np.ndarray | None:
    """The sensor pose (4, 4) of ``tracklet``'s ``index``-th scan where the dataset has one
    (an optional ``scan_pose(tracklet, index)`` method, design §3.11), else None."""
    poser = getattr(dataset, "scan_pose", None)
    return None if poser is None else poser(tracklet, index)


def _load(dataset, tracklet, index: int) -> tuple[np.ndarray, bool]:
    points = dataset.load_points(tracklet, index)
    points = check_points(points) if len(points) else np.zeros((0, 3), np.float32)
    return points, len(points) == 0


class _LockstepSteps:
    """The per-step work of :func:`track_lockstep`: starting a tracklet, and one batched step
    of all active tracklets through the pipeline (crops in threads, one forward pass)."""

    def __init__(self, model, cfg: ExperimentConfig, dataset, device, workers, crop_threads):
        self.cfg, self.dataset = cfg, dataset
        self.pipeline = Pipeline(model, cfg, device)
        self.pool = ThreadPoolExecutor(workers) if workers and workers > 0 else None
        self.crop_pool = ThreadPoolExecutor(crop_threads) if crop_threads > 1 else None

    @property
    def network_seconds(self) -> float:
        return self.pipeline.seconds.get("network", 0.0)

    def close(self) -> None:
        for executor in (self.pool, self.crop_pool):
            if executor is not None:
                executor.shutdown(wait=False, cancel_futures=True)

    def start(self, tracklet) -> tuple[TrackletRun, TrackState]:
        """Frame 0: the given box (the stages start on the first scan)."""
        cfg, run = self.cfg, TrackletRun(tracklet)
        points, missing = _load(self.dataset, tracklet, 0)
        seed = tracklet_seed(cfg.tracker.seed, tracklet.id)
        when = scan_time(self.dataset, tracklet, 0)
        pose = self._pose(tracklet, 0)
        state = self.pipeline.start([points], [tracklet.boxes[0]], [seed], [when], [pose])[0]
        run.add(tracklet.boxes[0], 1.0, 0, False, missing)
        return run, state

    def _pose(self, tracklet, index: int) -> np.ndarray | None:
        """The scan's sensor pose where a stage reads poses (none is looked for otherwise)."""
        return scan_pose(self.dataset, tracklet, index) if self.pipeline.uses_poses else None

    def _load_many(self, items: Iterable[tuple]) -> list[tuple[np.ndarray, bool]]:
        jobs = [(self.dataset, t, i) for t, i in items]
        if self.pool is None:
            return [_load(*job) for job in jobs]
        return list(self.pool.map(lambda job: _load(*job), jobs))

    def _per_tracklet(self, fn, *columns) -> list:
        """``fn`` over the active tracklets (numpy crops release the GIL: threads overlap)."""
        if self.crop_pool is None or len(columns[0]) < 2:
            return list(map(fn, *columns))
        return list(self.crop_pool.map(fn, *columns))

    def step(self, active: list[tuple[TrackletRun, TrackState]]) -> None:
        """One frame further for every active tracklet (one pipeline step of all of them)."""
        loaded = self._load_many((run.tracklet, len(run.boxes)) for run, _ in active)
        states = [state for _, state in active]
        scans = [scan for scan, _ in loaded]
        times = [scan_time(self.dataset, run.tracklet, len(run.boxes)) for run, _ in active]
        poses = [self._pose(run.tracklet, len(run.boxes)) for run, _ in active]
        results = self.pipeline.step(states, scans, times, self._per_tracklet, poses)
        for (run, _), (_, missing), result in zip(active, loaded, results):
            run.add(result.box, result.score, result.search_points, result.no_points, missing)


def track_lockstep(
    model: torch.nn.Module,
    cfg: ExperimentConfig,
    dataset,
    tracklets: Sequence,
    device: str | torch.device = "cpu",
    batch_size: int | None = None,
    workers: int | None = None,
    progress: bool = True,
    crop_threads: int | None = None,
) -> LockstepOutcome:
    """Track every tracklet from its first GT box; ``batch_size`` tracklets per forward pass.

    ``workers`` threads load scans; ``crop_threads`` threads crop and sample the active
    tracklets between forward passes (default ``cfg.eval.crop_threads``; None: torch's
    intra-op thread count, the cores the forward pass uses and the crops leave idle). Each
    tracklet owns its state and random generator, so threads do not change results."""
    import time

    device = torch.device(device)
    model = model.to(device).eval()
    if cfg.tracker.compile:
        model = compile_network(model)
    batch_size = batch_size or cfg.eval.batch_size
    workers = cfg.eval.workers if workers is None else workers
    crop_threads = cfg.eval.crop_threads if crop_threads is None else crop_threads
    crop_threads = torch.get_num_threads() if crop_threads is None else crop_threads
    steps = _LockstepSteps(model, cfg, dataset, device, workers, crop_threads)
    queue = list(tracklets)[::-1]  # pop() from the end keeps the given order
    active: list[tuple[TrackletRun, TrackState]] = []
    done: list[TrackletRun] = []
    bar = Progress(
        sum(len(t.frames) for t in tracklets), "tracking", unit="frames", enabled=progress
    )
    start, interrupted = time.perf_counter(), False
    try:
        while queue or active:
            while queue and len(active) < batch_size:
                run, state = steps.start(queue.pop())
                bar.update(1)
                (done.append(run) if run.complete else active.append((run, state)))
            if not active:
                continue
            steps.step(active)
            bar.update(len(active))
            done.extend(run for run, _ in active if run.complete)
            active = [(run, state) for run, state in active if not run.complete]
    except KeyboardInterrupt:
        interrupted = True
    finally:
        steps.close()
        bar.close()
    seconds = time.perf_counter() - start
    frames = sum(len(r.boxes) for r in done)
    return LockstepOutcome(done, interrupted, frames, seconds, steps.network_seconds)


def track_sequential(
    make_tracker: Callable[[], object],
    cfg: ExperimentConfig,
    dataset,
    tracklets: Sequence,
    progress: bool = True,
    description: str = "tracking",
    group_size: int | None = None,
) -> LockstepOutcome:
    """Track each tracklet with its own tracker made by ``make_tracker`` (any object with
    ``init(points, box, seed)`` and ``track(points) -> TrackResult``: the MCSTN
    :class:`Tracker` or a baseline; on a dataset with scan times (:func:`scan_time`) its
    ``init`` and ``track`` also take the ``timestamp``). ``group_size`` tracklets (default
    ``cfg.eval.batch_size``) advance frame by frame together, so tracklets of one scene read
    each scan once through the reader's scan cache; trackers are independent, so results do
    not depend on it. Runs come back in the given order."""
    import time

    group_size = max(int(group_size or cfg.eval.batch_size), 1)
    order = {id(t): k for k, t in enumerate(tracklets)}
    total = sum(len(t.frames) for t in tracklets)
    bar = Progress(total, description, unit="frames", enabled=progress)
    queue = list(tracklets)[::-1]  # pop() from the end keeps the given order
    active: list[tuple[TrackletRun, object]] = []
    done: list[TrackletRun] = []
    interrupted, start = False, time.perf_counter()
    try:
        while queue or active:
            while queue and len(active) < group_size:
                tracklet = queue.pop()
                tracker, run = make_tracker(), TrackletRun(tracklet)
                points, missing = _load(dataset, tracklet, 0)
                seed = tracklet_seed(cfg.tracker.seed, tracklet.id)
                when = scan_time(dataset, tracklet, 0)
                timed = {} if when is None else {"timestamp": when}  # MCSTN: the motion prior
                tracker.init(points, tracklet.boxes[0], seed=seed, **timed)
                run.add(tracklet.boxes[0], 1.0, 0, False, missing)
                bar.update(1)
                (done.append(run) if run.complete else active.append((run, tracker)))
            still_active = []
            for run, tracker in active:
                points, missing = _load(dataset, run.tracklet, len(run.boxes))
                when = scan_time(dataset, run.tracklet, len(run.boxes))
                result = tracker.track(points, *(() if when is None else (when,)))
                run.add(result.box, result.score, result.search_points, result.no_points, missing)
                (done.append(run) if run.complete else still_active.append((run, tracker)))
            bar.update(len(active))
            active = still_active
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    seconds = time.perf_counter() - start
    done.sort(key=lambda run: order[id(run.tracklet)])
    return LockstepOutcome(done, interrupted, sum(len(r.boxes) for r in done), seconds)
