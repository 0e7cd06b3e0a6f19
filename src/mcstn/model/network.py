"""The MCSTN network (design §2): pillars → Siamese transformer stages → BEV → V2B head."""

from __future__ import annotations

import copy

import torch
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.model.backbone import Backbone
from mcstn.model.bev import BEVEncoder
from mcstn.model.head import V2BHead
from mcstn.model.pillars import PillarEncoder


class MCSTN(nn.Module):
    """Multi-correlation Siamese transformer tracker.

    forward(template (B, Nt, 3), search (B, Ns, 3), masks (B, N) bool | None) with points in the
    reference box's canonical frame (metres) → list of {"heatmap" (B,1,G,G) logits,
    "offset" (B,3,G,G) (Δx, Δy cells, Δyaw), "z" (B,1,G,G) metres}. Training: one dict per
    supervised stage (multi-correlation with α > 0: every stage), last stage last; eval: [last].
    """

    def __init__(self, cfg: ModelConfig | None = None):
        super().__init__()
        cfg = copy.deepcopy(cfg) if cfg is not None else ModelConfig()
        cfg.validate()
        self.cfg = cfg
        self.encoder = PillarEncoder(cfg)  # shared by both branches
        self.backbone = Backbone(cfg)
        self.bev = BEVEncoder(cfg)  # shared by all stages
        self.head = V2BHead(cfg)  # shared by all stages
        # the BEV canvas is channels-last; conv weights in the same layout avoid a per-call
        # re-layout (state-dict keys and values are unchanged)
        self.bev.to(memory_format=torch.channels_last)
        self.head.to(memory_format=torch.channels_last)

    @property
    def deep_supervision(self) -> bool:
        """Whether training returns every stage (multi-correlation and α > 0)."""
        cfg = self.cfg
        return (
            cfg.correlation == "multi"
            and cfg.num_stages > 1
            and cfg.loss.deep_supervision_weight > 0
        )

    def bev_features(
        self,
        template: Tensor,
        search: Tensor,
        template_mask=None,
        search_mask=None,
        all_stages=False,
    ) -> list[Tensor]:
        """Pillars → stages → BEV canvases: one (B, C, G, G) per returned stage (the last, or
        every stage with ``all_stages``)."""
        dtype = self.encoder.linear1.weight.dtype  # accept float64 / numpy-born points
        template, search = template.to(dtype), search.to(dtype)
        t, s = self.encoder.forward_pair(template, template_mask, search, search_mask)
        # Pillars: t (B, Mt, C), s (B, Ms, C)
        feats = self.backbone(s, t, all_stages=all_stages)
        return [self.bev(f, s.cells) for f in feats]

    def forward(
        self,
        template: Tensor,
        search: Tensor,
        template_mask: Tensor | None = None,
        search_mask: Tensor | None = None,
    ) -> list[dict[str, Tensor]]:
        all_stages = self.training and self.deep_supervision
        canvases = self.bev_features(template, search, template_mask, search_mask, all_stages)
        return [self.head(canvas) for canvas in canvases]

    def forward_peak(
        self,
        template: Tensor,
        search: Tensor,
        template_mask: Tensor | None = None,
        search_mask: Tensor | None = None,
    ) -> dict[str, Tensor]:
        """What tracking reads: the last stage's heatmap and its offset and z at the arg-max cell
        (``V2BHead.forward_peak``; decode with ``decode_peak``). Same inputs as forward."""
        canvas = self.bev_features(template, search, template_mask, search_mask)[-1]
        return self.head.forward_peak(canvas)
