"""The arithmetic of a training run (``train.precision``, ``train.amp``).

- ``train.precision`` resolves with :func:`mcstn.hardware.resolve_precision` for the training
  device: ``bf16`` trains under bfloat16 autocast where the device computes bf16 natively
  (CPUs with AMX-BF16 / AVX512-BF16, GPUs with bf16) and in float32 elsewhere, saying so once;
  ``bf16-force`` trains under bf16 whatever the device; ``fp32`` in float32.
- ``train.amp`` (float16 autocast with a gradient scaler) applies only on CUDA and only where
  the precision resolved to fp32: a run that trains in bf16 ignores it (bf16 has float32's
  exponent range and needs no loss scaling).

Only the network's forward runs under autocast. Targets and the loss are computed in float32
(from float32 copies of the predictions); weights, gradients and Adam's states stay float32,
so checkpoints look the same whatever the precision.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import torch

from mcstn.config.schema import TrainConfig
from mcstn.hardware import resolve_precision

# what a run computes in -> the autocast dtype (None: no autocast)
AUTOCAST_DTYPES = {"fp32": None, "bf16": torch.bfloat16, "fp16": torch.float16}


@dataclass(frozen=True)
class TrainPrecision:
    """The precision a training run uses: ``name`` ``"fp32"``, ``"bf16"`` (autocast) or
    ``"fp16"`` (CUDA AMP: autocast + gradient scaler), on ``device_type`` (cpu / cuda)."""

    name: str
    device_type: str

    @property
    def scales_loss(self) -> bool:
        """Whether the loss goes through a :class:`torch.amp.GradScaler` (float16 only)."""
        return self.name == "fp16"

    def autocast(self) -> contextlib.AbstractContextManager:
        """The context the network's forward runs in (a no-op for fp32)."""
        dtype = AUTOCAST_DTYPES[self.name]
        if dtype is None:
            return contextlib.nullcontext()
        return torch.autocast(device_type=self.device_type, dtype=dtype)

    def grad_scaler(self) -> torch.amp.GradScaler:
        """The gradient scaler of the run (disabled unless float16)."""
        return torch.amp.GradScaler("cuda", enabled=self.scales_loss)


def training_precision(tc: TrainConfig, device: torch.device | str) -> TrainPrecision:
    """The precision ``tc`` (``train``) trains in on ``device`` (see the module docstring)."""
    device = torch.device(device)
    if resolve_precision(tc.precision, device, setting="train.precision") == "bf16":
        return TrainPrecision("bf16", device.type)
    if tc.amp and device.type == "cuda":
        return TrainPrecision("fp16", device.type)
    return TrainPrecision("fp32", device.type)


__all__ = ["AUTOCAST_DTYPES", "TrainPrecision", "training_precision"]
