"""The tracker section of the configuration (design §1, §3): the crop and arithmetic settings,
and one section per test-time stage of design §3.2, each off unless ``enabled``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal

from mcstn.errors import ConfigError


@dataclass
class LostConfig:
    """The evidence that the tracker has left its object (design §3.4; it never changes a box):
    an empty search region, an answering source that says so (the network: a heatmap score
    below ``min_score``; registration: too few points to register), or a centre more than
    ``max_deviation_m`` per nominal frame off the constant-velocity prediction."""

    min_score: float = 0.0  # the network's score (0..1) below which its answer is lost
    max_deviation_m: float = 1.5  # metres per nominal frame, BEV


@dataclass
class EmptySearchConfig:
    """An empty search region (fewer than ``tracker.min_points`` points; design §3.2). Off:
    the network's box from all-zero points is kept (the release's behaviour)."""

    enabled: bool = False
    fallback: Literal["keep", "constant_velocity"] = "keep"  # the last box, or moved on by
    # the last per-frame motion (x, y, z, yaw); either scores 0


@dataclass
class AdaptationConfig:
    """First-frame adaptation (design §3.5): at init a copy of the network's head takes
    ``steps`` Adam steps (learning rate ``lr``) on ``pairs`` training pairs cut from the first
    scan; the object is then tracked with its own head."""

    enabled: bool = False
    steps: int = 20
    pairs: int = 32
    lr: float = 5e-4
    # what trains (mcstn.tracking.stages.adaptation.ADAPTED_LAYERS): "outputs" (the three
    # output heads, neck frozen), "head" (all of it: about 4x the cost) or "projections" (the
    # output heads' last 1x1 convs)
    layers: Literal["head", "outputs", "projections"] = "outputs"

    def validate(self) -> None:
        if self.steps < 1 or self.pairs < 1:
            raise ConfigError("adaptation.steps and adaptation.pairs must be >= 1")


@dataclass
class CalibrationConfig:
    """First-frame calibration (design §3.3): at init the network steps on the first scan from
    the given box and from ``starts - 1`` displaced starts; its mean error there (box frame) is
    removed from every later network box."""

    enabled: bool = False
    starts: int = 8
    # the displaced starts' offsets: the training sampler's first-candidate sigma times this
    # (0: every start at the given box, each with its own point sample)
    spread: float = 0.0
    # only objects whose given box holds at least this many first-scan points (a bias measured
    # on a few points is noise)
    min_points: int = 0

    def validate(self) -> None:
        if self.starts < 1:
            raise ConfigError("calibration.starts must be >= 1")


@dataclass
class RefinementConfig:
    """Refinement by the first scan's points (design §3.7), for dense objects (at least
    ``tracker.dense_points`` first-box points): the network's box is moved to where those
    points, laid on by ICP, fit the scan better."""

    enabled: bool = False
    fit_margin: int = 0  # the refined box must fit more than this many more first-scan points
    max_shift_m: float = 0.6  # metres; a larger move is refused
    # first-scan and scan points lower than this above the box bottom are left out (metres):
    # the road for a car; a pedestrian's moving legs too when higher
    clearance_m: float = 0.25
    # the jump check (design §3.7): a refined box farther than ``jump_m`` metres (BEV) from the
    # constant-velocity prediction gives way to the prediction, refined too, where the
    # first-scan points fit there more than ``jump_ratio`` times as many (below 1: the
    # prediction wins a near tie). 0 m: off
    jump_m: float = 0.0
    jump_ratio: float = 1.2

    def validate(self) -> None:
        if self.jump_m < 0 or not self.jump_ratio >= 0.5:
            raise ConfigError(
                f"refinement.jump_m must be >= 0 m and jump_ratio >= 0.5 "
                f"(got {self.jump_m}, {self.jump_ratio})"
            )


@dataclass
class RegistrationConfig:
    """The registration tracker beside the network (design §3.6): it follows every object with
    the chosen box; a frame whose network score is below ``below_score`` takes its box instead,
    and for sparse objects (fewer than ``tracker.dense_points`` first-box points, with
    ``compare_sparse``) every frame also takes its box when it leaves the object within
    ``still_m`` of the last box and more than ``fit_margin`` more of the object's points fit
    the scan there than at the network's box."""

    enabled: bool = False
    below_score: float = 0.0  # heatmap score 0..1 (0: never below)
    compare_sparse: bool = False
    still_m: float = 0.3  # metres
    fit_margin: int = 2  # object points
    # metres, BEV; 0: off. A sparse object's network box farther than this from the
    # constant-velocity prediction takes registration's still box even without a better fit
    jump_m: float = 0.0
    # where registration's box must stay within ``still_m`` of for a jumped network box:
    # "last", the last box (a slow sensor), or "expected", where the jump checks expect the
    # object (tracker.jump_prediction; a moving sensor, past which a parked car moves)
    jump_still_from: str = "last"
    # how "still" is measured: "sensor", registration's box against its last box as given
    # (each scan's own frame); "world", the last box carried into the current scan by the
    # scans' poses where both are known (design §3.11), so that a parked car behind a moving
    # sensor is still (the sensor frame where a pose is missing)
    still_frame: str = "sensor"
    # object points (after thinning) registration needs on each side; fewer: a lost frame
    min_points: int = 8
    # a lost frame keeps the last box still in the world ("still"; "still_sparse": sparse
    # objects only), carries it on at its last motion ("carry"), or at its motion in the world
    # over the last ``lost_window`` boxes ("world"; still below ``lost_still_speed``)
    lost_motion: str = "carry"
    lost_window: int = 10  # boxes
    lost_still_speed: float = 0.2  # metres a frame

    def validate(self) -> None:
        if self.min_points < 3:
            raise ConfigError(f"registration.min_points must be >= 3, got {self.min_points}")
        if self.lost_motion not in ("carry", "still", "still_sparse", "world"):
            raise ConfigError(
                "registration.lost_motion must be carry, still, still_sparse or world, got "
                f"{self.lost_motion!r}"
            )
        if self.lost_window < 2 or self.lost_still_speed < 0:
            raise ConfigError(
                "registration.lost_window must be >= 2 boxes and lost_still_speed >= 0 m, got "
                f"{self.lost_window}, {self.lost_still_speed}"
            )
        if self.still_frame not in ("sensor", "world"):
            raise ConfigError(
                f"registration.still_frame must be sensor or world, got {self.still_frame!r}"
            )
        if self.jump_m < 0:
            raise ConfigError(f"registration.jump_m must be >= 0 m, got {self.jump_m}")
        if self.jump_still_from not in ("last", "expected"):
            raise ConfigError(
                "registration.jump_still_from must be last or expected, got "
                f"{self.jump_still_from!r}"
            )


@dataclass
class JumpPredictionConfig:
    """Where the jump checks (design §3.6, §3.7) expect an object (design §3.4): the
    constant-velocity prediction of the last two boxes (``alpha`` = ``beta`` = 1), or of an
    alpha-beta filter over the last ``window`` boxes (gains below 1: slower to follow)."""

    alpha: float = 1.0
    beta: float = 1.0
    window: int = 20  # boxes
    # "sensor": the last two boxes as given (each scan's own frame); "world": carried into the
    # current scan by the scans' poses where they are known (design §3.11), so that the
    # sensor's own turns and speed changes do not move the prediction (gains 1 only)
    frame: str = "sensor"

    def validate(self) -> None:
        if self.frame not in ("sensor", "world"):
            raise ConfigError(f"jump_prediction.frame must be sensor or world, got {self.frame!r}")
        if not (0.0 < self.alpha <= 1.0 and 0.0 < self.beta <= 1.0 and self.window >= 2):
            raise ConfigError(
                "jump_prediction.alpha and beta must be in (0, 1] and window >= 2 boxes, got "
                f"{self.alpha}, {self.beta}, {self.window}"
            )


@dataclass
class HoldConfig:
    """The hold for objects still in the world (design §3.11). With each scan's pose (the
    sensor's ego motion), the last ``window`` boxes are carried into the current scan; where at
    least ``min_boxes`` of them lie within ``still_m`` of each other (metres, BEV, largest
    extent), the object is still: the jump checks expect it at their median, and a box more
    than ``hold_m`` from it is put back there. Without poses the stage does nothing."""

    enabled: bool = False
    window: int = 10  # boxes
    min_boxes: int = 5
    still_m: float = 0.4  # metres
    hold_m: float = 0.2  # metres
    # frames held in a row after which the hold lets go until the object has moved (a car
    # driving off from rest); 0: never
    max_held: int = 0
    # points standing in the box where the object stands (higher than 0.3 m above its bottom)
    # below which it is not held there: its place is empty, it has left; 0: never
    empty_below: int = 0
    # where a still object stands: the median of the boxes ("median"), or the first box (the
    # given one), which then joins them in the stillness test however long ago it was given
    # ("first")
    centre: str = "median"
    # with centre "first": a still object's yaw more than this (rad) from its first box's,
    # carried by the poses, is put back to it; 0: the yaw is left alone
    yaw_rad: float = 0.0

    def validate(self) -> None:
        if self.yaw_rad < 0:
            raise ConfigError(f"hold.yaw_rad must be >= 0 rad, got {self.yaw_rad}")
        if self.centre not in ("median", "first"):
            raise ConfigError(f"hold.centre must be median or first, got {self.centre!r}")
        if self.yaw_rad > 0 and self.centre != "first":
            raise ConfigError(
                f"hold.yaw_rad ({self.yaw_rad}) turns a still object back to its first box and "
                "needs hold.centre first; with centre median set hold.yaw_rad 0"
            )
        if self.empty_below < 0:
            raise ConfigError(f"hold.empty_below must be >= 0 points, got {self.empty_below}")
        if self.max_held < 0:
            raise ConfigError(f"hold.max_held must be >= 0 frames, got {self.max_held}")
        if not (2 <= self.min_boxes <= self.window):
            raise ConfigError(
                f"hold.min_boxes must be in [2, hold.window], got {self.min_boxes} "
                f"(window {self.window})"
            )
        if self.still_m <= 0 or self.hold_m < 0:
            raise ConfigError("hold.still_m must be > 0 and hold.hold_m >= 0 (metres)")


@dataclass
class RegistrationAloneConfig:
    """An object whose given box holds fewer than ``below_points`` first-scan points is followed
    by the registration tracker alone; the network never runs for it (design §3.6)."""

    enabled: bool = False
    below_points: int = 5


@dataclass
class HeightPriorConfig:
    """The height prior (design §3.9): a box rises or falls by at most ``step_m`` per nominal
    frame plus ``grade`` times the ground distance it moved (metres)."""

    enabled: bool = False
    step_m: float = 0.01
    grade: float = 0.03

    def validate(self) -> None:
        if self.step_m < 0 or self.grade < 0:
            raise ConfigError("height_prior.step_m and height_prior.grade must be >= 0")


# the flat tracker keys of earlier releases -> what replaced them (an error names it)
RENAMED_TRACKER_KEYS = {
    "calibration_starts": "tracker.calibration.starts",
    "calibration_spread": "tracker.calibration.spread",
    "calibration_min_points": "tracker.calibration.min_points",
    "lost_score": "tracker.lost.min_score",
    "max_deviation_m": "tracker.lost.max_deviation_m",
    "on_no_points": "tracker.empty_search.enabled and tracker.empty_search.fallback",
    "registration_below_score": "tracker.registration.enabled and .below_score",
    "registration_compare_points": "tracker.registration.compare_sparse and tracker.dense_points",
    "registration_still_m": "tracker.registration.still_m",
    "registration_fit_margin": "tracker.registration.fit_margin",
    "registration_below_points": "tracker.registration_alone.enabled and .below_points",
    "adaptation_steps": "tracker.adaptation.enabled and tracker.adaptation.steps",
    "adaptation_pairs": "tracker.adaptation.pairs",
    "adaptation_lr": "tracker.adaptation.lr",
    "adaptation_layers": "tracker.adaptation.layers",
    "refinement_min_points": "tracker.refinement.enabled and tracker.dense_points",
    "refinement_fit_margin": "tracker.refinement.fit_margin",
    "refinement_max_shift_m": "tracker.refinement.max_shift_m",
    "refinement_clearance_m": "tracker.refinement.clearance_m",
    "climb_step_m": "tracker.height_prior.enabled and tracker.height_prior.step_m",
    "climb_grade": "tracker.height_prior.grade",
}


@dataclass
class ViewsConfig:
    """Symmetric views (design §3.10): every network step also runs on the step turned half a
    turn about the reference box's vertical axis (``half_turn``) and/or mirrored left to right
    (``mirror``; both: four views, one batched forward pass), and the answers, turned back,
    that lie within ``agree_m`` metres (BEV) of the step's own are averaged. The score stays
    the step's own. ``refine_each``: refinement (§3.7) starts from each of those views' own
    boxes instead of their mean and keeps the start whose first-scan points fit best."""

    enabled: bool = False
    half_turn: bool = True
    mirror: bool = True
    agree_m: float = 0.5  # metres
    refine_each: bool = False

    def validate(self) -> None:
        if self.agree_m < 0:
            raise ConfigError(f"views.agree_m must be >= 0 m, got {self.agree_m}")


@dataclass
class TrackerConfig:
    """Test-time behaviour (design §1, §3). The test-time methods are the stages of design
    §3.2, one section each, each off unless ``enabled``; ``network_only`` turns them all off."""

    renamed_keys: ClassVar[dict[str, str]] = RENAMED_TRACKER_KEYS

    crop_scale: float = 1.25
    search_margin_xy: float = 2.0  # metres per side
    search_margin_z: float = 1.0
    min_points: int = 3  # a search region with fewer points is flagged "no points"
    seed: int = 0
    # network arithmetic at test time: float32 (the reference) or bfloat16 autocast, which
    # CPUs with AMX/AVX512-BF16 and recent GPUs run several times faster (see benchmarks/);
    # elsewhere bf16 runs float32 (mcstn.hardware) unless forced with bf16-force
    precision: Literal["fp32", "bf16", "bf16-force"] = "fp32"
    # torch.compile the network (TorchInductor): faster frames after a one-off compile of
    # about 40 s on 2 CPU cores; falls back to eager with a warning where compiling fails
    compile: bool = False
    # seconds between two scans at the nominal rate: with timestamps, the frames elapsed since
    # an object's last box (design §3.4: motion prior, deviation, height prior)
    frame_interval_s: float = 0.1
    # the network alone: every stage below and the symmetric views off, whatever their
    # sections say (diagnostics and the real-data tables)
    network_only: bool = False
    # first-box points (the given box on the first scan) from which an object is dense:
    # refinement serves dense objects, registration's every-frame comparison sparse ones
    dense_points: int = 20
    lost: LostConfig = field(default_factory=LostConfig)
    views: ViewsConfig = field(default_factory=ViewsConfig)
    empty_search: EmptySearchConfig = field(default_factory=EmptySearchConfig)
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    refinement: RefinementConfig = field(default_factory=RefinementConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    registration_alone: RegistrationAloneConfig = field(default_factory=RegistrationAloneConfig)
    jump_prediction: JumpPredictionConfig = field(default_factory=JumpPredictionConfig)
    height_prior: HeightPriorConfig = field(default_factory=HeightPriorConfig)
    hold: HoldConfig = field(default_factory=HoldConfig)

    def validate(self) -> None:
        if self.frame_interval_s <= 0:
            raise ConfigError(f"frame_interval_s must be positive, got {self.frame_interval_s}")
        if self.dense_points < 0:
            raise ConfigError(f"dense_points must be >= 0, got {self.dense_points}")
