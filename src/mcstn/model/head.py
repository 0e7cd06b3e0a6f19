"""V2B detection head (design §2 Head): two-branch neck + heatmap / offset-yaw / z outputs."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.model.bev import conv_bn_relu
from mcstn.model.fastpath import (
    DerivedWeights,
    FoldedWeights,
    conv_relu,
    deconv_bn_relu,
    from_pixels,
    pack_conv_weight,
    packed_conv_applies,
    pixels,
    use_fused_path,
)


def _output(cin: int, mid: int, cout: int, bias: float | None = None) -> nn.Sequential:
    head = nn.Sequential(
        nn.Conv2d(cin, mid, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(mid, cout, 1)
    )
    if bias is not None:
        nn.init.constant_(head[-1].bias, bias)
    return head


def neighbourhood(x: Tensor, index: Tensor, size: int) -> Tensor:
    """(B, C, size, size) window of x (B, C, H, W) centred on flat cell ``index`` (B,)
    (iy·W + ix); zero outside the canvas, as under the convs' zero padding. ``size`` is odd."""
    B, C, H, W = x.shape
    r = size // 2
    steps = torch.arange(-r, r + 1, device=x.device)
    rows = torch.div(index, W, rounding_mode="floor")[:, None] + steps  # (B, size)
    cols = (index % W)[:, None] + steps
    inside = ((rows >= 0) & (rows < H))[:, :, None] & ((cols >= 0) & (cols < W))[:, None, :]
    b = torch.arange(B, device=x.device)[:, None, None]
    window = x[b, :, rows.clamp(0, H - 1)[:, :, None], cols.clamp(0, W - 1)[:, None, :]]
    return (window * inside[..., None].to(x.dtype)).permute(0, 3, 1, 2)  # (B, C, size, size)


def output_at(output: nn.Sequential, x: Tensor, index: Tensor) -> Tensor:
    """An ``_output`` head (k×k 'same' conv → ReLU → 1×1 conv) evaluated at one cell per
    sample: x (B, C, G, G), index (B,) → (B, cout)."""
    conv, _, project = output
    window = neighbourhood(x, index, conv.kernel_size[0])  # (B, C, k, k)
    hidden = torch.relu(F.conv2d(window, conv.weight, conv.bias, dilation=conv.dilation))
    return project(hidden).flatten(1)  # (B, cout)


def _merge_outputs(*sources: Tensor) -> tuple[tuple[Tensor, Tensor], tuple[Tensor, Tensor]]:
    """(conv weight, bias), (1×1 weight, bias) of the output heads stacked: sources are
    (k×k weight, bias, 1×1 weight, bias) per head; the 1×1 weight is block-diagonal."""
    heads = [sources[i : i + 4] for i in range(0, len(sources), 4)]
    conv_weight = torch.cat([h[0] for h in heads])  # (n·m, C, k, k)
    conv_bias = torch.cat([h[1] for h in heads])
    outs = [h[2].shape[0] for h in heads]
    mids = [h[2].shape[1] for h in heads]
    project = conv_weight.new_zeros(sum(outs), sum(mids), 1, 1)
    row = col = 0
    for (_, _, weight, _), out, mid in zip(heads, outs, mids):
        project[row : row + out, col : col + mid] = weight
        row, col = row + out, col + mid
    cl = torch.channels_last
    return (
        (conv_weight.contiguous(memory_format=cl), conv_bias),
        (project.contiguous(memory_format=cl), torch.cat([h[3] for h in heads])),
    )


def _pointwise_projection(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    """A 1×1 conv as a matrix product over the pixels: x (B, C, H, W), weight (O, C, 1, 1)
    → (B, O, H, W) channels-last. In training the input gradient then keeps x's channels-last
    layout; a 1×1 conv returned it in NCHW, and a ReLU backward on mixed layouts measured
    18 ms against 2.3 ms on one layout (batch 32, 192 channels, 2 CPU cores). At inference the
    product took 52 µs against the conv's 76 µs for 192 → 5 channels and 13 µs against 47 µs
    for 64 → 1 (one 32 × 32 canvas; benchmarks/RESULTS.md item 20)."""
    B, _, H, W = x.shape
    out = torch.addmm(bias, pixels(x), weight.flatten(1).T)  # (B·H·W, O)
    return from_pixels(out, B, H, W)


class DownUpBranch(nn.Sequential):
    """Stride-2 Conv3×3 → 2 × Conv3×3 (each + BN + ReLU) → 2×2 deconv back to G×G + BN + ReLU.

    Children 0–5 keep the keys of the plain ``nn.Sequential``; at inference the deconvolution
    runs as a matrix product with its BatchNorm folded in.
    """

    def __init__(self, c: int):
        super().__init__(
            conv_bn_relu(c, c, 3, stride=2),
            conv_bn_relu(c, c, 3),
            conv_bn_relu(c, c, 3),
            nn.ConvTranspose2d(c, c, 2, stride=2, bias=False),
            nn.BatchNorm2d(c),
            nn.ReLU(inplace=True),
        )
        self._folded = FoldedWeights()

    def forward(self, x: Tensor) -> Tensor:
        if not use_fused_path(self):
            return super().forward(x)
        for i in range(3):
            x = self[i](x)
        return deconv_bn_relu(x, self[3], self[4], self._folded)


class V2BHead(nn.Module):
    """(B, C, G, G) BEV → {"heatmap": (B,1,G,G) logits, "offset": (B,3,G,G), "z": (B,1,G,G)}.

    offset = (Δx, Δy in cells, Δyaw in cfg.loss.yaw_unit); z in metres.
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        c = cfg.feature_dim
        self.branch_a = conv_bn_relu(c, c, 1)
        self.branch_b = DownUpBranch(c)
        self.fuse = conv_bn_relu(2 * c, c, 1)
        m = cfg.head_channels
        self.heatmap = _output(c, m, 1, bias=cfg.heatmap_bias)
        self.offset = _output(c, m, 3)
        self.z = _output(c, m, 1)
        self._merged = DerivedWeights()  # inference cache of the merged output convs
        self._heatmap_conv = DerivedWeights()  # inference cache of forward_peak's packed conv

    def neck(self, x: Tensor) -> Tensor:
        """(B, C, G, G) BEV → (B, C, G, G) fused two-branch features."""
        branches = [self.branch_a(x), self.branch_b(x)]
        if (self.training or use_fused_path(self)) and all(
            b.is_contiguous(memory_format=torch.channels_last) for b in branches
        ):
            return self.fuse.pointwise(branches)  # the 1×1 fuse without the concatenation
        return self.fuse(torch.cat(branches, dim=1))

    def forward(self, x: Tensor) -> dict[str, Tensor]:
        return self.outputs(self.neck(x))

    def outputs(self, x: Tensor) -> dict[str, Tensor]:
        """(B, C, G, G) neck features → the three output maps (see the class docstring)."""
        if self.training or use_fused_path(self):
            return self._outputs_merged(x)
        return {"heatmap": self.heatmap(x), "offset": self.offset(x), "z": self.z(x)}

    def _outputs_merged(self, x: Tensor) -> dict[str, Tensor]:
        """The three output heads as one k×k conv (3·m channels) and one block-diagonal 1×1
        conv: the same maps, with two convs instead of six. Training builds the merged
        weights every call (gradients flow to each head's own parameters); inference caches
        them."""
        heads = (self.heatmap, self.offset, self.z)
        sources = [t for h in heads for t in (h[0].weight, h[0].bias, h[2].weight, h[2].bias)]
        first = self.heatmap[0]  # the heads' k×k convs share its geometry
        if not use_fused_path(self):
            conv, project = _merge_outputs(*sources)
        elif packed_conv_applies(x, *sources):
            shape = tuple(x.shape[1:])

            def merge_and_pack(*sources):
                (weight, bias), project = _merge_outputs(*sources)
                return (pack_conv_weight(weight, first, shape), bias), project

            conv, project = self._merged.get(merge_and_pack, *sources, extra=("packed", shape))
        else:
            conv, project = self._merged.get(_merge_outputs, *sources)
        hidden = conv_relu(x, first, *conv)  # (B, 3·m, G, G), channels-last
        out = _pointwise_projection(hidden, *project)  # (B, 1 + 3 + 1, G, G)
        heatmap, offset, z = out.split([h[2].out_channels for h in heads], dim=1)
        return {"heatmap": heatmap, "offset": offset, "z": z}

    def forward_peak(self, x: Tensor) -> dict[str, Tensor]:
        """Full heatmap, offset and z at its arg-max cell only (what decoding reads).

        → {"heatmap": (B,1,G,G) logits, "index": (B,) flat arg-max cell iy·G + ix,
        "offset": (B, 3), "z": (B,)}. The output convs run on the cell's 3×3 neighbourhood, so
        the values equal the full maps' at that cell; the offset and z maps are never built.
        """
        x = self.neck(x)
        conv, _, project = self.heatmap
        weight = conv.weight
        if use_fused_path(self) and packed_conv_applies(x, weight):
            shape = tuple(x.shape[1:])
            weight = self._heatmap_conv.get(
                lambda w: pack_conv_weight(w, conv, shape), weight, extra=(shape,)
            )
        hidden = conv_relu(x, conv, weight, conv.bias)  # (B, m, G, G)
        heatmap = _pointwise_projection(hidden, project.weight, project.bias)
        index = heatmap.flatten(1).argmax(dim=1)  # (B,)
        return {
            "heatmap": heatmap,
            "index": index,
            "offset": output_at(self.offset, x, index),
            "z": output_at(self.z, x, index)[:, 0],
        }
