"""Decoding of design §3: arg-max cell of the heatmap + its offset, yaw and z (no NMS)."""

from __future__ import annotations

import torch
from torch import Tensor

from mcstn.config.schema import ModelConfig
from mcstn.model.grid import grid_to_metres
from mcstn.model.targets import yaw_from_output

# legacy_clamp (the release, design §3): one-sided limits on the decoded metric offsets and the
# half-width of the uniform noise that replaces an offset above its limit (metres)
LEGACY_Y_LIMIT = 2.0  # y is compared with min(l, 2)
LEGACY_Z_LIMIT = 0.5  # z is compared with min(h, 0.5)
LEGACY_XY_NOISE = 1.0  # U(-1, 1) m
LEGACY_Z_NOISE = 0.5  # U(-0.5, 0.5) m


def decode_predictions(
    pred: dict[str, Tensor],
    cfg: ModelConfig,
    generator: torch.Generator | None = None,
    sizes: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """pred: one stage's {"heatmap", "offset", "z"} → (offsets (B, 4), scores (B,)).

    offsets = (dx, dy, dz metres, dyaw radians) in the search (reference canonical) frame;
    x = (ix + Δx − G/2)·cell, y = (iy + Δy − G/2)·cell; scores = sigmoid of the peak logit.
    With cfg.legacy_clamp the release's rule is applied (:func:`release_clamp`); it needs the
    reference boxes' ``sizes`` (B, 3) = (w, l, h) metres.
    """
    heat = pred["heatmap"]
    B, _, G, W = heat.shape
    index = heat.reshape(B, G * W).argmax(dim=1)  # (B,)
    off = pred["offset"].reshape(B, 3, G * W).gather(2, index[:, None, None].expand(B, 3, 1))
    z = pred["z"].reshape(B, G * W).gather(1, index[:, None])[:, 0]  # (B,)
    peak = {"heatmap": heat, "index": index, "offset": off[..., 0], "z": z}
    return decode_peak(peak, cfg, generator, sizes)


def decode_peak(
    peak: dict[str, Tensor],
    cfg: ModelConfig,
    generator: torch.Generator | None = None,
    sizes: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """Decoding from the arg-max cell's values (``V2BHead.forward_peak``): {"heatmap" (B,1,G,W),
    "index" (B,), "offset" (B, 3), "z" (B,)} → (offsets (B, 4), scores (B,)) as above."""
    heat, index, off, z = peak["heatmap"], peak["index"], peak["offset"], peak["z"]
    B, _, G, W = heat.shape
    logit = heat.reshape(B, G * W).gather(1, index[:, None])[:, 0]  # (B,)
    iy = torch.div(index, W, rounding_mode="floor").to(off.dtype)
    ix = (index % W).to(off.dtype)
    x = grid_to_metres(ix + off[:, 0], cfg, W)
    y = grid_to_metres(iy + off[:, 1], cfg, G)
    yaw = yaw_from_output(off[:, 2], cfg)
    offsets = torch.stack([x, y, z, yaw], dim=1)
    if cfg.legacy_clamp:
        if sizes is None:
            raise ValueError("legacy_clamp needs the reference boxes' sizes (w, l, h)")
        offsets = release_clamp(offsets, sizes, generator)
    return offsets, torch.sigmoid(logit)


def release_clamp(
    offsets: Tensor, sizes: Tensor, generator: torch.Generator | None = None
) -> Tensor:
    """The release's test-time rule (design §3) on decoded offsets (B, ≥3) = (x, y, z, ...) metres
    in the reference box's canonical frame, ``sizes`` (B, 3) = (w, l, h) metres.

    One-sided: x > w → U(−1, 1); y > min(l, 2) → U(−1, 1); z > min(h, 0.5) → U(−0.5, 0.5) m.
    x is compared with the width and y with the length, as the release's code does.
    ``generator``: one CPU generator for the batch, or a list of one per row (B,).
    """
    sizes = sizes.to(offsets)
    w, length, h = sizes[:, 0], sizes[:, 1], sizes[:, 2]
    limits = torch.stack(
        [w, length.clamp(max=LEGACY_Y_LIMIT), h.clamp(max=LEGACY_Z_LIMIT)], dim=1
    )  # (B, 3)
    half = offsets.new_tensor([LEGACY_XY_NOISE, LEGACY_XY_NOISE, LEGACY_Z_NOISE])
    if isinstance(generator, list | tuple):  # one generator per row: each row draws its own
        unit = torch.cat([torch.rand((1, 3), generator=g, dtype=torch.float64) for g in generator])
    else:
        shape = offsets[:, :3].shape
        unit = torch.rand(shape, generator=generator, device="cpu", dtype=torch.float64)
    noise = (2.0 * unit.to(offsets) - 1.0) * half
    out = offsets.clone()
    out[:, :3] = torch.where(offsets[:, :3] > limits, noise, offsets[:, :3])
    return out
