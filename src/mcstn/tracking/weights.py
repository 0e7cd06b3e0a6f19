"""Loading a network for inference: from a training checkpoint, an exported weights file, or
a model shipped inside the package (``synthetic-car``, ``synthetic-pedestrian``, ...).

Both file kinds are read by :func:`mcstn.model.io.load_checkpoint` (``weights_only=True``).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import torch

from mcstn.config import ExperimentConfig, from_dict
from mcstn.errors import CheckpointError, ConfigError
from mcstn.model.io import load_checkpoint, load_model_weights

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
