"""Training: the loop, checkpoints and multi-process helpers.

Imports are lazy so that ``import mcstn.training`` stays cheap.
"""

from __future__ import annotations

__all__ = [
    "Trainer",
    "export_weights",
    "load_checkpoint",
    "load_model_weights",
    "save_checkpoint",
    "train",
]


def __getattr__(name: str):
    if name in ("Trainer", "train"):
        from mcstn.training import trainer

        return getattr(trainer, name)
    if name in ("export_weights", "load_checkpoint", "load_model_weights", "save_checkpoint"):
        from mcstn.training import resume as checkpoint

        return getattr(checkpoint, name)
    raise AttributeError(f"module 'mcstn.training' has no attribute {name!r}")
