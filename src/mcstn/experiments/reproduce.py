"""Reproduce the paper's KITTI table in one command (``mcstn reproduce``).

For every class (Car, Pedestrian, Van, Cyclist) :func:`plan_runs` builds the paper's config
(``configs/kitti_<class>.yaml`` when that folder is given and holds it, else the schema's
defaults, which are the same recipe) on the given KITTI ``training/`` root; :func:`train_run`
trains it into ``OUT/<class>/train/`` (re-running continues from ``last.pt``; a finished run is
left alone); :func:`evaluate_run` tracks the test split (scenes 19-20) once per sampling seed
into ``OUT/<class>/eval_test/seed_<s>/`` (a finished seed is read back, not re-run).
:mod:`mcstn.evaluation.tables.reproduce` writes the paper-layout table.

``parity="release"`` switches every known difference from the authors' release the release's
way (:data:`RELEASE_OVERRIDES`, design §3, §4, §6, §7); ``"clean"`` keeps this project's
choices. With ``checkpoints`` (class -> checkpoint / shipped model name) nothing is trained:
those models are evaluated (e.g. the shipped synthetic models on a replayed KITTI tree).
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mcstn.config import ExperimentConfig, load_experiment
from mcstn.errors import ConfigError
from mcstn.evaluation.results import EvaluationResult

PAPER_CLASSES = ("Car", "Pedestrian", "Van", "Cyclist")
PARITIES = ("clean", "release")
# every known difference from the official release, set the release's way
RELEASE_OVERRIDES = (
    "model.legacy_clamp=true",  # design §3: random replacement of large offsets at test time
    "samples.first_frame_samples=true",  # design §4: frame-0 samples
    "train.test_checkpoint=last",  # the epoch-40 checkpoint, not the validation-selected one
    "train.amp=false",  # float32 training
    "data.legacy_calibration=true",  # labels read without R_rect
    "eval.iou_mode=legacy",  # design §7: the common code's vertical span
    "data.nuscenes_view=front",  # design §6: the devkit's KITTI export (nuScenes only)
)
BASELINES = ("kalman", "previous_box")


@dataclass
class ReproRun:
    """One class of the reproduction: its config and folder (``OUT/<class>/``)."""

    category: str
    config: ExperimentConfig
    out_dir: Path
    checkpoint: str | None = None  # given model: evaluate it, train nothing
    overrides: tuple[str, ...] = ()  # applied on top of the paper config

    @property
    def train_dir(self) -> Path:
        return self.out_dir / "train"

    def eval_dir(self, seed: int) -> Path:
        return self.out_dir / "eval_test" / f"seed_{seed}"


def resolve_classes(classes: str | Sequence[str]) -> list[str]:
    """``"Car,Van"`` / a list -> paper class names (case-insensitive), in the given order."""
    names = classes.split(",") if isinstance(classes, str) else list(classes)
    by_lower = {c.lower(): c for c in PAPER_CLASSES}
    out = []
    for name in (n.strip() for n in names if n.strip()):
        if name.lower() not in by_lower:
            raise ConfigError(f"unknown class {name!r}: use {', '.join(PAPER_CLASSES)}")
        out.append(by_lower[name.lower()])
    if not out:
        raise ConfigError("no class to reproduce")
    return list(dict.fromkeys(out))


def parity_overrides(parity: str) -> list[str]:
    if parity not in PARITIES:
        raise ConfigError(f"unknown parity {parity!r}: use one of {PARITIES}")
    return list(RELEASE_OVERRIDES) if parity == "release" else []


def paper_config(
    category: str, config_dir: str | Path | None = None, overrides: Sequence[str] = ()
) -> ExperimentConfig:
    """The paper's KITTI config of ``category`` (``config_dir/kitti_<class>.yaml`` when that
    file exists, else the schema's defaults) with ``data.category`` set and ``overrides``."""
    path = Path(config_dir) / f"kitti_{category.lower()}.yaml" if config_dir else None
    source = path if path is not None and path.is_file() else None
    return load_experiment(source, [f"data.category={category}", *overrides])


def plan_runs(
    root: str | Path,
    out_dir: str | Path,
    classes: Sequence[str] = PAPER_CLASSES,
    parity: str = "clean",
    overrides: Sequence[str] = (),
    config_dir: str | Path | None = None,
    checkpoints: Mapping[str, str] | None = None,
) -> list[ReproRun]:
    """One :class:`ReproRun` per class: paper config + data root + parity + ``overrides``."""
    out_dir = Path(out_dir)
    runs = []
    for category in resolve_classes(classes):
        base = [
            f"data.root={root}",
            f"data.cache_dir={out_dir / 'cache'}",
            f"train.out_dir={out_dir / category / 'train'}",
        ]
        applied = (*base, *parity_overrides(parity), *overrides)
        cfg = paper_config(category, config_dir, applied)
        given = (checkpoints or {}).get(category)
        if checkpoints and given is None:
            raise ConfigError(f"no --checkpoint given for class {category}")
        runs.append(ReproRun(category, cfg, out_dir / category, given, applied))
    return runs


def _trained_epochs(path: Path) -> int:
    """Epochs finished in a ``last.pt`` (-1 when it was written mid-epoch)."""
    from mcstn.model.checkpoints import load_checkpoint

    data = load_checkpoint(path)
    return int(data.get("epoch", 0)) if not data.get("step_in_epoch") else -1


def train_run(run: ReproRun, device: str = "cpu", log: Callable[[str], None] = print) -> str:
    """Train (or continue) one class -> "given", "finished", "resumed" or "trained"."""
    if run.checkpoint is not None:
        return "given"
    from mcstn.training.trainer import train

    last = run.train_dir / "last.pt"
    if last.is_file() and _trained_epochs(last) >= run.config.train.epochs:
        return "finished"
    status = "resumed" if last.is_file() else "trained"
    log(f"{run.category}: {'continuing' if last.is_file() else 'training'} -> {run.train_dir}")
    train(run.config, device=device, resume=last.is_file(), log=log)
    return status


def model_source(run: ReproRun) -> str:
    """The checkpoint that is evaluated: the given one, else ``train.test_checkpoint``'s."""
    if run.checkpoint is not None:
        return run.checkpoint
    from mcstn.training.resume import checkpoint_under_test

    path = checkpoint_under_test(run.train_dir, run.config.train.test_checkpoint)
    if not path.is_file():
        raise ConfigError(f"{path}: no checkpoint to evaluate (train first)")
    return str(path)


def checkpoint_stamp(source: str) -> str:
    """Identity of a model file (size and modification time), or the shipped model's name:
    an evaluation of another state of the checkpoint is not read back as finished."""
    path = Path(source)
    if path.is_file():
        st = path.stat()
        return f"{st.st_size}:{st.st_mtime_ns}"
    return str(source)


def evaluate_run(
    run: ReproRun,
    seeds: Sequence[int],
    device: str = "cpu",
    max_tracklets: int | None = None,
    log: Callable[[str], None] = print,
) -> list[EvaluationResult]:
    """Test-split results of one class, one per sampling seed (finished seeds are read back)."""
    from mcstn.config import override_keys
    from mcstn.data.registry import build_dataset
    from mcstn.evaluation.outputs import write_evaluation
    from mcstn.evaluation.runner import evaluate_tracking
    from mcstn.evaluation.seeds import seeded_config
    from mcstn.model.checkpoints import load_network, network_config_for_run

    source, results, model, dataset = model_source(run), [], None, None
    stamp = checkpoint_stamp(source)
    for seed in seeds:
        final = run.eval_dir(seed)
        if (final / "result.json").is_file():
            done = EvaluationResult.from_json(final / "result.json")
            if done.meta.get("checkpoint_stamp") == stamp:  # same model: finished
                results.append(done)
                continue
        if model is None:
            model, ckpt_cfg = load_network(source, device)
            dataset = build_dataset(run.config.data, run.config.data.test_split, run.category)
        keys = override_keys(run.overrides)
        cfg = network_config_for_run(ckpt_cfg, seeded_config(run.config, seed), keys, source)
        start = time.monotonic()
        meta = {"checkpoint": source, "checkpoint_stamp": stamp, "seed": seed}
        meta["split"] = cfg.data.test_split
        result = evaluate_tracking(
            model, dataset, cfg, device, max_tracklets, progress=False, meta=meta
        )
        if result.meta.get("interrupted"):
            raise KeyboardInterrupt
        tmp = final.with_name(final.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        write_evaluation(result, tmp, cfg)
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
        log(
            f"{run.category} seed {seed}: Success {result.success():.1f} Precision "
            f"{result.precision():.1f} over {result.num_frames()} frames "
            f"({time.monotonic() - start:.0f} s)"
        )
        results.append(result)
    return results


def evaluate_baselines(
    runs: Sequence[ReproRun],
    names: Sequence[str],
    max_tracklets: int | None = None,
    out_dir: str | Path | None = None,
) -> dict[str, EvaluationResult]:
    """The non-learned trackers on the same test tracklets (deterministic: one run each;
    with ``out_dir``, kept in ``out_dir/baselines/<name>/<class>.json`` and read back)."""
    from mcstn.data.registry import build_dataset
    from mcstn.evaluation.runner import evaluate_baseline, select_tracklets
    from mcstn.tracking import KalmanTracker, PreviousBoxTracker

    makers = {
        "kalman": ("Kalman (CV)", KalmanTracker),
        "previous_box": ("Previous box", PreviousBoxTracker),
    }
    out: dict[str, EvaluationResult] = {}
    for key in names:
        if key not in makers:
            raise ConfigError(f"unknown baseline {key!r}: use {', '.join(BASELINES)}")
        label, make = makers[key]
        parts = []
        for run in runs:
            path = Path(out_dir) / "baselines" / key / f"{run.category}.json" if out_dir else None
            if path is not None and path.is_file():
                parts.append(EvaluationResult.from_json(path))
                continue
            cfg = run.config
            dataset = build_dataset(cfg.data, cfg.data.test_split, run.category)
            tracklets = select_tracklets(dataset, max_tracklets)
            part = evaluate_baseline(make, label, dataset, cfg, tracklets, progress=False)
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                part.to_json(path)
            parts.append(part)
        out[label] = EvaluationResult.merged(parts)
    return out


__all__ = [
    "BASELINES",
    "PAPER_CLASSES",
    "PARITIES",
    "RELEASE_OVERRIDES",
    "ReproRun",
    "evaluate_baselines",
    "evaluate_run",
    "model_source",
    "paper_config",
    "parity_overrides",
    "plan_runs",
    "resolve_classes",
    "train_run",
]
