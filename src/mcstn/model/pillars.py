"""Dynamic pillarization (design §2): points → non-empty pillars of a 32 × 32 BEV grid, batched.

Points are in the reference box's canonical frame (metres). Cell (ix, iy) covers
x ∈ [−cube_x + ix·cell, −cube_x + (ix+1)·cell), likewise y; flat cell id = iy·G + ix
(:mod:`mcstn.model.grid`).
Pillars of one sample are kept in raster (iy, ix) order, so the result does not depend on the
order or padding of the points. Tokens are padded to the batch's max pillar count with a mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.model.fastpath import FoldedWeights, linear_bn_relu, use_fused_path
from mcstn.model.grid import cell_centres, point_cells


@dataclass
class Pillars:
    """Padded non-empty pillars of a batch.

    features: (B, M, C) (zero on padded slots); mask: (B, M) bool, True = real pillar; cells:
    (B, M) long flat canvas index b·G·G + iy·G + ix for real pillars and B·G·G (a spare row) for
    padded ones, so ``cells % (G·G)`` is a pillar's grid cell iy·G + ix (0 on padding).
    """

    features: Tensor
    mask: Tensor
    cells: Tensor

    def with_features(self, features: Tensor) -> Pillars:
        return Pillars(features, self.mask, self.cells)


@dataclass
class PointAssignment:
    """Valid points of the batch, flattened: points (P, 3) metres, slot (P,) index into B·M."""

    points: Tensor
    slot: Tensor
    num_slots: int


def voxelize(
    points: Tensor, mask: Tensor | None, cfg: ModelConfig
) -> tuple[PointAssignment, Tensor, Tensor]:
    """Assign points (B, N, 3) to pillar slots; no per-pillar cap, no Python loop over samples.

    Returns (assignment, pillar mask (B, M), cells (B, M)).
    """
    B, N, _ = points.shape
    G = cfg.grid_size
    GG = G * G
    dev = points.device
    ij = point_cells(points[..., :2], cfg, torch.long)  # (B, N, 2)
    cell = ij[..., 1] * G + ij[..., 0]  # (B, N) iy*G + ix
    flat = (cell + torch.arange(B, device=dev)[:, None] * GG).reshape(-1)  # (B*N,)
    pts = points.reshape(-1, 3)
    if mask is not None:
        keep = mask.reshape(-1)
        flat = flat[keep]
        pts = pts[keep]
    occ = torch.zeros(B * GG, dtype=torch.bool, device=dev)
    occ[flat] = True
    occ2 = occ.view(B, GG)
    counts = occ2.sum(1)  # (B,) non-empty pillars per sample
    M = max(int(counts.max()), 1)
    rank = occ2.cumsum(1) - 1  # (B, GG) rank of an occupied cell within its sample
    slot_of_cell = (rank + torch.arange(B, device=dev)[:, None] * M).view(-1)  # (B*GG,)
    point_slot = slot_of_cell[flat]  # (P,)
    occ_idx = occ.nonzero().squeeze(1)  # (K,) occupied flat cells, raster order
    pillar_slot = slot_of_cell[occ_idx]  # (K,)
    cells = torch.full((B * M,), B * GG, dtype=torch.long, device=dev)
    cells[pillar_slot] = occ_idx
    cells = cells.view(B, M)
    pmask = torch.arange(M, device=dev)[None, :] < counts[:, None]  # (B, M)
    return PointAssignment(pts, point_slot, B * M), pmask, cells


class PillarEncoder(nn.Module):
    """9-feature point encoder + max pooling per pillar (simplified PointNet), design §2."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        c1, c2 = cfg.point_channels
        self.linear1 = nn.Linear(9, c1, bias=False)
        self.norm1 = nn.BatchNorm1d(c1, eps=cfg.bn_eps, momentum=cfg.bn_momentum)
        self.linear2 = nn.Linear(2 * c1, c2, bias=False)
        self.norm2 = nn.BatchNorm1d(c2, eps=cfg.bn_eps, momentum=cfg.bn_momentum)
        self._folded1, self._folded2 = FoldedWeights(), FoldedWeights()  # inference caches

    def _layer(self, x: Tensor, linear: nn.Linear, norm: nn.BatchNorm1d, cache) -> Tensor:
        """relu(norm(linear(x))) over (P, C) rows; the BatchNorm is folded at inference."""
        if use_fused_path(self):
            return linear_bn_relu(x, linear, norm, cache)
        return torch.relu(norm(linear(x)))

    def decorate(self, a: PointAssignment) -> Tensor:
        """Per-point features (P, 9): xyz; offset to pillar mean; offset to cell centre (z 0)."""
        cfg = self.cfg
        pts, slot = a.points, a.slot
        sums = pts.new_zeros(a.num_slots, 3).index_add_(0, slot, pts)
        cnt = pts.new_zeros(a.num_slots).index_add_(0, slot, pts.new_ones(slot.shape[0]))
        mean = sums / cnt.clamp_min(1.0)[:, None]  # (B*M, 3)
        centre = cell_centres(point_cells(pts[:, :2], cfg), cfg)  # (P, 2)
        return torch.cat([pts, pts - mean[slot], pts[:, :2] - centre, pts[:, 2:3]], dim=1)

    @staticmethod
    def _pool(x: Tensor, slot: Tensor, num_slots: int) -> Tensor:
        out = x.new_zeros(num_slots, x.shape[1])
        return out.scatter_reduce_(0, slot[:, None].expand_as(x), x, "amax", include_self=False)

    def _second_layer(self, h: Tensor, pooled: Tensor, slot: Tensor) -> Tensor:
        """relu(norm2(linear2([h ‖ pooled[slot]]))) without the (P, 2·c1) concatenation: the
        pooled half of linear2 (and its bias) runs once per pillar slot, is gathered per
        point, and the point half accumulates into the gathered rows in place (no broadcast
        copy of the bias, no separate add: the encoder ran 7 % faster, benchmarks/RESULTS.md
        item 21). h (P, c1) point features, pooled (S, c1) per slot, slot (P,) → (P, c2)."""
        c1 = h.shape[1]
        fused = use_fused_path(self)
        if fused:  # BatchNorm folded into the weights
            weight, bias = self._folded2.fold(self.linear2.weight, self.linear2.bias, self.norm2)
        else:
            weight, bias = self.linear2.weight, self.linear2.bias
        pooled_half = weight[:, c1:].T  # (c1, c2)
        if bias is None:
            per_slot = pooled @ pooled_half  # (S, c2)
        else:
            per_slot = torch.addmm(bias, pooled, pooled_half)
        out = per_slot.index_select(0, slot)  # (P, c2)
        # in place, so autocast skips it: the operands follow the per-slot product's dtype
        out = out.addmm_(h.to(out.dtype), weight[:, :c1].T.to(out.dtype))
        if fused:
            return out.relu_()
        return torch.relu(self.norm2(out))

    def encode(self, a: PointAssignment) -> Tensor:
        """Point features pooled per pillar slot: (num_slots, c2) (zero for empty slots)."""
        x = self.decorate(a)  # (P, 9)
        h = self._layer(x, self.linear1, self.norm1, self._folded1)  # (P, c1)
        pooled = self._pool(h, a.slot, a.num_slots)  # (B*M, c1)
        h = self._second_layer(h, pooled, a.slot)  # (P, c2)
        return self._pool(h, a.slot, a.num_slots)  # (B*M, c2)

    # the encoder runs eagerly under torch.compile: its pillar count is data-dependent and
    # Inductor (torch 2.13) fails to generate code for its scatters with dynamic shapes
    @torch.compiler.disable
    def forward(self, points: Tensor, mask: Tensor | None = None) -> Pillars:
        """points (B, N, 3) metres, mask (B, N) bool → Pillars with (B, M, C) features."""
        B = points.shape[0]
        a, pmask, cells = voxelize(points, mask, self.cfg)
        feats = self.encode(a).view(B, -1, self.linear2.out_features)  # (B, M, c2)
        return Pillars(feats, pmask, cells)

    @torch.compiler.disable
    def forward_pair(
        self, first: Tensor, first_mask: Tensor | None, second: Tensor, second_mask: Tensor | None
    ) -> tuple[Pillars, Pillars]:
        """Both branches of the Siamese encoder: (forward(first), forward(second)).

        At inference the point-wise layers run once over the points of both clouds (every
        step is per point or per pillar, and the BatchNorms use their running statistics, so
        this is exact); in training each cloud keeps its own batch statistics.
        """
        if not use_fused_path(self):
            return self(first, first_mask), self(second, second_mask)
        a1, mask1, cells1 = voxelize(first, first_mask, self.cfg)
        a2, mask2, cells2 = voxelize(second, second_mask, self.cfg)
        joint = PointAssignment(
            torch.cat([a1.points, a2.points]),
            torch.cat([a1.slot, a2.slot + a1.num_slots]),
            a1.num_slots + a2.num_slots,
        )
        feats = self.encode(joint)  # (S1 + S2, c2)
        c = feats.shape[1]
        f1 = feats[: a1.num_slots].view(first.shape[0], -1, c)
        f2 = feats[a1.num_slots :].view(second.shape[0], -1, c)
        return Pillars(f1, mask1, cells1), Pillars(f2, mask2, cells2)
