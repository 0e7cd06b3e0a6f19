"""Checkpoint and weights files of the network, and the weights shipped inside the package:
atomic writes, safe loading (``torch.load(weights_only=True)``), config checks, fp16 export,
and :func:`load_network` (a path or a shipped name such as ``synthetic-car``).

Two file kinds share one reader. A training checkpoint (``format="mcstn-checkpoint"``) holds
``model`` (state dict), the optimiser/scheduler/RNG states of :mod:`mcstn.training`, and
``config`` (the experiment config as a dict). A weights file (``format="mcstn-weights"``,
:func:`export_weights` / :func:`save_weights`) holds ``config`` and a (by default fp16)
``state_dict`` only: what inference needs.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import torch

from mcstn.atomic import atomic_write
from mcstn.config.base import from_dict, to_dict
from mcstn.config.schema import ExperimentConfig, ModelConfig
from mcstn.errors import CheckpointError, ConfigError

CHECKPOINT_FORMAT = "mcstn-checkpoint"
WEIGHTS_FORMAT = "mcstn-weights"
VERSION = 1
# model-config fields that do not change the weights (ignored when comparing configs)
NON_WEIGHT_FIELDS = ("loss", "legacy_clamp", "search_points", "template_points")


def with_test_time_fields(weights_cfg: ModelConfig, run_cfg: ModelConfig) -> ModelConfig:
    """A checkpoint's network config with the evaluating run's test-time switch
    ``legacy_clamp`` (design §3), so ``--set model.legacy_clamp=true`` reaches the decoder."""
    import dataclasses

    return dataclasses.replace(weights_cfg, legacy_clamp=run_cfg.legacy_clamp)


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


def _diff(a: Any, b: Any, path: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            _diff(a.get(k), b.get(k), f"{path}.{k}", out)
        return
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        a, b = list(a), list(b)
    if a != b:
        out.append(f"{path}: checkpoint {a!r} vs config {b!r}")


def config_mismatches(ckpt: dict[str, Any], cfg: ExperimentConfig | ModelConfig) -> list[str]:
    """Model-config fields (that shape the weights) on which checkpoint and config differ."""
    model_cfg = cfg.model if isinstance(cfg, ExperimentConfig) else cfg
    mine = to_dict(model_cfg)
    theirs = dict(ckpt.get("config", {}).get("model", {}))
    for name in NON_WEIGHT_FIELDS:
        mine.pop(name, None)
        theirs.pop(name, None)
    out: list[str] = []
    _diff(theirs, mine, "model", out)
    return out


def load_model_weights(
    model: torch.nn.Module, ckpt: dict[str, Any] | str | Path, cfg: ExperimentConfig | ModelConfig
) -> torch.nn.Module:
    """Load the weights of ``ckpt`` (dict or path) into ``model`` after checking that the
    checkpoint's model config equals ``cfg``'s; a mismatch raises :class:`CheckpointError`
    naming every differing field. fp16 exported weights are cast to the model's dtypes."""
    if not isinstance(ckpt, dict):
        ckpt = load_checkpoint(ckpt)
    diffs = config_mismatches(ckpt, cfg)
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
    ``half``), plus the epoch and best metric for reference. Returns ``out_path``."""
    if not isinstance(ckpt, dict):
        ckpt = load_checkpoint(ckpt)
    state = model_state(ckpt)
    if half:
        state = {
            k: v.half() if torch.is_tensor(v) and v.is_floating_point() else v
            for k, v in state.items()
        }
    metrics = ckpt.get("metrics", {}) or {}
    out = {
        "format": WEIGHTS_FORMAT,
        "version": VERSION,
        "config": ckpt["config"],  # the whole experiment config (tracker settings included)
        "state_dict": {
            k: v.detach().cpu().clone() if torch.is_tensor(v) else v for k, v in state.items()
        },
        "meta": {
            "epoch": int(ckpt.get("epoch", 0)),
            "best": metrics.get("best"),
            "category": (ckpt["config"].get("data") or {}).get("category"),
        },
    }
    atomic_torch_save(out, out_path)
    return Path(out_path)


def model_state(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The state dict of a checkpoint or weights file (read by :func:`load_checkpoint`)."""
    return ckpt["model"] if ckpt.get("format") == CHECKPOINT_FORMAT else ckpt["state_dict"]


def save_weights(
    model: torch.nn.Module, cfg: ExperimentConfig, path: str | Path, half: bool = False
) -> Path:
    """Write an inference-only weights file of ``model`` made with ``cfg`` (atomically)."""
    state = {
        k: (v.half() if half and v.is_floating_point() else v).detach().cpu().clone()
        for k, v in _unwrap(model).state_dict().items()
    }
    out = {
        "format": WEIGHTS_FORMAT,
        "version": VERSION,
        "config": to_dict(cfg),
        "state_dict": state,
        "meta": {},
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
        return from_dict(ExperimentConfig, dict(ckpt["config"]))
    except ConfigError as exc:
        raise CheckpointError(f"{source}: stored config is invalid here: {exc}") from None


def resolve_source(source: str | Path) -> Path:
    """A path as given, or the file of a shipped model name."""
    path = Path(source)
    if not path.exists() and str(source) in pretrained_models():
        return pretrained_path(str(source))
    return path


def load_network(source: str | Path, device: str | torch.device = "cpu"):
    """(model in eval mode on ``device``, ExperimentConfig) from a path or a shipped name."""
    from mcstn.model import MCSTN

    path = resolve_source(source)
    ckpt = load_checkpoint(path)
    cfg = config_from_checkpoint(ckpt, str(path))
    model = MCSTN(cfg.model)
    load_model_weights(model, ckpt, cfg)
    return model.to(device).eval(), cfg
