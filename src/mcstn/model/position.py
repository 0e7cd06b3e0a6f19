"""Learned positional encoding of pillars (design §2): MLP on integer grid indices."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mcstn.model.fastpath import DerivedWeights, use_fused_path


class PositionEncoding(nn.Module):
    """Linear(3→C) → ReLU → Linear(C→C) on (ix, iy, 0) grid indices as floats (cells).

    A pillar's input is one of the G² cells, so ``at_cells`` evaluates the MLP once per cell
    of the grid (a (G², C) table) and gathers a row per token. That is the same function
    with G² rows through the MLP instead of one per token (B·M, several times G² when training),
    and, at inference, a table cached until a weight changes.
    """

    def __init__(self, dim: int, grid_size: int, in_dim: int = 3):
        super().__init__()
        self.grid_size = grid_size
        self.mlp = nn.Sequential(nn.Linear(in_dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))
        self._table = DerivedWeights()  # inference cache of table()

    def forward(self, coords: Tensor) -> Tensor:
        """coords (B, M, 3) → (B, M, C)."""
        return self.mlp(coords)

    def grid_coords(self, device: torch.device, dtype: torch.dtype) -> Tensor:
        """(G², 3): row iy·G + ix holds (ix, iy, 0), the coordinates of that cell's pillar."""
        G = self.grid_size
        cell = torch.arange(G * G, device=device)
        return torch.stack([cell % G, cell // G, torch.zeros_like(cell)], dim=1).to(dtype)

    def table(self) -> Tensor:
        """(G², C): the encoding of every grid cell (row iy·G + ix)."""
        weight = self.mlp[0].weight

        def compute(*_):  # in the weights' dtype also under autocast: the table is cached
            with torch.autocast(weight.device.type, enabled=False):
                return self.mlp(self.grid_coords(weight.device, weight.dtype))

        if use_fused_path(self):
            return self._table.get(compute, *(p for p in self.mlp.parameters()))
        return compute()

    def at_cells(self, cells: Tensor) -> Tensor:
        """cells (B, M) long grid cell iy·G + ix of each token → (B, M, C), equal to
        ``forward`` on the tokens' (ix, iy, 0)."""
        return F.embedding(cells, self.table())
