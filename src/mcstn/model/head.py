"""V2B detection head (SPEC §2 Head): two-branch neck + heatmap / offset-yaw / z outputs."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.model.bev import conv_bn_relu


def _output(cin: int, mid: int, cout: int, bias: float | None = None) -> nn.Sequential:
    head = nn.Sequential(
        nn.Conv2d(cin, mid, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(mid, cout, 1)
    )
    if bias is not None:
        nn.init.constant_(head[-1].bias, bias)
    return head


class V2BHead(nn.Module):
    """(B, C, G, G) BEV → {"heatmap": (B,1,G,G) logits, "offset": (B,3,G,G), "z": (B,1,G,G)}.

    offset = (Δx, Δy in cells, Δyaw in cfg.loss.yaw_unit); z in metres.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        c = cfg.feature_dim
        self.branch_a = conv_bn_relu(c, c, 1)
        self.branch_b = nn.Sequential(
            conv_bn_relu(c, c, 3, stride=2),
            conv_bn_relu(c, c, 3),
            conv_bn_relu(c, c, 3),
            nn.ConvTranspose2d(c, c, 2, stride=2, bias=False),
            nn.BatchNorm2d(c),
            nn.ReLU(inplace=True),
        )
        self.fuse = conv_bn_relu(2 * c, c, 1)
        m = cfg.head_channels
        self.heatmap = _output(c, m, 1, bias=cfg.heatmap_bias)
        self.offset = _output(c, m, 3)
        self.z = _output(c, m, 1)

    def forward(self, x: Tensor) -> dict[str, Tensor]:
        x = self.fuse(torch.cat([self.branch_a(x), self.branch_b(x)], dim=1))  # (B, C, G, G)
        return {"heatmap": self.heatmap(x), "offset": self.offset(x), "z": self.z(x)}
