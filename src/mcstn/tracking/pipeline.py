"""The test-time step as one pipeline (design §3.2), over a batch of objects.

:class:`Pipeline` is built once from the config: the network and the ordered list of enabled
stages (:mod:`mcstn.tracking.stages`). ``start`` begins objects on their first scans;
``step`` takes each a scan further: one step context per object (the frames elapsed, computed
once), one batched forward pass for the objects the network follows, every stage's adjustment
in order, then the frame's final box committed once to every stage and to the motion history.
:class:`~mcstn.tracking.tracker.Tracker` is a batch of one; the lockstep evaluator and the
diagnostic call the same code, so batch size never changes a result.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import torch

from mcstn.config import ExperimentConfig, TrackerConfig
from mcstn.geometry import box_offset
from mcstn.tracking.motion import (
    ego_motion_since_last,
    elapsed_frames,
    jump_reference,
    motion_deviation,
    search_reference,
    still_centre,
    still_heading,
    velocity_per_frame,
    world_prediction,
    world_velocity,
)
from mcstn.tracking.network import NetworkRunner
from mcstn.tracking.result import TrackResult
from mcstn.tracking.stages import enabled_stages
from mcstn.tracking.stages.base import NETWORK, PREVIOUS, Candidate, FirstScan, StepContext
from mcstn.tracking.state import (
    StepInputs,
    TrackState,
    advance,
    check_points,
    check_pose,
    start_state,
    step_inputs,
)
from mcstn.tracking.streams import ObjectStreams


class Pipeline:
    """The network and the enabled stages of ``tracker`` (default ``cfg.tracker``)."""

    def __init__(
        self,
        model: torch.nn.Module,
        cfg: ExperimentConfig,
        device: str | torch.device = "cpu",
        tracker: TrackerConfig | None = None,
    ) -> None:
        self.cfg = cfg
        self.tracker = tracker or cfg.tracker
        self.network = NetworkRunner(model, cfg, self.tracker, device)
        self.settings = self.network.settings
        self.stage_types = enabled_stages(self.tracker)
        # whether the step reads the scans' sensor poses (callers may skip finding them): a
        # stage does, or the jump checks predict in the world frame (§3.11); and whether the
        # hold runs (where a still object stands is then worked out)
        world = self.tracker.jump_prediction.frame == "world"
        self.uses_poses = any(
            world or stage.reads_poses(self.tracker) for stage in self.stage_types
        )
        self.holds = any(stage.name == "hold" for stage in self.stage_types)
        # wall seconds by part: "network" (the steps' forward passes; calibration's at init
        # count in "calibration.start"), "inputs" (crops and samples),
        # "<stage>.start" (at init) and "<stage>" (adjust and commit), "record" (the rest)
        self.seconds: dict[str, float] = {}

    def _count(self, part: str, start: float) -> None:
        self.seconds[part] = self.seconds.get(part, 0.0) + time.perf_counter() - start

    def start(
        self,
        scans: Sequence[np.ndarray],
        boxes: Sequence[np.ndarray],
        seeds: Sequence,
        timestamps: Sequence[float | None] | None = None,
        poses: Sequence[np.ndarray | None] | None = None,
    ) -> list[TrackState]:
        """Begin one object per (first scan (N, >=3), given box (7,), seed); ``seeds``: what
        ``numpy.random.default_rng`` takes (a Generator is used as it is); ``poses``: each first
        scan's sensor pose (4, 4), None where unknown (design §3.11)."""
        times = timestamps if timestamps is not None else [None] * len(scans)
        poses = poses if poses is not None else [None] * len(scans)
        return [self._start_one(*row) for row in zip(scans, boxes, seeds, times, poses)]

    def _start_one(self, points, box, seed, timestamp, pose) -> TrackState:
        points = check_points(points)
        streams = ObjectStreams(seed)
        state = start_state(points, box, self.settings, streams.network, timestamp, pose)
        state.streams = streams
        state.clamp_generator = streams.torch_generator("clamp")
        first = FirstScan(
            points, state.first_box, state, self.cfg, self.tracker, self.settings, self.network
        )
        for stage_type in self.stage_types:
            began = time.perf_counter()
            stage = stage_type.start(first)
            self._count(f"{stage_type.name}.start", began)
            if stage is None:
                continue
            if stage.replaces_network:  # the object's only stage
                state.stages, state.network_follows = [stage], False
                break
            state.stages.append(stage)
        return state

    def step(
        self,
        states: Sequence[TrackState],
        scans: Sequence[np.ndarray],
        timestamps: Sequence[float | None] | None = None,
        map_objects: Callable = map,
        poses: Sequence[np.ndarray | None] | None = None,
    ) -> list[TrackResult]:
        """Every object one scan further: its result (final box, score, lost, ...).
        ``map_objects(fn, *columns)``: how the per-object work is mapped (threads may run it;
        each object owns its state and streams, so results do not depend on it); ``poses``:
        each scan's sensor pose (4, 4), None where unknown (design §3.11)."""
        times = timestamps if timestamps is not None else [None] * len(states)
        poses = [check_pose(p) for p in (poses if poses is not None else [None] * len(states))]
        scans = [check_points(scan) for scan in scans]
        contexts = list(map(self._context, states, scans, times, poses))
        by_network = [k for k, state in enumerate(states) if state.network_follows]
        candidates: list = [None] * len(states)
        if by_network:
            chosen = [states[k] for k in by_network]
            columns = ([scans[k] for k in by_network], [contexts[k] for k in by_network])
            began = time.perf_counter()
            inputs = list(map_objects(self._inputs, chosen, *columns))
            self._count("inputs", began)
            began = time.perf_counter()
            boxes, scores, views = self.network.predict_views(
                inputs, [s.head for s in chosen], [s.clamp_generator for s in chosen]
            )
            self._count("network", began)
            views = views or [None] * len(inputs)
            for k, step, box, score, each in zip(by_network, inputs, boxes, scores, views):
                candidates[k] = self._network_candidate(step, box, float(score), each)
                contexts[k] = replace(contexts[k], window=step.window)
        for k, state in enumerate(states):
            if candidates[k] is None:
                candidates[k] = _previous_candidate(state)
        return list(map_objects(self._finish, states, candidates, contexts))

    def _context(self, state: TrackState, points, timestamp, pose) -> StepContext:
        interval = self.tracker.frame_interval_s
        elapsed = elapsed_frames(state, timestamp, interval)
        velocity = velocity_per_frame(state, interval)
        jump, hold = self.tracker.jump_prediction, self.tracker.hold
        still = None
        if self.holds:  # an object still in the world is expected where it stands
            still = still_centre(
                state, pose, hold.window, hold.min_boxes, hold.still_m, hold.centre == "first"
            )
        still_yaw = None
        if still is not None and hold.yaw_rad > 0 and hold.centre == "first":
            still_yaw = still_heading(state, pose)
        expected = still
        if expected is None and jump.frame == "world":
            expected = world_prediction(state, pose, elapsed, interval)
        if expected is None:
            expected = jump_reference(
                state, elapsed, velocity, interval, jump.alpha, jump.beta, jump.window
            )
        registration = self.tracker.registration
        moving = None
        if registration.enabled and registration.lost_motion == "world":
            moving = world_velocity(state, pose, registration.lost_window)
        return StepContext(
            points=points,
            window=None,
            timestamp=timestamp,
            elapsed=elapsed,
            velocity=velocity,
            previous_box=state.previous_box,
            expected_centre=expected,
            pose=pose,
            ego_motion=ego_motion_since_last(state, pose),
            still_centre=still,
            still_yaw=still_yaw,
            world_velocity=moving,
        )

    def _inputs(self, state: TrackState, points, context: StepContext) -> StepInputs:
        reference = search_reference(state, context.elapsed, context.velocity)
        return step_inputs(
            state, points, reference, self.settings, self.cfg.model, self.tracker.min_points
        )

    def _network_candidate(self, step: StepInputs, box, score: float, views) -> Candidate:
        box = np.asarray(box, dtype=np.float64)
        return Candidate(
            box=box,
            score=score,
            source=NETWORK,
            source_lost=score < self.tracker.lost.min_score,
            search_points=step.search_count,
            no_points=step.no_points,
            view_offsets=None if views is None else box_offset(views, box),
        )

    def _finish(self, state: TrackState, candidate: Candidate, context: StepContext):
        """Every stage's adjustment in order, the final box, the lost evidence, the commit."""
        for stage in state.stages:
            began = time.perf_counter()
            candidate = stage.adjust(candidate, context)
            self._count(stage.name, began)
        began = time.perf_counter()
        final = np.array(candidate.box, dtype=np.float64)
        final[3:6] = state.first_box[3:6]
        deviation = motion_deviation(state, final, context.elapsed, context.velocity)
        reason = _lost_reason(candidate, deviation > self.tracker.lost.max_deviation_m)
        self._count("record", began)
        for stage in state.stages:
            began = time.perf_counter()
            stage.commit(final, context)
            self._count(stage.name, began)
        began = time.perf_counter()
        advance(
            state,
            context.points,
            final,
            self.settings,
            context.window,
            context.timestamp,
            context.pose,
        )
        self._count("record", began)
        return TrackResult(
            state.previous_box.copy(),
            candidate.score,
            candidate.search_points,
            bool(reason),
            candidate.no_points,
            candidate.source,
            reason,
        )


def restart_from(state: TrackState, box: np.ndarray) -> None:
    """Take ``box`` (7,) as the object's last box, its stages too (a displaced start; the
    templates and the history stay)."""
    state.previous_box = np.asarray(box, dtype=np.float64).copy()
    for stage in state.stages:
        stage.restart_from(box)


def _lost_reason(candidate: Candidate, jumped: bool) -> str:
    """Why the frame is lost (design §3.4): the first cause that holds, "" when none does."""
    if candidate.no_points:
        return "no_points"
    if candidate.source_lost:
        return "low_score" if candidate.source == NETWORK else f"{candidate.source}_lost"
    return "jump" if jumped else ""


def _previous_candidate(state: TrackState) -> Candidate:
    """The candidate of an object no network answered: its last box (a stage answers)."""
    return Candidate(state.previous_box.copy(), 0.0, PREVIOUS, True, 0, True)
