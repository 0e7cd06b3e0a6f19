"""Checkpoint and weights files of the network, and the weights shipped inside the package:
atomic writes, safe loading (``torch.load(weights_only=True)``), config checks, fp16 export,
and :func:`load_network` (a path or a shipped name such as ``synthetic-car``), with
:func:`network_config_for_run`: which config fields a run may change when it loads a trained
network (test-time fields: applied; fields the network fixes: refused).

Two file kinds share one reader. A training checkpoint (``format="mcstn-checkpoint"``) holds
``model`` (state dict), the optimiser/scheduler/RNG states of :mod:`mcstn.training`, and
``config`` (the experiment config as a dict). A weights file (``format="mcstn-weights"``,
:func:`export_weights` / :func:`save_weights`) holds ``config`` and a (by default fp16)
``state_dict`` only: what inference needs.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import torch

from mcstn.atomic import atomic_write
from mcstn.config.base import from_dict, merge_overrides, override_keys, to_dict
from mcstn.config.schema import ExperimentConfig, ModelConfig
from mcstn.config.upgrade import upgrade_config
from mcstn.errors import CheckpointError, ConfigError

CHECKPOINT_FORMAT = "mcstn-checkpoint"
WEIGHTS_FORMAT = "mcstn-weights"
VERSION = 1
# model-config fields that do not change the weights (ignored when comparing configs)
NON_WEIGHT_FIELDS = ("loss", "legacy_clamp", "search_points", "template_points")
# model-config fields a run may change when it loads a trained network (design §3: test time;
# scale_height: design §1.1, weights trained with the height scaled may be run without);
# every other model field (the architecture, the training loss) is fixed by the network
TEST_TIME_MODEL_FIELDS = (
    "legacy_clamp",
    "search_points",
    "template_points",
    "scale_height",
    "max_height",
)
# model-config fields added after weights were first shipped; a checkpoint without one was
# made with its default
_ADDED = ("reference_length", "scale_height", "reference_height", "max_height")
# model-config fields that set what the network sees, not the weights' shapes: fine-tuning may
# start from weights made with another value; a run that only loads a network may change only
# those of them that are also in TEST_TIME_MODEL_FIELDS
INPUT_FIELDS = ("reference_length", "scale_height", "reference_height", "max_height")


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """``torch.save`` through :func:`mcstn.atomic.atomic_write` (never a partial file)."""
    atomic_write(path, lambda fh: torch.save(obj, fh))


def _unwrap(model: torch.nn.Module) -> torch.nn.Module:
    return getattr(model, "module", model)


def load_checkpoint(path: str | Path, map_location: Any = "cpu") -> dict[str, Any]:
    """Read a checkpoint or exported weights file with ``torch.load(weights_only=True)``.

    Raises :class:`CheckpointError` for a missing, truncated, corrupted or foreign file.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: checkpoint file is empty (truncated write?)")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # zip/pickle/EOF/runtime errors of a damaged file
        raise CheckpointError(
            f"{path}: truncated or corrupted checkpoint ({type(exc).__name__}: {exc})"
        ) from None
    if not isinstance(state, dict) or state.get("format") not in (
        CHECKPOINT_FORMAT,
        WEIGHTS_FORMAT,
    ):
        raise CheckpointError(f"{path}: not an mcstn checkpoint (no 'format' key of this project)")
    if state.get("version", 0) > VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {state['version']} is newer than this code ({VERSION})"
        )
    key = "model" if state["format"] == CHECKPOINT_FORMAT else "state_dict"
    if not isinstance(state.get(key), dict) or not isinstance(state.get("config"), dict):
        raise CheckpointError(f"{path}: checkpoint lacks its weights or config")
    return state


def checkpoint_model_config(ckpt: dict[str, Any]) -> ModelConfig:
    """The :class:`ModelConfig` a checkpoint was made with."""
    try:
        return from_dict(ModelConfig, dict(ckpt["config"]["model"]), "model")
    except (KeyError, TypeError) as exc:
        raise CheckpointError(f"checkpoint has no model config ({exc})") from None
    except ValueError as exc:
        raise CheckpointError(f"checkpoint's model config is not valid here: {exc}") from None


_MISMATCH = "{path}: checkpoint {a!r} vs config {b!r}"


def _diff(a: Any, b: Any, path: str, out: list[str], line: str = _MISMATCH) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            _diff(a.get(k), b.get(k), f"{path}.{k}", out, line)
        return
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        a, b = list(a), list(b)
    if a != b:
        out.append(line.format(path=path, a=a, b=b))


def config_mismatches(
    ckpt: dict[str, Any], cfg: ExperimentConfig | ModelConfig, ignore: tuple[str, ...] = ()
) -> list[str]:
    """Model-config fields (that shape the weights) on which checkpoint and config differ;
    ``ignore``: more fields left out of the comparison."""
    model_cfg = cfg.model if isinstance(cfg, ExperimentConfig) else cfg
    mine = to_dict(model_cfg)
    theirs = dict(ckpt.get("config", {}).get("model", {}))
    if theirs:  # a field added after the checkpoint was written: it was made with the default
        theirs = {**{k: v for k, v in to_dict(ModelConfig()).items() if k in _ADDED}, **theirs}
    for name in (*NON_WEIGHT_FIELDS, *ignore):
        mine.pop(name, None)
        theirs.pop(name, None)
    out: list[str] = []
    _diff(theirs, mine, "model", out)
    return out


def load_model_weights(
    model: torch.nn.Module,
    ckpt: dict[str, Any] | str | Path,
    cfg: ExperimentConfig | ModelConfig,
    ignore: tuple[str, ...] = (),
) -> torch.nn.Module:
    """Load the weights of ``ckpt`` (dict or path) into ``model`` after checking that the
    checkpoint's model config equals ``cfg``'s (but for the fields in ``ignore``); a mismatch
    raises :class:`CheckpointError` naming every differing field. fp16 exported weights are
    cast to the model's dtypes."""
    if not isinstance(ckpt, dict):
        ckpt = load_checkpoint(ckpt)
    diffs = config_mismatches(ckpt, cfg, ignore)
    if diffs:
        raise CheckpointError("checkpoint was made with another model config: " + "; ".join(diffs))
    state = model_state(ckpt)
    target = _unwrap(model)
    own = target.state_dict()
    cast = {
        k: v.to(own[k].dtype) if k in own and torch.is_tensor(v) and v.is_floating_point() else v
        for k, v in state.items()
    }
    try:
        target.load_state_dict(cast, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"checkpoint weights do not fit the model: {exc}") from None
    return model


def export_weights(
    ckpt: dict[str, Any] | str | Path, out_path: str | Path, half: bool = True
) -> Path:
    """Write a small inference-only file: model config + state dict (floats as fp16 when
    ``half``), plus the epoch and best metric for reference (a weights file exported again
    keeps its own). Returns ``out_path``."""
    if not isinstance(ckpt, dict):
        ckpt = load_checkpoint(ckpt)
    state = model_state(ckpt)
    if half:
        state = {
            k: v.half() if torch.is_tensor(v) and v.is_floating_point() else v
            for k, v in state.items()
        }
    epoch, best = trained_epoch_and_best(ckpt)
    out = {
        "format": WEIGHTS_FORMAT,
        "version": VERSION,
        "config": ckpt["config"],  # the whole experiment config (tracker settings included)
        "state_dict": {
            k: v.detach().cpu().clone() if torch.is_tensor(v) else v for k, v in state.items()
        },
        "meta": {
            "epoch": epoch,
            "best": best,
            "category": (ckpt["config"].get("data") or {}).get("category"),
        },
    }
    atomic_torch_save(out, out_path)
    return Path(out_path)


def trained_epoch_and_best(ckpt: dict[str, Any]) -> tuple[int, float | None]:
    """(epoch, best validation metric) of a checkpoint, or of a weights file (its meta)."""
    meta = ckpt.get("meta") or {}
    metrics = ckpt.get("metrics") or {}
    return int(ckpt.get("epoch", meta.get("epoch", 0))), metrics.get("best", meta.get("best"))


def model_state(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The state dict of a checkpoint or weights file (read by :func:`load_checkpoint`)."""
    return ckpt["model"] if ckpt.get("format") == CHECKPOINT_FORMAT else ckpt["state_dict"]


def save_weights(
    model: torch.nn.Module,
    cfg: ExperimentConfig,
    path: str | Path,
    half: bool = False,
    meta: dict | None = None,
) -> Path:
    """Write an inference-only weights file of ``model`` made with ``cfg`` (atomically);
    ``meta``: what made it (kept for reference, e.g. ``mcstn model info``)."""
    state = {
        k: (v.half() if half and v.is_floating_point() else v).detach().cpu().clone()
        for k, v in _unwrap(model).state_dict().items()
    }
    out = {
        "format": WEIGHTS_FORMAT,
        "version": VERSION,
        "config": to_dict(cfg),
        "state_dict": state,
        "meta": dict(meta or {}),
    }
    atomic_torch_save(out, path)
    return Path(path)


# Shipped weights and loading for inference

WEIGHTS_PACKAGE = "mcstn.weights"


def pretrained_models() -> dict[str, dict]:
    """Names of the shipped models -> their entry in ``mcstn/weights/models.json``."""
    try:
        text = resources.files(WEIGHTS_PACKAGE).joinpath("models.json").read_text()
    except (FileNotFoundError, ModuleNotFoundError):
        return {}
    return json.loads(text)


def pretrained_path(name: str) -> Path:
    """Path of a shipped weights file by model name."""
    models = pretrained_models()
    if name not in models:
        raise CheckpointError(
            f"no shipped model named {name!r}; available: {sorted(models) or 'none'}"
        )
    return Path(str(resources.files(WEIGHTS_PACKAGE).joinpath(models[name]["file"])))


def config_from_checkpoint(ckpt: dict, source: str = "checkpoint") -> ExperimentConfig:
    """The experiment config stored in a checkpoint or weights file (defaults where the file
    holds only part of it, e.g. a weights file with just the model section)."""
    try:
        return from_dict(ExperimentConfig, upgrade_config(dict(ckpt["config"])))
    except ConfigError as exc:
        raise CheckpointError(f"{source}: stored config is invalid here: {exc}") from None


def resolve_source(source: str | Path) -> Path:
    """A path as given, or the file of a shipped model name."""
    path = Path(source)
    if not path.exists() and str(source) in pretrained_models():
        return pretrained_path(str(source))
    return path


def shipped_defaults(path: str | Path) -> list[str]:
    """The test-time settings of a shipped weights file, as overrides
    (``["model.scale_height=false", "tracker.dense_points=20", ...]``): the test-time model
    fields its ``models.json`` entry lists under ``"model"`` (:data:`TEST_TIME_MODEL_FIELDS`,
    design §1.1) and the whole tracker section of the shipped config the entry names
    (``"config": "synthetic_car"``), the one source of the shipped defaults; none for any
    other file. They were chosen after training (docs/real-lidar.md), so they live beside the
    weights instead of inside them."""
    from mcstn.config import load_experiment

    path = Path(path).resolve()
    for name, entry in pretrained_models().items():
        if pretrained_path(name).resolve() != path:
            continue
        try:
            rows = test_time_model_overrides(entry.get("model") or {})
        except ConfigError as exc:
            raise CheckpointError(f"models.json entry {name!r}: {exc}") from None
        if entry.get("config"):
            tracker = to_dict(load_experiment(entry["config"]).tracker)
            rows += [f"tracker.{key}={json.dumps(v)}" for key, v in _dotted(tracker)]
        return rows
    return []


def test_time_model_overrides(fields: dict[str, Any]) -> list[str]:
    """``{"scale_height": False}`` -> ``["model.scale_height=false"]`` (sorted by name), the
    form of a shipped entry's ``"model"`` defaults; raises :class:`ConfigError` for a field
    that is not in :data:`TEST_TIME_MODEL_FIELDS`."""
    fixed = sorted(set(fields) - set(TEST_TIME_MODEL_FIELDS))
    if fixed:
        raise ConfigError(
            f"model.{', model.'.join(fixed)} is not a test-time field "
            f"({', '.join(TEST_TIME_MODEL_FIELDS)})"
        )
    return [f"model.{key}={json.dumps(value)}" for key, value in sorted(fields.items())]


def _dotted(tree: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """(``a.b``, value) for every leaf of a nested mapping."""
    rows = []
    for key, value in tree.items():
        if isinstance(value, dict):
            rows += _dotted(value, f"{prefix}{key}.")
        else:
            rows.append((f"{prefix}{key}", value))
    return rows


def load_network(
    source: str | Path, device: str | torch.device = "cpu", overrides: Sequence[str] = ()
):
    """(model in eval mode on ``device``, ExperimentConfig) from a path or a shipped name.

    The config is the stored one with ``overrides`` (``"tracker.network_only=true"``, ...)
    applied by :func:`network_config_for_run`: a field the network fixes is refused."""
    from mcstn.model import MCSTN

    path = resolve_source(source)
    ckpt = load_checkpoint(path)
    cfg = config_from_checkpoint(ckpt, str(path))
    model = MCSTN(cfg.model)
    load_model_weights(model, ckpt, cfg)
    overrides = [*shipped_defaults(path), *overrides]
    if overrides:
        run_cfg = from_dict(ExperimentConfig, merge_overrides(to_dict(cfg), list(overrides)))
        cfg = network_config_for_run(cfg, run_cfg, override_keys(overrides), str(source))
    return model.to(device).eval(), cfg


def network_config_for_run(
    checkpoint_cfg: ExperimentConfig | ModelConfig,
    run_cfg: ExperimentConfig,
    overridden_keys: Iterable[str] = (),
    source: str = "checkpoint",
) -> ExperimentConfig:
    """The config of a run that uses a trained network: ``run_cfg`` (its tracker, eval, data,
    samples and train sections) with the network's model section, in which the run's
    ``legacy_clamp`` (the test-time switch of design §3) and every other test-time field
    (:data:`TEST_TIME_MODEL_FIELDS`) in ``overridden_keys`` (what the user set, e.g. the keys of
    ``--set``) replace the network's. An overridden key that names a field the network fixes
    (architecture, loss) with another value than the network's raises :class:`ConfigError`
    naming it; the file's model section is otherwise the network's (not an error)."""
    network = (
        checkpoint_cfg.model if isinstance(checkpoint_cfg, ExperimentConfig) else checkpoint_cfg
    )
    paths = [key.split(".")[1:] for key in overridden_keys if key.split(".")[0] == "model"]
    changes: list[str] = []
    for path in paths:
        if path and path[0] in TEST_TIME_MODEL_FIELDS:
            continue
        changes += _fixed_field_changes(to_dict(network), to_dict(run_cfg.model), path)
    if changes:
        raise ConfigError(
            f"{source}: {'; '.join(dict.fromkeys(changes))}. The trained network fixes these "
            f"fields; a run may change only the test-time model fields "
            f"({', '.join(TEST_TIME_MODEL_FIELDS)}) and the tracker, eval and data sections"
        )
    applied = {"legacy_clamp"} | {p[0] for p in paths if p and p[0] in TEST_TIME_MODEL_FIELDS}
    if [] in paths:  # the whole model section was set
        applied |= set(TEST_TIME_MODEL_FIELDS)
    values = {
        name: getattr(run_cfg.model, name) for name in TEST_TIME_MODEL_FIELDS if name in applied
    }
    return dataclasses.replace(run_cfg, model=dataclasses.replace(network, **values))


def _fixed_field_changes(network: Any, run: Any, path: list[str]) -> list[str]:
    """``model.<path>: the network has A, the run asks for B`` for every fixed field under
    ``path`` (empty: the whole model section) on which the two model dicts differ."""
    for key in path:
        network = network.get(key) if isinstance(network, dict) else None
        run = run.get(key) if isinstance(run, dict) else None
    if not path:
        network, run = (
            {k: v for k, v in d.items() if k not in TEST_TIME_MODEL_FIELDS} for d in (network, run)
        )
    diffs: list[str] = []
    line = "{path}: the network has {a!r}, the run asks for {b!r}"
    _diff(network, run, ".".join(["model", *path]), diffs, line)
    return diffs
