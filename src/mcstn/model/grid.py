"""The BEV grid of design §2-§4: metres of the search (reference canonical) frame ↔ cells.

G × G cells of ``cell_size`` metres cover |x| < cube_x, |y| < cube_y (G·cell = 2·cube, checked
by the config). Cell (ix, iy) spans x ∈ [−cube_x + ix·cell, −cube_x + (ix+1)·cell), likewise
y; its flat id is iy·G + ix.

Two spellings of "metres → cells" are kept, each written once here: the pillar assignment
counts from the grid's corner (:func:`point_cells`), the training targets and the decoding
from its centre (:func:`metres_to_grid`, :func:`grid_to_metres`). The two agree in exact
arithmetic but may differ in the last bit of float rounding near a cell edge, so each user
keeps its own (the results are pinned by the shipped weights and the tests).
"""

from __future__ import annotations

import torch
from torch import Tensor

from mcstn.config.schema import ModelConfig


def grid_origin(like: Tensor, cfg: ModelConfig) -> Tensor:
    """The grid's corner (−cube_x, −cube_y) metres as a (2,) tensor of ``like``'s dtype/device."""
    return like.new_tensor([-cfg.cube[0], -cfg.cube[1]])


def point_cells(xy: Tensor, cfg: ModelConfig, dtype: torch.dtype | None = None) -> Tensor:
    """Cell (ix, iy) of points ``xy`` (..., 2) metres, clamped into the grid: floor((xy −
    origin) / cell), converted to ``dtype`` (if given) before the clamp to [0, G − 1]."""
    ij = torch.floor((xy - grid_origin(xy, cfg)) / cfg.cell_size)
    if dtype is not None:
        ij = ij.to(dtype)
    return ij.clamp(0, cfg.grid_size - 1)


def cell_centres(ij: Tensor, cfg: ModelConfig) -> Tensor:
    """Centres (..., 2) metres of the cells ``ij`` (..., 2) (float cell indices)."""
    return grid_origin(ij, cfg) + (ij + 0.5) * cfg.cell_size


def metres_to_grid(v: Tensor, cfg: ModelConfig) -> Tensor:
    """Continuous cell coordinate of a metric x or y (same shape): v / cell + G/2."""
    return v / cfg.cell_size + cfg.grid_size / 2


def grid_to_metres(c: Tensor, cfg: ModelConfig, size: int | None = None) -> Tensor:
    """Metric x or y of a continuous cell coordinate ``c`` on a grid of ``size`` cells per
    side (default G): (c − size/2) · cell."""
    size = cfg.grid_size if size is None else size
    return (c - size / 2) * cfg.cell_size
