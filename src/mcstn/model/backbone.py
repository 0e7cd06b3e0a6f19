"""Multi-stage Siamese transformer on sparse pillars (design §2, ablations §5).

Stage i: Ŝ = SA_i(S_in); T̂ = SA_i(T_in) (same weights); S̃ = CA_i(Ŝ ← T̂).
Two-way fusion adds, per correlating stage, T̂ ← CA'_i(T̂ ← Ŝ) before the search cross-attention
(so the search reads the fused template). The search never changes the template in one-way
fusion. Template input of every stage: T0 ("reread", the release) or the previous stage's
template output ("updated"). Dense connection: S_in,i = S0 + Σ_{j<i} S̃_j; localization input
S0 + Σ_j S̃_j; "none": S_in,i = S̃_{i−1}, localization input S̃_last.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.model.attention import AttentionModule
from mcstn.model.pillars import Pillars


def _padding_mask(mask: Tensor) -> Tensor | None:
    """The token mask (B, M), or None where no token is padding (one sample; equal pillar
    counts), which lets the attention skip its masking. Kept as a tensor while tracing or
    compiling, where the graph must not depend on the example's padding."""
    if torch.jit.is_tracing() or torch.compiler.is_compiling() or not bool(mask.all()):
        return mask
    return None


class Stage(nn.Module):
    """One stage: shared self-attention, optional cross-attention(s)."""

    def __init__(self, dim: int, num_heads: int, cross: bool, two_way: bool, grid_size: int = 32):
        super().__init__()

        def attention() -> AttentionModule:
            return AttentionModule(dim, num_heads, grid_size)

        self.self_attn = attention()
        self.cross_attn = attention() if cross else None
        self.template_cross_attn = attention() if cross and two_way else None

    @property
    def correlates(self) -> bool:
        return self.cross_attn is not None

    def forward(
        self,
        s: Tensor,
        s_cells: Tensor,
        s_mask: Tensor | None,
        t: Tensor | None,
        t_cells: Tensor,
        t_mask: Tensor | None,
    ) -> tuple[Tensor, Tensor | None]:
        """s (B, Ms, C), t (B, Mt, C) or None (template not needed), *_cells (B, M) grid cells
        iy·G + ix → (S̃, T̂)."""
        if t is None:
            s_hat, t_hat = self.self_attn(s, s_cells, s_mask), None
        else:
            s_hat, t_hat = self.self_attn.forward_siamese(s, s_cells, s_mask, t, t_cells, t_mask)
        if self.cross_attn is None:
            return s_hat, t_hat
        if self.template_cross_attn is not None:
            t_hat = self.template_cross_attn(
                t_hat, t_cells, t_mask, source=s_hat, source_mask=s_mask
            )
        s_out = self.cross_attn(s_hat, s_cells, s_mask, source=t_hat, source_mask=t_mask)
        return s_out, t_hat


class Backbone(nn.Module):
    """Stages with dense connection; returns localization features per requested stage."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        n = cfg.num_stages
        dim = cfg.feature_dim
        self.stages = nn.ModuleList(
            Stage(
                dim,
                cfg.num_heads,
                cross=cfg.correlation == "multi" or i == n - 1,
                two_way=cfg.fusion == "two_way",
                grid_size=cfg.grid_size,
            )
            for i in range(n)
        )
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Xavier-uniform for every ≥2-D weight of the attention stages (design §2 Init)."""
        for p in self.parameters():
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)

    def forward(self, search: Pillars, template: Pillars, all_stages: bool = False) -> list[Tensor]:
        """→ list of (B, Ms, C) localization features: every stage if all_stages, else last."""
        cfg = self.cfg
        dense = cfg.dense != "none"
        reread = cfg.template_update == "reread"
        s0, t0 = search.features, template.features
        # grid cell of each token: Pillars.cells without the sample offset (padding → cell 0)
        cells_per_sample = cfg.grid_size**2
        s_cells, t_cells = search.cells % cells_per_sample, template.cells % cells_per_sample
        s_mask, t_mask = _padding_mask(search.mask), _padding_mask(template.mask)
        acc = s0  # S0 + Σ S̃_j (dense)
        s_in, t_in = s0, t0
        outs: list[Tensor] = []
        n = len(self.stages)
        for i, stage in enumerate(self.stages):
            last = i == n - 1
            # the template SA output is only needed when this stage correlates or feeds the next
            need_t = stage.correlates or (not reread and not last)
            s_out, t_out = stage(
                s_in, s_cells, s_mask, t_in if need_t else None, t_cells, t_mask,
            )  # fmt: skip
            if dense:
                acc = acc + s_out
                s_in = acc
            else:
                s_in = s_out
            if last or all_stages:
                outs.append(s_in)
            if not reread and t_out is not None:
                t_in = t_out
        return outs
