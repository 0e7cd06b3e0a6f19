"""Many tracklets tracked in lockstep: one batched forward pass per step for all active
tracklets, refilling free slots as tracklets end. Results equal one-at-a-time tracking
because each tracklet has its own random generator and the network treats samples
independently in eval mode."""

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
from mcstn.tracking.registration_beside import registration_step
from mcstn.tracking.state import TrackState, check_points, crop_settings, start_state, step_inputs
from mcstn.tracking.tracker import finish_step, predict_boxes, start_methods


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


def _load(dataset, tracklet, index: int) -> tuple[np.ndarray, bool]:
    points = dataset.load_points(tracklet, index)
    points = check_points(points) if len(points) else np.zeros((0, 3), np.float32)
    return points, len(points) == 0


class _LockstepSteps:
    """The per-step work of :func:`track_lockstep`: starting a tracklet, and one batched step
    of all active tracklets (crops in threads, one forward pass, results recorded)."""

    def __init__(self, model, cfg: ExperimentConfig, dataset, device, workers, crop_threads):
        self.model, self.cfg, self.dataset, self.device = model, cfg, dataset, device
        self.settings = crop_settings(cfg.tracker, cfg.model)
        self.clamp_generator = torch.Generator().manual_seed(int(cfg.tracker.seed))
        self.pool = ThreadPoolExecutor(workers) if workers and workers > 0 else None
        self.crop_pool = ThreadPoolExecutor(crop_threads) if crop_threads > 1 else None
        self.network_seconds = 0.0

    def close(self) -> None:
        for executor in (self.pool, self.crop_pool):
            if executor is not None:
                executor.shutdown(wait=False, cancel_futures=True)

    def start(self, tracklet) -> tuple[TrackletRun, TrackState]:
        """Frame 0: the given box (calibrated on the first scan when configured)."""
        cfg, run = self.cfg, TrackletRun(tracklet)
        points, missing = _load(self.dataset, tracklet, 0)
        rng = tracklet_seed(cfg.tracker.seed, tracklet.id)
        state = start_state(points, tracklet.boxes[0], self.settings, rng)
        start_methods(state, points, self.model, cfg, cfg.tracker, self.settings, self.device)
        run.add(tracklet.boxes[0], 1.0, 0, False, missing)
        return run, state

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

    def _crop(self, state, scan):
        cfg = self.cfg
        return step_inputs(state, scan, self.settings, cfg.model, cfg.tracker.min_points)

    def _finish(self, state, scan, step, box, score):
        return finish_step(state, scan, step, box, float(score), self.cfg.tracker, self.settings)

    def step(self, active: list[tuple[TrackletRun, TrackState]]) -> None:
        """One frame further for every active tracklet: one batched forward pass for those
        the network follows, a registration step for the others."""
        cfg = self.cfg
        loaded = self._load_many((run.tracklet, len(run.boxes)) for run, _ in active)
        by_network = [k for k, (_, state) in enumerate(active) if state.network_follows]
        results = [None] * len(active)
        for k, ((_, state), (scan, _)) in enumerate(zip(active, loaded)):
            if not state.network_follows:  # registration alone (design §3.6)
                results[k] = registration_step(state, scan, cfg.tracker, self.settings)
        if by_network:
            network_results = self._network_step(
                [active[k] for k in by_network], [loaded[k] for k in by_network]
            )
            for k, result in zip(by_network, network_results):
                results[k] = result
        for (run, _), (_, missing), result in zip(active, loaded, results):
            run.add(result.box, result.score, result.search_points, result.no_points, missing)

    def _network_step(self, active, loaded) -> list:
        """The batched network step of the tracklets the network follows."""
        import time

        cfg = self.cfg
        states = [state for _, state in active]
        scans = [scan for scan, _ in loaded]
        inputs = self._per_tracklet(self._crop, states, scans)
        network_start = time.perf_counter()
        heads = [state.head for state in states]  # first-frame adapted heads, or None
        boxes, scores = predict_boxes(
            self.model,
            cfg.model,
            inputs,
            self.device,
            cfg.tracker.precision,
            self.clamp_generator,
            heads,
        )
        self.network_seconds += time.perf_counter() - network_start
        return self._per_tracklet(self._finish, states, scans, inputs, list(boxes), list(scores))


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
    :class:`Tracker` or a baseline). ``group_size`` tracklets (default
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
                tracker.init(points, tracklet.boxes[0], seed=seed)
                run.add(tracklet.boxes[0], 1.0, 0, False, missing)
                bar.update(1)
                (done.append(run) if run.complete else active.append((run, tracker)))
            still_active = []
            for run, tracker in active:
                points, missing = _load(dataset, run.tracklet, len(run.boxes))
                result = tracker.track(points)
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
