"""Learned positional encoding of pillars (SPEC §2): MLP on integer grid indices."""

from __future__ import annotations

from torch import Tensor, nn


class PositionEncoding(nn.Module):
    """Linear(3→C) → ReLU → Linear(C→C) on (ix, iy, 0) grid indices as floats (cells)."""

    def __init__(self, dim: int, in_dim: int = 3):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(in_dim, dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))

    def forward(self, coords: Tensor) -> Tensor:
        """coords (B, M, 3) → (B, M, C)."""
        return self.mlp(coords)
