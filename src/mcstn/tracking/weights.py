"""Loading a network for inference: from a training checkpoint, an exported weights file, or
a model shipped inside the package (``synthetic-car``, ``synthetic-pedestrian``, ...).

Both file kinds are dicts with at least ``config`` (the experiment config as plain data) and
``model`` (a state dict, float32 or float16). They are always read with ``weights_only=True``.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import torch

from mcstn.config import ExperimentConfig, from_dict
from mcstn.errors import CheckpointError, ConfigError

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


def read_checkpoint(path: str | Path, map_location="cpu") -> dict:
    """Read a checkpoint or weights file safely (truncated or foreign file: CheckpointError)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for corrupt files
        raise CheckpointError(
            f"cannot read checkpoint {path} (truncated or corrupted?): {type(exc).__name__}: {exc}"
        ) from None
    if not isinstance(data, dict) or "model" not in data or "config" not in data:
        raise CheckpointError(f"{path} is not an mcstn checkpoint (needs 'model' and 'config')")
    return data


def config_from_checkpoint(data: dict, source: str = "checkpoint") -> ExperimentConfig:
    try:
        return from_dict(ExperimentConfig, data["config"])
    except ConfigError as exc:
        raise CheckpointError(f"{source}: stored config is invalid: {exc}") from None


def load_network(source: str | Path, device: str | torch.device = "cpu"):
    """(model in eval mode on ``device``, ExperimentConfig) from a path or a shipped name."""
    from mcstn.model import MCSTN

    path = Path(source)
    if not path.exists() and str(source) in pretrained_models():
        path = pretrained_path(str(source))
    data = read_checkpoint(path)
    cfg = config_from_checkpoint(data, str(path))
    model = MCSTN(cfg.model)
    state = {k: v.float() if v.is_floating_point() else v for k, v in data["model"].items()}
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(
            f"{path}: weights do not fit the stored model config: {exc}"
        ) from None
    return model.to(device).eval(), cfg
