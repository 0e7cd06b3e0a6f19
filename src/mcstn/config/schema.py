"""The typed configuration of every part of the project (one system, loaded from YAML).

``ExperimentConfig`` is what a file in ``configs/`` describes. Units are stated per field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal

from mcstn.errors import ConfigError


@dataclass
class LossConfig:
    """Loss of design §4: focal heatmap + λ1·L1(offset, yaw) + λ2·L1(z), deep supervision α."""

    deep_supervision_weight: float = 0.1  # α: weight of every stage before the last
    offset_weight: float = 1.0  # λ1
    z_weight: float = 2.0  # λ2
    focal_alpha: float = 2.0
    focal_beta: float = 4.0
    yaw_unit: Literal["degrees", "radians"] = "degrees"  # unit of the yaw target (release: degrees)
    offset_radius: int = 2  # offset/yaw targets on the (2r+1)^2 cells around the centre cell

    def validate(self) -> None:
        if self.deep_supervision_weight < 0:
            raise ConfigError("deep_supervision_weight must be >= 0")
        if self.offset_radius < 0:
            raise ConfigError("offset_radius must be >= 0")


@dataclass
class ModelConfig:
    """Network of design §2 and its ablation switches (design §5)."""

    name: str = "mcstn"
    search_points: int = 1024  # points sampled from the search region
    template_points: int = 512  # points sampled from the template
    cell_size: float = 0.3  # metres, pillar edge
    grid_size: int = 32  # cells per side: grid_size * cell_size = 2 * cube[0]
    cube: tuple[float, float, float] = (4.8, 4.8, 2.4)  # metres, half-extents of the input cube
    point_channels: tuple[int, int] = (64, 128)  # point encoder widths
    bn_eps: float = 1e-3
    bn_momentum: float = 0.01
    num_heads: int = 8
    num_stages: int = 2  # 1..4
    fusion: Literal["one_way", "two_way"] = "one_way"
    correlation: Literal["multi", "single"] = "multi"
    dense: Literal["none", "stages", "stages_localization"] = "stages_localization"
    template_update: Literal["reread", "updated"] = "reread"
    bev_dilations: tuple[int, ...] = (1, 1, 2)
    head_channels: int = 64
    heatmap_bias: float = -2.19
    legacy_clamp: bool = False  # the release's random replacement of large offsets (off)
    loss: LossConfig = field(default_factory=LossConfig)

    @property
    def feature_dim(self) -> int:
        return self.point_channels[-1]

    def validate(self) -> None:
        if self.cell_size <= 0:
            raise ConfigError(f"cell_size must be positive, got {self.cell_size}")
        if self.grid_size <= 0 or self.grid_size % 4:
            raise ConfigError(f"grid_size must be a positive multiple of 4, got {self.grid_size}")
        if (
            abs(self.grid_size * self.cell_size - 2 * self.cube[0]) > 1e-6
            or abs(self.grid_size * self.cell_size - 2 * self.cube[1]) > 1e-6
        ):
            raise ConfigError(
                f"grid_size * cell_size ({self.grid_size} * {self.cell_size}) must equal the "
                f"cube's x/y extent 2 * {self.cube[0]} m"
            )
        if any(c <= 0 for c in self.cube):
            raise ConfigError("cube half-extents must be positive")
        if not 1 <= self.num_stages <= 4:
            raise ConfigError(f"num_stages must be 1..4, got {self.num_stages}")
        if self.feature_dim % self.num_heads:
            raise ConfigError(
                f"feature dim {self.feature_dim} is not divisible by num_heads {self.num_heads}"
            )
        if self.search_points < 1 or self.template_points < 1:
            raise ConfigError("search_points and template_points must be >= 1")


@dataclass
class DataConfig:
    """Where the data is and which part of it to use."""

    dataset: Literal["kitti", "nuscenes", "waymo"] = "kitti"
    root: str = "data/kitti/training"  # folder with velodyne/, label_02/, calib/
    category: str = "Car"
    train_split: str = "train"
    val_split: str = "val"
    test_split: str = "test"
    legacy_calibration: bool = False  # leave R_rect out of the label chain (older code)
    cache_dir: str | None = None  # per-tracklet crop cache (default: <out_dir>/cache)
    scan_cache_size: int = 8  # scans kept in memory by the reader
    # nuScenes / Waymo class -> KITTI-trained model class (printed with every table)
    class_mapping: dict[str, str] = field(
        default_factory=lambda: {
            "car": "Car",
            "pedestrian": "Pedestrian",
            "truck": "Van",
            "bicycle": "Cyclist",
            "vehicle": "Car",
            "cyclist": "Cyclist",
        }
    )
    split_file: str | None = None  # nuScenes scene lists when the devkit is absent
    key_frames_only: bool = False  # nuScenes: track key frames only
    # nuScenes tracklets: "360" = every box; "front" = boxes in the CAM_FRONT image only (the
    # devkit's KITTI export, through which the release reads nuScenes: the paper's set)
    nuscenes_view: Literal["360", "front"] = "360"
    version: str | None = None  # nuScenes table folder (None: v1.0-trainval, v1.0-mini, ...)
    max_tracklets: int | None = None  # limit (debug / quick runs)


@dataclass
class AugmentConfig:
    """Point augmentation of training samples (not in the paper: off in the KITTI configs).
    Each sample draws its own values; the search region and the template are augmented with
    one scale and independent dropout and jitter."""

    enabled: bool = False
    dropout: float = 0.3  # drop a fraction U(0, dropout) of each crop's points
    jitter: float = 0.02  # metres, std of Gaussian noise on every coordinate
    scale: float = 0.05  # points, target and box size scaled by U(1 - scale, 1 + scale)
    # metres: points below the object's box bottom (road, kerb) moved up or down by
    # U(-ground_shift, ground_shift), so that the box height is read from the object, not
    # from where a labelling convention puts the road relative to the box
    ground_shift: float = 0.0

    def validate(self) -> None:
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"augment.dropout must be in [0, 1), got {self.dropout}")
        if self.jitter < 0 or not 0.0 <= self.scale < 0.5:
            raise ConfigError("augment.jitter must be >= 0 and augment.scale in [0, 0.5)")
        if not 0.0 <= self.ground_shift < 0.5:
            raise ConfigError(f"augment.ground_shift must be in [0, 0.5) m: {self.ground_shift}")


@dataclass
class SampleConfig:
    """Training samples of design §4 (metres, degrees)."""

    candidates_per_frame: int = 4
    first_sigma: tuple[float, float, float, float] = (0.32, 0.32, 0.22, 0.71)  # x y z (m), yaw (°)
    other_sigma: tuple[float, float, float, float] = (1.0, 1.0, 0.71, 2.24)
    previous_shift: tuple[float, float] = (0.3, 1.5)  # U(±m) in x, y, z and U(±°) yaw
    min_points: int = 20  # samples with <= this many template or search points are redrawn
    max_redraws: int = 10
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    # the release also trains on frame 0 (search frame = template frame, previous = first box)
    first_frame_samples: bool = False


@dataclass
class TrainConfig:
    epochs: int = 40
    batch_size: int = 32
    lr: float = 1e-3
    lr_step_epochs: int = 6  # lr × lr_decay every this many epochs (nuScenes: 2)
    lr_decay: float = 0.2
    weight_decay: float = 0.0
    grad_clip: float | None = None  # max gradient norm
    amp: bool = True  # mixed precision (CUDA only; the release trains in float32: false)
    # network arithmetic of training (mcstn.training.precision): "bf16" = bfloat16 autocast of
    # the forward (loss, weights, gradients and Adam stay float32) where the device computes
    # bf16 natively (AMX-BF16 / AVX512-BF16 CPUs, bf16 GPUs), float32 elsewhere; "bf16-force"
    # runs bf16 anyway; "fp32" float32 (the paper's configs, kitti_car.yaml). amp (float16)
    # applies only where this resolves to fp32. On a 2-core AVX512-BF16 AMD EPYC a bf16 step
    # ran 1.7-1.9x faster with the same loss curve (docs/speed.md)
    precision: Literal["fp32", "bf16", "bf16-force"] = "bf16"
    # checkpoint that is tested: "best" = best.pt, selected on the val split (design §4);
    # "last" = the final epoch's last.pt (the release tests its epoch-40 checkpoint)
    test_checkpoint: Literal["best", "last"] = "best"
    seed: int = 0
    workers: int = 0  # data-loading worker processes
    out_dir: str = "runs/default"
    val_tracklets: int | None = 50  # tracklets of the val split tracked each epoch (None = all)
    val_every: int = 1
    max_steps_per_epoch: int | None = None  # cap (quick runs)
    tensorboard: bool = False
    threads: int | None = None  # torch intra-op threads (None = torch default)
    checkpoint_every_steps: int | None = None  # also write last.pt every N batches (mid-epoch)
    val_samples: int | None = 2048  # val-split samples for the val loss (None = all), fixed set
    sync_bn: bool = True  # SyncBatchNorm under multi-GPU DDP (CUDA only)
    log_every_s: float = 10.0  # seconds between progress lines (stderr)
    # start from these weights (checkpoint, weights file or shipped model name; the model
    # config must match): fine-tuning. None = the initialisation of design §2
    init_weights: str | None = None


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
    # the network alone: every stage below off, whatever its section says (diagnostics and the
    # real-data tables)
    network_only: bool = False
    # first-box points (the given box on the first scan) from which an object is dense:
    # refinement serves dense objects, registration's every-frame comparison sparse ones
    dense_points: int = 20
    lost: LostConfig = field(default_factory=LostConfig)
    empty_search: EmptySearchConfig = field(default_factory=EmptySearchConfig)
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    refinement: RefinementConfig = field(default_factory=RefinementConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    registration_alone: RegistrationAloneConfig = field(default_factory=RegistrationAloneConfig)
    height_prior: HeightPriorConfig = field(default_factory=HeightPriorConfig)

    def validate(self) -> None:
        if self.frame_interval_s <= 0:
            raise ConfigError(f"frame_interval_s must be positive, got {self.frame_interval_s}")
        if self.dense_points < 0:
            raise ConfigError(f"dense_points must be >= 0, got {self.dense_points}")


@dataclass
class EvalConfig:
    iou_mode: Literal["exact", "legacy"] = "exact"
    batch_size: int = 64  # tracklets advanced in lockstep per forward pass
    workers: int = 0  # scan-loading threads
    # threads that crop and sample the tracklets of a lockstep step (0 or 1: the calling
    # thread; None: torch's intra-op thread count). Results do not depend on it. On the
    # 2-core CPU benchmark the crops ran 1.2-1.4x faster on 2 threads but whole lockstep runs
    # did not (benchmarks/RESULTS.md item 17), so the default is the calling thread
    crop_threads: int | None = 0


@dataclass
class ExperimentConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    samples: SampleConfig = field(default_factory=SampleConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
