"""The BEV grid helpers equal the arithmetic they replaced, bit for bit."""

from __future__ import annotations

import torch

from mcstn.config.schema import ModelConfig
from mcstn.model.grid import cell_centres, grid_to_metres, metres_to_grid, point_cells


def _points() -> torch.Tensor:
    cfg = ModelConfig()
    g = torch.Generator().manual_seed(0)
    xy = (torch.rand(4000, 2, generator=g) * 2 - 1) * 6.0  # inside and outside the cube
    edges = torch.arange(-cfg.grid_size, cfg.grid_size + 1) * cfg.cell_size / 2
    on_edges = torch.stack([edges, edges.flip(0)], 1)
    return torch.cat([xy, on_edges, torch.tensor([[float("inf"), -float("inf")]])]).float()


def test_point_cells_equal_the_pillar_formula():
    cfg = ModelConfig()
    xy = _points()
    origin = xy.new_tensor([-cfg.cube[0], -cfg.cube[1]])
    floor = torch.floor((xy - origin) / cfg.cell_size)
    assert torch.equal(point_cells(xy, cfg), floor.clamp(0, cfg.grid_size - 1))
    as_long = point_cells(xy, cfg, torch.long)
    assert as_long.dtype == torch.long
    assert torch.equal(as_long, floor.long().clamp_(0, cfg.grid_size - 1))
    ij = point_cells(xy, cfg)
    assert torch.equal(cell_centres(ij, cfg), origin + (ij + 0.5) * cfg.cell_size)


def test_centre_relative_conversions_equal_their_formulas():
    cfg = ModelConfig()
    v = _points()[:-1, 0]
    assert torch.equal(metres_to_grid(v, cfg), v / cfg.cell_size + cfg.grid_size / 2)
    c = metres_to_grid(v, cfg)
    assert torch.equal(grid_to_metres(c, cfg), (c - cfg.grid_size / 2) * cfg.cell_size)
    assert torch.equal(grid_to_metres(c, cfg, 8), (c - 8 / 2) * cfg.cell_size)
    assert torch.allclose(grid_to_metres(c, cfg), v, atol=1e-5)
