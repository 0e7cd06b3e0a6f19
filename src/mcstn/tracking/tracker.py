"""The MCSTN tracker: one object followed frame by frame, or many in lockstep (one forward
pass per step for all of them). Boxes are (x, y, z, w, l, h, yaw) in the sensor frame."""

from __future__ import annotations

import numpy as np
import torch

from mcstn.config import ExperimentConfig, ModelConfig, TrackerConfig
from mcstn.errors import TrackerInputError
from mcstn.geometry import apply_offset
from mcstn.hardware import resolve_precision
from mcstn.model.compiled import compile_network
from mcstn.tracking.adaptation import adapt_head, eager_network
from mcstn.tracking.calibration import calibration_inputs, fit_calibration, start_offsets
from mcstn.tracking.climb import limit_climb
from mcstn.tracking.heads import peaks_with_heads
from mcstn.tracking.refinement import start_refinement
from mcstn.tracking.registration_beside import (
    choose_beside_network,
    registration_step,
    start_registration,
)
from mcstn.tracking.result import TrackResult
from mcstn.tracking.state import (
    StepInputs,
    TrackState,
    advance,
    check_points,
    crop_settings,
    fewer_points_in_box,
    frames_since,
    motion_deviation,
    start_state,
    step_inputs,
)


def predict_boxes(
    model: torch.nn.Module,
    model_cfg: ModelConfig,
    inputs: list[StepInputs],
    device: torch.device,
    precision: str = "fp32",
    generator: torch.Generator | None = None,
    heads: list | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One batched forward pass: new boxes (B, 7) and scores (B,) for B step inputs.
    ``precision="bf16"`` runs the network under bfloat16 autocast (decoding stays float32)
    where the hardware computes bf16 natively, float32 elsewhere (:mod:`mcstn.hardware`);
    ``"bf16-force"`` runs bf16 anyway. ``generator`` (CPU) draws the noise of
    ``legacy_clamp``. ``heads`` (B,): each input's own V2B head (first-frame adaptation) or
    None for the shared one; the BEV canvases are computed batched either way."""
    from mcstn.model import decode_peak, decode_predictions

    device = torch.device(device)
    bf16 = resolve_precision(precision, device) == "bf16"
    template = torch.from_numpy(np.stack([s.template for s in inputs])).to(device)
    search = torch.from_numpy(np.stack([s.search for s in inputs])).to(device)
    autocast = torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16)
    forward_peak = getattr(model, "forward_peak", None)  # MCSTN; other networks: full maps
    own_heads = heads is not None and any(head is not None for head in heads)
    with torch.inference_mode():
        with autocast:
            if own_heads:
                predictions = peaks_with_heads(eager_network(model), template, search, heads)
            elif forward_peak:
                predictions = forward_peak(template, search)
            else:
                predictions = model(template, search)[-1]
        head = {k: v.float() if v.is_floating_point() else v for k, v in predictions.items()}
        decode = decode_peak if forward_peak else decode_predictions
        references = np.stack([s.reference_box for s in inputs])
        sizes = torch.from_numpy(references[:, 3:6])  # (B, 3) w, l, h metres
        offsets, scores = decode(head, model_cfg, generator, sizes)
    offsets = offsets.double().cpu().numpy()  # (B, 4) dx, dy, dz (m), dyaw (rad), search frame
    return apply_offset(references, offsets), scores.float().cpu().numpy()


def fallback_box(state: TrackState, policy: str) -> np.ndarray | None:
    """Box used instead of the network's when the search region is empty (None: trust it)."""
    if policy == "keep":
        return state.previous_box.copy()
    if policy == "constant_velocity":
        box = state.previous_box.copy()
        box[[0, 1, 2, 6]] += state.velocity
        return box
    return None


def climbed(state: TrackState, box: np.ndarray, timestamp, tracker_cfg: TrackerConfig):
    """``box`` under the height prior (design §3.9) from the object's previous box; a
    registration tracker beside the network moves its last box along."""
    frames = frames_since(state, timestamp, tracker_cfg.frame_interval_s)
    limited = limit_climb(
        box, state.previous_box, tracker_cfg.climb_step_m, tracker_cfg.climb_grade, frames
    )
    if limited is not box and state.registration is not None:
        state.registration.move_height(float(limited[2] - box[2]))
    return limited


def finish_step(
    state: TrackState,
    points: np.ndarray,
    inputs: StepInputs,
    box: np.ndarray,
    score: float,
    tracker_cfg: TrackerConfig,
    settings,
) -> TrackResult:
    """Apply the no-points policy, the calibration, the refinement by the first scan's points,
    the registration beside the network and the height prior, record the prediction in
    ``state`` and report it with the evidence of a lost object."""
    fallback = fallback_box(state, tracker_cfg.on_no_points) if inputs.no_points else None
    if fallback is not None:
        box, score = fallback, 0.0
    else:
        if state.calibration is not None:
            box = state.calibration.correct(box)
        if state.refiner is not None:
            box = state.refiner.refine(points, box, inputs.window)
    registration_lost = None  # registration replaced the box: whether it lost the object
    if state.registration is not None:  # beside the network (design §3.6)
        network_score = None if fallback is not None else score
        box, registration_lost = choose_beside_network(
            state, points, box, network_score, tracker_cfg, inputs.window
        )
    if fallback is None:  # the height prior (design §3.9), on the chosen box
        box = climbed(state, box, inputs.timestamp, tracker_cfg)
    deviation = motion_deviation(state, box, inputs.timestamp, tracker_cfg.frame_interval_s)
    low_score = score < tracker_cfg.lost_score and registration_lost is not False
    lost = bool(inputs.no_points or low_score or deviation > tracker_cfg.max_deviation_m)
    advance(state, points, box, settings, inputs.window, inputs.timestamp)
    return TrackResult(
        state.previous_box.copy(), score, inputs.search_count, lost, inputs.no_points
    )


def calibrate(
    state: TrackState,
    points: np.ndarray,
    model: torch.nn.Module,
    cfg: ExperimentConfig,
    tracker_cfg: TrackerConfig,
    settings,
    device: torch.device,
) -> None:
    """First-frame calibration of ``state`` on its first scan ``points`` (design §3.3): one
    batched network step from ``tracker_cfg.calibration_starts`` known starts; objects with
    fewer than ``tracker_cfg.calibration_min_points`` points in the given box are left as
    they are."""
    if fewer_points_in_box(points, state.first_box, tracker_cfg.calibration_min_points):
        return
    sigma = np.asarray(cfg.samples.first_sigma, dtype=np.float64) * tracker_cfg.calibration_spread
    offsets = start_offsets(state.first_box, tracker_cfg.calibration_starts, sigma, state.rng)
    inputs = calibration_inputs(state, points, settings, cfg.model, offsets, tracker_cfg.min_points)
    if not inputs:
        return
    generator = torch.Generator().manual_seed(int(tracker_cfg.seed))  # legacy_clamp noise
    heads = [state.head] * len(inputs)
    boxes, _ = predict_boxes(
        model, cfg.model, inputs, device, tracker_cfg.precision, generator, heads
    )
    state.calibration = fit_calibration(boxes, state.first_box)


def start_methods(
    state: TrackState,
    points: np.ndarray,
    model: torch.nn.Module,
    cfg: ExperimentConfig,
    tracker_cfg: TrackerConfig,
    settings,
    device: torch.device,
) -> None:
    """The first-frame methods configured in ``tracker_cfg``: an object too sparse for the
    network goes to registration alone (design §3.6); else adaptation of the object's own
    head, then calibration (with that head), then registration beside the network."""
    box = state.first_box
    if fewer_points_in_box(points, box, tracker_cfg.registration_below_points):
        start_registration(state, points, alone=True)
        return
    if tracker_cfg.adaptation_steps > 0:
        adapt_head(state, points, model, cfg, tracker_cfg, settings, device)
    if tracker_cfg.calibration:
        calibrate(state, points, model, cfg, tracker_cfg, settings, device)
    if tracker_cfg.refinement_min_points > 0 and not fewer_points_in_box(
        points, box, tracker_cfg.refinement_min_points
    ):
        start_refinement(state, points, tracker_cfg)
    compare = fewer_points_in_box(points, box, tracker_cfg.registration_compare_points)
    if tracker_cfg.registration_below_score > 0 or compare:
        start_registration(state, points, alone=False, compare=compare)


class Tracker:
    """Single-object tracker around a trained MCSTN network.

    >>> tracker = Tracker.from_pretrained("synthetic-car")
    >>> tracker.init(points, box)        # points (N, >=3) sensor frame; box (7,)
    >>> result = tracker.track(points)   # result.box, result.score, result.search_points
    """

    def __init__(
        self,
        model: torch.nn.Module,
        config: ExperimentConfig,
        device: str | torch.device = "cpu",
        tracker_config: TrackerConfig | None = None,
    ) -> None:
        self.device = torch.device(device)
        self.config = config
        self.tracker_config = tracker_config or config.tracker
        self.model = model.to(self.device).eval()
        if self.tracker_config.compile:
            self.model = compile_network(self.model)
        self.settings = crop_settings(self.tracker_config, config.model)
        self.state: TrackState | None = None

    @classmethod
    def from_checkpoint(
        cls, source, device="cpu", tracker_config: TrackerConfig | None = None, overrides=()
    ) -> Tracker:
        """From a training checkpoint, an exported weights file, or a shipped model name.
        ``overrides`` (``"tracker.on_no_points=keep"``, ``"model.search_points=2048"``) set
        test-time fields; one that would change the trained network (``"model.num_heads=4"``)
        raises ConfigError (:func:`mcstn.model.checkpoints.network_config_for_run`).
        ``tracker_config`` then replaces the whole tracker section."""
        from dataclasses import replace

        from mcstn.model.checkpoints import load_network

        model, cfg = load_network(source, device, overrides)
        if tracker_config is not None:
            cfg = replace(cfg, tracker=tracker_config)
        return cls(model, cfg, device)

    @classmethod
    def from_pretrained(cls, name: str, device="cpu", tracker_config=None) -> Tracker:
        """A model shipped inside the package, e.g. ``"synthetic-car"``."""
        from mcstn.model.checkpoints import pretrained_path

        return cls.from_checkpoint(pretrained_path(name), device, tracker_config)

    def init(self, points: np.ndarray, box: np.ndarray, seed=None, timestamp=None) -> None:
        """Start tracking ``box`` (7,) in the first scan ``points`` (N, >=3). ``seed`` (an int,
        a ``numpy.random.Generator`` or anything ``default_rng`` takes) drives point sampling;
        ``timestamp`` (seconds), given here and to every ``track``, turns on the motion prior
        for long gaps between scans (design §3.4)."""
        seed = self.tracker_config.seed if seed is None else seed
        self.state = start_state(points, box, self.settings, np.random.default_rng(seed))
        if timestamp is not None:
            self.state.timestamps.append(float(timestamp))
        start_methods(
            self.state,
            check_points(points),
            self.model,
            self.config,
            self.tracker_config,
            self.settings,
            self.device,
        )
        # noise of legacy_clamp (off by default): its own stream, from the configured seed
        self.clamp_generator = torch.Generator().manual_seed(int(self.tracker_config.seed))

    def track(self, points: np.ndarray, timestamp: float | None = None) -> TrackResult:
        """Predict the object's box in the next scan (``timestamp``: its time, seconds)."""
        if self.state is None:
            raise TrackerInputError("call init(points, box) before track(points)")
        points = check_points(points)
        cfg = self.tracker_config
        if not self.state.network_follows:  # registration alone (design §3.6)
            return registration_step(self.state, points, cfg, self.settings, timestamp)
        inputs = step_inputs(
            self.state,
            points,
            self.settings,
            self.config.model,
            cfg.min_points,
            timestamp,
            cfg.frame_interval_s,
        )
        boxes, scores = predict_boxes(
            self.model,
            self.config.model,
            [inputs],
            self.device,
            self.tracker_config.precision,
            self.clamp_generator,
            [self.state.head],
        )
        return finish_step(
            self.state,
            points,
            inputs,
            boxes[0],
            float(scores[0]),
            self.tracker_config,
            self.settings,
        )
