"""Decoding of SPEC §3: arg-max cell of the heatmap + its offset, yaw and z (no NMS)."""

from __future__ import annotations

import torch
from torch import Tensor

from mcstn.config.schema import ModelConfig
from mcstn.model.targets import yaw_from_output

LEGACY_CLAMP_CELLS = 1.0  # legacy_clamp: a Δx/Δy above this many cells is replaced by U(0, 1)


def decode_predictions(
    pred: dict[str, Tensor], cfg: ModelConfig, generator: torch.Generator | None = None
) -> tuple[Tensor, Tensor]:
    """pred: one stage's {"heatmap", "offset", "z"} → (offsets (B, 4), scores (B,)).

    offsets = (dx, dy, dz metres, dyaw radians) in the search (reference canonical) frame;
    x = (ix + Δx − G/2)·cell, y = (iy + Δy − G/2)·cell; scores = sigmoid of the peak logit.
    With cfg.legacy_clamp, Δx/Δy > LEGACY_CLAMP_CELLS are replaced by U(0, 1) noise (release).
    """
    heat = pred["heatmap"]
    B, _, G, W = heat.shape
    index = heat.reshape(B, G * W).argmax(dim=1)  # (B,)
    off = pred["offset"].reshape(B, 3, G * W).gather(2, index[:, None, None].expand(B, 3, 1))
    z = pred["z"].reshape(B, G * W).gather(1, index[:, None])[:, 0]  # (B,)
    return decode_peak(
        {"heatmap": heat, "index": index, "offset": off[..., 0], "z": z}, cfg, generator
    )


def decode_peak(
    peak: dict[str, Tensor], cfg: ModelConfig, generator: torch.Generator | None = None
) -> tuple[Tensor, Tensor]:
    """Decoding from the arg-max cell's values (``V2BHead.forward_peak``): {"heatmap" (B,1,G,W),
    "index" (B,), "offset" (B, 3), "z" (B,)} → (offsets (B, 4), scores (B,)) as above."""
    heat, index, off, z = peak["heatmap"], peak["index"], peak["offset"], peak["z"]
    B, _, G, W = heat.shape
    logit = heat.reshape(B, G * W).gather(1, index[:, None])[:, 0]  # (B,)
    iy = torch.div(index, W, rounding_mode="floor").to(off.dtype)
    ix = (index % W).to(off.dtype)
    dxy = off[:, :2]  # (B, 2) cells
    if cfg.legacy_clamp:
        noise = torch.rand(dxy.shape, generator=generator, device="cpu").to(dxy)
        dxy = torch.where(dxy > LEGACY_CLAMP_CELLS, noise, dxy)
    x = (ix + dxy[:, 0] - W / 2) * cfg.cell_size
    y = (iy + dxy[:, 1] - G / 2) * cfg.cell_size
    yaw = yaw_from_output(off[:, 2], cfg)
    return torch.stack([x, y, z, yaw], dim=1), torch.sigmoid(logit)
