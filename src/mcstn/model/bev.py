"""Pillars → BEV canvas and the densely summed dilated convolutions (design §2 BEV)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.model.fastpath import ConvBNReLU, FoldedWeights, use_fused_path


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


def sparse_conv_bn_relu(
    features: Tensor,
    cells: Tensor,
    block: ConvBNReLU,
    grid_size: int,
    cache: FoldedWeights | None = None,
) -> Tensor:
    """``block(scatter_to_bev(features, cells))`` computed from the pillars alone (inference).

    The canvas is zero outside the pillars, so a k×k conv is a sum over pillars: pillar q
    adds W[:, :, ky, kx]·f_q to the output cell q − ((ky, kx) − k//2)·dilation. One product
    (K, C) @ (C, k²·O) and one index_add give the conv at K ≪ G² pillars without touching the
    empty cells. features (B, M, C), cells (B, M) (B·G·G = padding) → (B, O, G, G) channels-last.
    ``cache`` keeps the folded, re-laid-out kernel between calls (one cache per block).
    """
    conv = block[0]
    out_ch, in_ch, k, _ = conv.weight.shape

    def as_kernel(weight: Tensor, bias: Tensor):  # (O, C, k, k) → (C, k·k·O), columns (ky, kx, o)
        return weight.permute(1, 2, 3, 0).reshape(in_ch, k * k * out_ch), bias

    cache = cache if cache is not None else FoldedWeights()
    kernel, bias = cache.fold(conv.weight, conv.bias, block[1], prepare=as_kernel)
    B, M, C = features.shape
    G, GG = grid_size, grid_size * grid_size
    cell = cells.reshape(-1)  # (K,) b·G·G + iy·G + ix; B·G·G on padding (K = B·M)
    rows = features.reshape(B * M, C)  # (K, C)
    taps = torch.arange(k, device=cell.device)
    shift = (taps - k // 2) * conv.dilation[0]  # (k,) cells
    b, local = torch.div(cell, GG, rounding_mode="floor"), cell % GG
    oy = torch.div(local, G, rounding_mode="floor")[:, None] - shift  # (K, k) output rows
    ox = (local % G)[:, None] - shift  # (K, k) output columns
    inside = ((oy >= 0) & (oy < G))[:, :, None] & ((ox >= 0) & (ox < G))[:, None, :]  # (K,k,k)
    inside &= (cell < B * GG)[:, None, None]  # padded slots contribute nowhere
    target = b[:, None, None] * GG + oy[:, :, None] * G + ox[:, None, :]  # (K, k, k)
    # taps that fall off the canvas (or come from padding) go to a spare last row: no
    # boolean indexing, one index_add over every tap
    target = torch.where(inside, target, B * GG)
    contributions = (rows @ kernel.to(rows.dtype)).view(-1, out_ch)  # (K·k·k, O)
    canvas = rows.new_zeros(B * GG + 1, out_ch)
    canvas.index_add_(0, target.view(-1), contributions)
    canvas = canvas[: B * GG].add_(bias.to(canvas.dtype)).relu_()
    return canvas.view(B, G, G, out_ch).permute(0, 3, 1, 2)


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
        self._sparse_kernel = FoldedWeights()  # inference cache of the first conv's sparse form

    def forward(self, features: Tensor, cells: Tensor) -> Tensor:
        """features (B, M, C), cells (B, M) → (B, C, G, G)."""
        # (B, G, G, C) storage viewed as NCHW is channels_last already: faster convs on CPU
        y = scatter_to_bev(features, cells, self.grid_size).contiguous(
            memory_format=torch.channels_last
        )
        convs = list(self.convs)
        if use_fused_path(self) and self._sparse_input_pays(cells):
            first = convs.pop(0)
            out = sparse_conv_bn_relu(features, cells, first, self.grid_size, self._sparse_kernel)
            y = y + out if self.dense else out
        for conv in convs:
            y = y + conv(y) if self.dense else conv(y)
        return y

    def _sparse_input_pays(self, cells: Tensor) -> bool:
        """Whether the first conv should read the pillars instead of the canvas: at most half
        of the cells occupied for one sample, a third per sample for a batch (pillar slots
        padded to the batch's largest count). The sparse form's cost grows with the pillar
        count and its scatter-add is single-threaded. On 2 CPU cores it broke even with the
        dense conv at about three quarters of the cells for one sample and about two fifths
        per sample at batch 32; the thresholds leave a margin (``python
        benchmarks/fastpaths.py``, benchmarks/RESULTS.md items 15 and 16)."""
        batch, slots = cells.shape
        cells_per_sample = self.grid_size**2
        limit = cells_per_sample // 2 if batch == 1 else cells_per_sample // 3
        # under autocast the scatter-add would sum in bfloat16; the conv accumulates in float32
        return slots <= limit and not torch.is_autocast_enabled(cells.device.type)


__all__ = ["BEVEncoder", "conv_bn_relu", "scatter_to_bev"]
