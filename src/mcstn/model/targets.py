"""Training targets of design §4 on the G × G BEV grid, batched (exact inverse of decode).

Cell (ix, iy) spans x ∈ [(ix − G/2)·cell, (ix − G/2 + 1)·cell) in the search (reference
canonical) frame, metres. Continuous centre in cells: c = x / cell + G/2 (:mod:`.grid`).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from mcstn.config.schema import ModelConfig
from mcstn.model.grid import metres_to_grid


def yaw_to_target(yaw: Tensor, cfg: ModelConfig) -> Tensor:
    """Radians → the yaw target unit (cfg.loss.yaw_unit)."""
    return yaw * (180.0 / math.pi) if cfg.loss.yaw_unit == "degrees" else yaw


def yaw_from_output(yaw: Tensor, cfg: ModelConfig) -> Tensor:
    """Yaw head unit (cfg.loss.yaw_unit) → radians."""
    return yaw * (math.pi / 180.0) if cfg.loss.yaw_unit == "degrees" else yaw


def encode_targets(gt: Tensor, box_size: Tensor, cfg: ModelConfig) -> dict[str, Tensor]:
    """gt (B, 4) = (x, y, z m, yaw rad) of the GT centre in the search frame, box_size (B, 3) =
    (w, l, h) m → dict of dense targets:

    heatmap (B,1,G,G): 1/‖cell − centre cell‖ in the BEV rectangle of the box's 4 ground
    corners, 1 at the centre cell, 0.8 at its 4 neighbours, 0 elsewhere;
    offset (B,3,G,G) = (c_x − ix, c_y − iy in cells, yaw) and offset_mask (B,1,G,G) on the
    (2r+1)² cells around the centre; z (B,1,G,G) metres and z_mask (B,1,G,G) at the centre;
    center_index (B,) flat iy·G + ix of the centre cell.
    """
    G = cfg.grid_size
    r = cfg.loss.offset_radius
    gt = gt.float()
    box_size = box_size.to(gt)
    B = gt.shape[0]
    dev = gt.device
    x, y, z, yaw = gt.unbind(1)
    cx = metres_to_grid(x, cfg)  # (B,) continuous centre, cells
    cy = metres_to_grid(y, cfg)
    ix0 = torch.floor(cx).clamp(0, G - 1)  # (B,)
    iy0 = torch.floor(cy).clamp(0, G - 1)
    # BEV rectangle of the 4 ground corners (l along heading = local x, w along local y)
    w, length = box_size[:, 0], box_size[:, 1]
    sx = torch.tensor([1.0, 1.0, -1.0, -1.0], device=dev)
    sy = torch.tensor([1.0, -1.0, -1.0, 1.0], device=dev)
    lx = sx[None] * length[:, None] / 2  # (B, 4)
    ly = sy[None] * w[:, None] / 2
    cos, sin = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    corner_x = metres_to_grid(x[:, None] + cos * lx - sin * ly, cfg)  # (B, 4) cells
    corner_y = metres_to_grid(y[:, None] + sin * lx + cos * ly, cfg)
    x_lo, x_hi = torch.floor(corner_x.min(1).values), torch.floor(corner_x.max(1).values)
    y_lo, y_hi = torch.floor(corner_y.min(1).values), torch.floor(corner_y.max(1).values)

    idx = torch.arange(G, device=dev, dtype=gt.dtype)
    gx = idx[None, None, :]  # (1, 1, G) ix
    gy = idx[None, :, None]  # (1, G, 1) iy
    b3 = (slice(None), None, None)
    dx = gx - ix0[b3]  # (B, 1, G)
    dy = gy - iy0[b3]  # (B, G, 1)
    dist = torch.sqrt(dx * dx + dy * dy)  # (B, G, G)
    inside = (gx >= x_lo[b3]) & (gx <= x_hi[b3]) & (gy >= y_lo[b3]) & (gy <= y_hi[b3])
    heat = torch.where(inside, 1.0 / dist.clamp_min(1.0), torch.zeros_like(dist))
    heat = torch.where(dist == 1, torch.full_like(heat, 0.8), heat)
    heat = torch.where(dist == 0, torch.ones_like(heat), heat)

    near = (dx.abs() <= r) & (dy.abs() <= r)  # (B, G, G)
    off_x = (cx[b3] - gx).expand(B, G, G)
    off_y = (cy[b3] - gy).expand(B, G, G)
    off_yaw = yaw_to_target(yaw, cfg)[b3].expand(B, G, G)
    offset = torch.stack([off_x, off_y, off_yaw], dim=1) * near[:, None]  # (B, 3, G, G)
    centre = dist == 0  # (B, G, G)
    return {
        "heatmap": heat[:, None],
        "offset": offset,
        "offset_mask": near[:, None],
        "z": (z[b3] * centre)[:, None],
        "z_mask": centre[:, None],
        "center_index": (iy0 * G + ix0).long(),
    }
