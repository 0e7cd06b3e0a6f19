"""The typed configuration of every part of the project (one system, loaded from YAML).

``ExperimentConfig`` is what a file in ``configs/`` describes. Units are stated per field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from mcstn.config.tracker import (  # noqa: F401 (re-exported: the tracker's sections)
    RENAMED_TRACKER_KEYS,
    AdaptationConfig,
    CalibrationConfig,
    EmptySearchConfig,
    HeightPriorConfig,
    LostConfig,
    RefinementConfig,
    RegistrationAloneConfig,
    RegistrationConfig,
    TrackerConfig,
)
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
    # metres; > 0: size normalisation (design §1.1): the network sees every object of the
    # class this long, its crops scaled about the box centre by reference_length / the box's
    # length; its offsets are scaled back (not in the paper: 0, off)
    reference_length: float = 0.0
    # size normalisation scales the height too (True: as stages 2b-3 trained) or only the
    # length and width (False: heights stay the scan's metres, design §1.1)
    scale_height: bool = True
    # metres; > 0 (with reference_length): the height scaled to this instead, every box seen
    # this tall (design §1.1)
    reference_height: float = 0.0
    # metres; > 0 with scale_height False: a box taller than this is seen this tall, its
    # height scaled by max_height / its height (a van kept within the cars' heights, design §1.1)
    max_height: float = 0.0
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
        if self.max_height < 0:
            raise ConfigError(f"max_height must be 0 (off) or a height in m, got {self.max_height}")
        if not 0 <= self.reference_height <= 2 * self.cube[2] or (
            self.reference_height > 0 and self.reference_length <= 0
        ):
            raise ConfigError(
                f"reference_height must be 0 (off) or a height in (0, {2 * self.cube[2]}] m "
                f"with reference_length set, got {self.reference_height}"
            )
        if not 0 <= self.reference_length <= 2 * self.cube[0]:
            raise ConfigError(
                f"reference_length must be 0 (off) or a length in (0, {2 * self.cube[0]}] m, "
                f"got {self.reference_length}"
            )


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
    # each scan's sensor pose, for the test-time stages that use ego motion (tracker.hold):
    # "file" = the tree's poses/SSSS.txt (KITTI odometry format, as mcstn synth and mine write
    # it); "estimate" = KISS-ICP from the scene's scans (a dependency); "auto" = the
    # file where there is one, else estimated where kiss-icp is installed, else none
    poses: Literal["auto", "file", "estimate", "none"] = "auto"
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
    # probabilities that a sample is seen half a turn about its box's vertical axis, and
    # mirrored left to right (design §1.2): the answer turns with it
    half_turn: float = 0.0
    mirror: float = 0.0

    def validate(self) -> None:
        if not (0.0 <= self.half_turn <= 1.0 and 0.0 <= self.mirror <= 1.0):
            raise ConfigError("augment.half_turn and augment.mirror are probabilities in [0, 1]")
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
    # metres: every box of a sample moved by one U(±box_shift) draw along its own length and
    # width, so that where the box sits on the points is told by the template (design §4.7)
    box_shift: float = 0.0
    # metres: likewise one U(±box_shift_z) draw up or down (a convention's box height on the
    # points: where its bottom sits against the road, design §4.7)
    box_shift_z: float = 0.0
    # share of samples whose search scan gets a real car driven past the object (design §4.9;
    # the shapes come with the real pairs, real_pairs.passers)
    passers: float = 0.0
    # share of samples whose search region is thinned to U{0, ..., min_points} of its points
    # (0-2 points: the all-zero input of an empty region), so that the network learns what a
    # search region with (almost) nothing in it means (design §4.10)
    sparse_search: float = 0.0
    sparse_template: float = 0.0  # likewise the whole template (a first box seen by few points)

    def validate(self) -> None:
        for key in ("sparse_search", "sparse_template"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ConfigError(f"samples.{key} must be in [0, 1], got {getattr(self, key)}")
        for key in ("box_shift", "box_shift_z"):
            if getattr(self, key) < 0:
                raise ConfigError(f"samples.{key} must be >= 0 m, got {getattr(self, key)}")
        if not 0.0 <= self.passers <= 1.0:
            raise ConfigError(f"samples.passers must be in [0, 1], got {self.passers}")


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
    # validate the starting weights first (epoch 0 of metrics.csv) and keep them as best.pt
    # until a trained epoch beats them (fine-tuning: design §4.4)
    validate_start: bool = False


@dataclass
class RealPairsConfig:
    """Training pairs cut from mined real tracklets (``mcstn mine``), mixed with the simulated
    pairs of ``data`` (design §4.5). The mined objects are split by object: ``val_objects`` of
    them are held out for validation, which then counts the real set as one world beside
    each of ``data.val_split``'s simulated worlds."""

    root: str | None = None  # a mined KITTI tracking tree; None: no real pairs
    fraction: float = 0.5  # share of each epoch's training samples cut from the real tracklets
    val_objects: float = 0.3  # share of the mined objects held out (at least one each side)
    split_seed: int = 0  # which objects are held out
    # metres: samples.box_shift of the real pairs (a mined box's convention, design §4.7)
    box_shift: float = 0.0
    box_shift_z: float = 0.0  # metres: samples.box_shift_z of the real pairs (design §4.7)
    # metres: training objects whose length seen before mining completed the box to its prior
    # is shorter are not trained on (their centre along the length is a guess, docs/mining.md);
    # the held-out objects are kept as they are. 0: every object trains
    min_observed_length: float = 0.0
    # share of the real pairs whose search scan gets one of the 3 densest training cars
    # driven past the object (design §4.9); 0: none
    passers: float = 0.0

    def validate(self) -> None:
        for key in ("box_shift", "box_shift_z"):
            if getattr(self, key) < 0:
                raise ConfigError(f"real_pairs.{key} must be >= 0 m, got {getattr(self, key)}")
        if not 0.0 <= self.passers <= 1.0:
            raise ConfigError(f"real_pairs.passers must be in [0, 1], got {self.passers}")
        if self.min_observed_length < 0:
            raise ConfigError(
                f"real_pairs.min_observed_length must be >= 0 m, got {self.min_observed_length}"
            )
        if not 0.0 <= self.fraction <= 1.0:
            raise ConfigError(f"real_pairs.fraction must be in [0, 1], got {self.fraction}")
        if not 0.0 <= self.val_objects < 1.0:
            raise ConfigError(f"real_pairs.val_objects must be in [0, 1), got {self.val_objects}")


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
    real_pairs: RealPairsConfig = field(default_factory=RealPairsConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
