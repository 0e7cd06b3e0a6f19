"""Checkpoints: atomic writes, safe loading (``weights_only=True``), config checks, export.

A training checkpoint is a dict of tensors and plain Python values only:
``format``, ``version``, ``model`` (state dict), ``optimizer``, ``scheduler``, ``scaler``,
``epoch`` (the epoch to continue with), ``step_in_epoch`` (batches of that epoch already done),
``global_step``, ``config`` (the experiment config as a dict), ``rng`` (torch / numpy / python
RNG states), ``metrics`` (latest metrics, history, best value).
An exported weights file (``export_weights``) holds ``format="mcstn-weights"``, ``config``
(``{"model": ...}``) and a (by default fp16) state dict.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mcstn.config.base import to_dict
from mcstn.config.schema import ExperimentConfig
from mcstn.model.checkpoints import (
    CHECKPOINT_FORMAT,
    VERSION,
    _unwrap,
    atomic_torch_save,
    load_model_weights,
)

# ----------------------------------------------------------------------------- RNG states


def capture_rng_states() -> dict[str, Any]:
    """torch (CPU and CUDA), numpy (legacy global) and python ``random`` states, as tensors
    and plain types (loadable with ``weights_only=True``)."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002 (saved for reproducibility)
    py_version, py_state, py_gauss = random.getstate()
    states: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "kind": str(kind),
            "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached),
        },
        "python": {"version": py_version, "state": list(py_state), "gauss": py_gauss},
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def restore_rng_states(states: dict[str, Any]) -> None:
    """Inverse of :func:`capture_rng_states` (missing parts are left alone)."""
    if "torch" in states:
        torch.set_rng_state(states["torch"].cpu())
    n = states.get("numpy")
    if n:
        keys = n["keys"].numpy().astype(np.uint32)
        legacy = (n["kind"], keys, n["pos"], n["has_gauss"], n["cached_gaussian"])
        np.random.set_state(legacy)  # noqa: NPY002
    p = states.get("python")
    if p:
        random.setstate((p["version"], tuple(p["state"]), p["gauss"]))
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all([t.cpu() for t in states["cuda"]])


# ----------------------------------------------------------------------------- save / load


def save_checkpoint(
    path: str | Path,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer | None,
    scheduler: Any,
    epoch: int,
    cfg: ExperimentConfig | dict,
    rng_states: dict[str, Any] | None = None,
    metrics: dict[str, Any] | None = None,
    *,
    step_in_epoch: int = 0,
    global_step: int = 0,
    scaler: Any = None,
) -> None:
    """Write a training checkpoint atomically. ``epoch`` = the epoch a resume continues with,
    ``step_in_epoch`` = batches of it already done (0 at an epoch boundary)."""
    state = {
        "format": CHECKPOINT_FORMAT,
        "version": VERSION,
        "model": _unwrap(model).state_dict(),
        "optimizer": optimizer.state_dict() if optimizer is not None else None,
        "scheduler": scheduler.state_dict() if scheduler is not None else None,
        "scaler": scaler.state_dict() if scaler is not None and scaler.is_enabled() else None,
        "epoch": int(epoch),
        "step_in_epoch": int(step_in_epoch),
        "global_step": int(global_step),
        "config": cfg if isinstance(cfg, dict) else to_dict(cfg),
        "rng": rng_states if rng_states is not None else capture_rng_states(),
        "metrics": metrics or {},
    }
    atomic_torch_save(state, path)


def restore_training_state(
    ckpt: dict[str, Any],
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    scheduler: Any,
    scaler: Any,
    cfg: ExperimentConfig,
) -> None:
    """Load a training checkpoint's model, optimizer, scheduler, AMP scaler (``scaler`` None:
    left alone) and RNG states (the checkpoint must be loaded to the CPU)."""
    load_model_weights(model, ckpt, cfg)
    if ckpt.get("optimizer"):
        optimizer.load_state_dict(ckpt["optimizer"])
    if ckpt.get("scheduler"):
        scheduler.load_state_dict(ckpt["scheduler"])
    if ckpt.get("scaler") and scaler is not None:
        scaler.load_state_dict(ckpt["scaler"])
    restore_rng_states(ckpt.get("rng", {}))


def resume_warnings(saved: dict[str, Any], cfg: ExperimentConfig) -> list[str]:
    """Warnings for the settings that differ between a checkpoint's config ``saved`` (a dict)
    and ``cfg`` and keep a resumed run from repeating the original exactly."""
    now = to_dict(cfg)
    out = []
    for section, key in (("train", "seed"), ("train", "batch_size"), ("samples", None)):
        a = (saved.get(section) or {}) if key is None else (saved.get(section) or {}).get(key)
        b = now[section] if key is None else now[section][key]
        if a != b:
            out.append(
                f"warning: {section}{'.' + key if key else ''} differs from the "
                "checkpoint's; the resumed run will not repeat the original exactly"
            )
    return out


def checkpoint_under_test(out_dir: str | Path, choice: str = "best") -> Path:
    """The checkpoint of a training run that is tested (``train.test_checkpoint``):
    ``"best"`` = ``best.pt`` (validation-selected, design §4; ``last.pt`` when no epoch was
    validated), ``"last"`` = ``last.pt``, the final epoch's (the release tests epoch 40)."""
    out_dir = Path(out_dir)
    if choice not in ("best", "last"):
        raise ValueError(f"test checkpoint must be 'best' or 'last', got {choice!r}")
    best, last = out_dir / "best.pt", out_dir / "last.pt"
    return best if choice == "best" and best.is_file() else last
