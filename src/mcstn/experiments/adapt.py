"""``mcstn adapt``: a tracker fitted to a user's own sensor from an unlabelled, posed recording
(design §4.6). Mine the still cars (``mcstn mine``), split them by object, fine-tune the
starting checkpoint on pairs cut from the training objects mixed with pairs of a small
generated world, validate every epoch on the held-out objects (the starting weights as epoch
0), and write the best as an inference weights file with the starting checkpoint's test-time
settings. The starting checkpoint is never written to.
"""

from __future__ import annotations

import copy
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from mcstn.config.schema import ExperimentConfig
from mcstn.errors import CheckpointError, DataError
from mcstn.mining.pipeline import mine_folder
from mcstn.model.checkpoints import load_checkpoint, load_network, resolve_source, save_weights
from mcstn.training.real_pairs import open_real_pairs
from mcstn.training.trainer import Trainer
from mcstn.training.validation import tracking_scores

Report = Callable[[str, int, int], None]  # stage, done, total


@dataclass(frozen=True)
class AdaptSettings:
    """How ``adapt`` fine-tunes (the defaults: design §4.6, chosen in docs/real-lidar.md)."""

    fraction: float = 0.5  # real share of the training samples (1: real pairs only)
    simulated_scenes: int = 2  # generated scenes (a random LiDAR each) mixed in when < 1
    simulated_frames: int = 100
    epochs: int = 3
    steps_per_epoch: int = 25
    batch_size: int = 32
    lr: float = 1.0e-4
    val_objects: float = 0.3  # share of the mined objects held out for validation
    min_objects: int = 4  # fewer mined objects of the class: too little to learn from
    seed: int = 0

    def validate(self) -> None:
        if not 0.0 < self.fraction <= 1.0:
            raise DataError(f"the real share must be in (0, 1], got {self.fraction}")
        if self.fraction < 1.0 and self.simulated_scenes < 1:
            raise DataError("a real share below 1 needs simulated scenes (simulated_scenes >= 1)")
        if self.epochs < 1 or self.steps_per_epoch < 1 or self.min_objects < 2:
            raise DataError("epochs and steps_per_epoch must be >= 1, min_objects >= 2")


@dataclass
class AdaptResult:
    """What ``adapt`` did: the before / after table on the held-out objects, the counts, the
    chosen epoch (0: fine-tuning never beat the starting weights) and seconds per part."""

    out: Path
    rows: list[dict[str, Any]]  # {"weights", "tracker", "success", "precision"}
    objects: tuple[int, int]  # (training, held-out) mined objects
    tracklets: tuple[int, int]
    held_out_frames: int
    best_epoch: int
    history: list[dict[str, Any]]
    seconds: dict[str, float] = field(default_factory=dict)


def check_output(source: Path, out: Path) -> None:
    """Refuse an output that is the starting checkpoint (or a link to it)."""
    if out.exists() and out.resolve() == source.resolve():
        raise CheckpointError(
            f"--out {out} is the checkpoint adapt starts from; it is never overwritten: "
            "choose another file"
        )
    if out.is_dir():
        raise CheckpointError(f"--out {out} is a folder; give a file name (my_car.pt)")


def fine_tune_config(
    cfg: ExperimentConfig,
    source: Path,
    tree: Path,
    work: Path,
    settings: AdaptSettings,
    threads: int | None,
) -> ExperimentConfig:
    """The training config of the fine-tuning: the starting checkpoint's (model, samples,
    tracker) with the mined tree as real pairs, the simulated world (if any) as ``data``."""
    sim = work / "simulated"
    data = replace(
        cfg.data,
        dataset="kitti",
        root=str(sim),
        train_split=f"0-{max(settings.simulated_scenes - 1, 0)}",
        cache_dir=str(work / "cache"),
        max_tracklets=None,
    )
    real = replace(
        cfg.real_pairs,
        root=str(tree),
        fraction=settings.fraction,
        val_objects=settings.val_objects,
        split_seed=settings.seed,
    )
    train = replace(
        cfg.train,
        init_weights=str(source),
        out_dir=str(work / "train"),
        epochs=settings.epochs,
        max_steps_per_epoch=settings.steps_per_epoch,
        batch_size=settings.batch_size,
        lr=settings.lr,
        lr_step_epochs=max(settings.epochs, 1),
        seed=settings.seed,
        threads=threads,
        workers=0,
        validate_start=True,
        val_tracklets=None,
        checkpoint_every_steps=10,
        log_every_s=1e9,
        tensorboard=False,
    )
    return replace(cfg, data=data, real_pairs=real, train=train)


def _mine(scans: Path, poses: Path | None, tree: Path, category: str, settings, progress):
    """Mine ``scans`` into ``tree``; too few objects of ``category`` is a clear error."""
    summary, _, _ = mine_folder(scans, tree, poses, scan_files="link", progress=progress)
    of_class = [o for o in summary["objects"] if o["class"] == category]
    if len(of_class) < settings.min_objects:
        raise DataError(
            f"too little to learn from: {len(of_class)} still {category} object(s) mined in "
            f"{summary['n_scans']} scans ({len(summary['objects'])} of any class; at least "
            f"{settings.min_objects} wanted). Record a longer drive past parked cars, or "
            "check the poses (mcstn mine writes a picture: "
            f"{summary.get('figure', tree / 'mining.png')})"
        )
    return summary


def _held_out_rows(history, best_epoch, models, real, cfg, device) -> list[dict[str, Any]]:
    """The before / after table on the held-out objects: the defaults' rows are the epoch
    validations the trainer ran (epoch 0 and the best epoch, the same tracking), the network
    alone's are tracked here."""
    by_epoch = {int(row["epoch"]): row for row in history}
    alone = replace(cfg, tracker=replace(cfg.tracker, network_only=True))
    rows = []
    for name, epoch in (("start", 0), ("adapted", best_epoch)):
        validated = by_epoch[epoch]
        net = tracking_scores(models[name], real.dataset, alone, device, tracklets=real.val)
        for tracker, success, precision in (
            ("defaults", validated["val_success_real"], validated["val_precision_real"]),
            ("network alone", net["val_success"], net["val_precision"]),
        ):
            rows.append(
                {"weights": name, "tracker": tracker, "success": success, "precision": precision}
            )
    return rows


def adapt(
    scans: str | Path,
    out: str | Path,
    checkpoint: str | Path = "synthetic-car",
    poses: str | Path | None = None,
    work_dir: str | Path | None = None,
    device: str = "cpu",
    threads: int | None = None,
    settings: AdaptSettings | None = None,
    progress: Report | None = None,
    log: Callable[[str], None] | None = None,
) -> AdaptResult:
    """Adapt ``checkpoint`` (a file or a shipped name) to the recording ``scans`` and write
    the result to ``out``. ``work_dir`` keeps the mined tree, the simulated world and the
    training run (default: ``<out>.adapt/``)."""
    settings = settings or AdaptSettings()
    settings.validate()
    source, out = resolve_source(checkpoint), Path(out)
    if not source.is_file():
        raise CheckpointError(f"{checkpoint}: no such checkpoint or shipped model")
    check_output(source, out)
    work = Path(work_dir) if work_dir is not None else out.with_name(out.name + ".adapt")
    seconds: dict[str, float] = {}
    clock = time.monotonic()
    start_model, cfg = load_network(source, device)
    category = cfg.data.category
    tree = work / "mined"
    if tree.exists():
        shutil.rmtree(tree)
    _mine(Path(scans), Path(poses) if poses else None, tree, category, settings, progress)
    seconds["mine"] = time.monotonic() - clock
    run_cfg = fine_tune_config(cfg, source, tree, work, settings, threads)
    real = open_real_pairs(run_cfg)
    train_data = _training_world(run_cfg, real, work, settings, progress, seconds)
    clock = time.monotonic()
    total = settings.epochs * settings.steps_per_epoch
    on_step = (lambda step, loss: progress("fine-tune", step, total)) if progress else None
    trainer = Trainer(
        run_cfg, device, train_data=train_data, val_data=False, on_step=on_step, log=log
    )
    history = trainer.fit()
    seconds["fine-tune"] = time.monotonic() - clock
    best_ckpt = load_checkpoint(Path(run_cfg.train.out_dir) / "best.pt")
    adapted = copy.deepcopy(start_model)
    adapted.load_state_dict(best_ckpt["model"])
    adapted.eval()
    clock = time.monotonic()
    best_epoch = int(best_ckpt["epoch"])
    models = {"start": start_model, "adapted": adapted}
    rows = _held_out_rows(history, best_epoch, models, real, cfg, device)
    seconds["table"] = time.monotonic() - clock
    meta = {
        "adapted_from": str(checkpoint),
        "recording": str(scans),
        "best_epoch": best_epoch,
        "held_out": rows,
        "settings": asdict(settings),
    }
    save_weights(adapted, replace(run_cfg, tracker=cfg.tracker), out, meta=meta)
    return AdaptResult(
        out=out,
        rows=rows,
        objects=real.objects,
        tracklets=(len(real.train), len(real.val)),
        held_out_frames=sum(len(t.frames) for t in real.val),
        best_epoch=best_epoch,
        history=history,
        seconds=seconds,
    )


def _training_world(cfg, real, work: Path, settings: AdaptSettings, progress, seconds):
    """The simulated training dataset (``settings.simulated_scenes`` generated scenes, a random
    LiDAR each), or an empty one: real pairs only."""
    if settings.simulated_scenes < 1 or settings.fraction >= 1.0:
        empty = copy.copy(real.dataset)
        empty.tracklets = []
        return empty
    from mcstn.data.registry import build_dataset
    from mcstn.simulator import generate_world

    clock = time.monotonic()
    scenes = settings.simulated_scenes
    report = (lambda s, f, n: progress("simulate", s * n + f + 1, scenes * n)) if progress else None
    generate_world(
        cfg.data.root,
        scenes=scenes,
        frames=settings.simulated_frames,
        seed=settings.seed,
        sensor="random",
        label_view="all",
        progress=report,
    )
    seconds["simulate"] = time.monotonic() - clock
    return build_dataset(cfg.data, cfg.data.train_split)
