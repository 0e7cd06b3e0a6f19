"""Pillars → BEV canvas and the densely summed dilated convolutions (SPEC §2 BEV)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.model.fusion import ConvBNReLU


def scatter_to_bev(features: Tensor, cells: Tensor, grid_size: int) -> Tensor:
    """features (B, M, C) at flat cells (B, M) (b·G·G + iy·G + ix; B·G·G = padding) → (B, C, G, G).

    Empty cells are zero; canvas layout [b, c, iy, ix].
    """
    B, M, C = features.shape
    GG = grid_size * grid_size
    canvas = features.new_zeros(B * GG + 1, C)
    canvas = canvas.index_copy(0, cells.reshape(-1), features.reshape(B * M, C))
    return canvas[: B * GG].view(B, grid_size, grid_size, C).permute(0, 3, 1, 2)


def conv_bn_relu(cin: int, cout: int, k: int = 3, stride: int = 1, dilation: int = 1) -> ConvBNReLU:
    """Conv (k×k, 'same' padding for stride 1) → BatchNorm → ReLU; BatchNorm folded at inference."""
    return ConvBNReLU(cin, cout, k, stride=stride, dilation=dilation)


class BEVEncoder(nn.Module):
    """Conv3×3 + BN + ReLU with dilations (1, 1, 2).

    Dense (dense = stages_localization): y_k = y_{k−1} + c_k(y_{k−1}), y_0 = canvas, i.e. every
    conv sees the canvas plus all previous conv outputs. Otherwise a plain chain.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        c = cfg.feature_dim
        self.grid_size = cfg.grid_size
        self.dense = cfg.dense == "stages_localization"
        self.convs = nn.ModuleList(conv_bn_relu(c, c, 3, dilation=d) for d in cfg.bev_dilations)

    def forward(self, features: Tensor, cells: Tensor) -> Tensor:
        """features (B, M, C), cells (B, M) → (B, C, G, G)."""
        # (B, G, G, C) storage viewed as NCHW is channels_last already: faster convs on CPU
        y = scatter_to_bev(features, cells, self.grid_size).contiguous(
            memory_format=torch.channels_last
        )
        for conv in self.convs:
            y = y + conv(y) if self.dense else conv(y)
        return y


__all__ = ["BEVEncoder", "conv_bn_relu", "scatter_to_bev"]
