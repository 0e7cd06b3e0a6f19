"""Per-object heads at tracking time (first-frame adaptation, design §3.5): the shared
network's BEV canvases for the whole batch, then each input's own head.

An object's own head is either a whole :class:`~mcstn.model.head.V2BHead` (the whole head
adapted: run once per object) or its :class:`OutputHeads` (the neck stayed the shared one:
the neck runs batched and the output heads of all inputs run as one grouped convolution).
Both give what ``V2BHead.forward_peak`` gives (decode with ``decode_peak``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mcstn.model.head import neighbourhood


class OutputHeads(nn.Module):
    """The heatmap, offset and z output heads of a V2B head (each k×k conv → ReLU → 1×1 conv),
    an object's own on the shared neck."""

    def __init__(self, heatmap: nn.Sequential, offset: nn.Sequential, z: nn.Sequential):
        super().__init__()
        self.heatmap, self.offset, self.z = heatmap, offset, z


def _stacked(outputs: list[nn.Sequential]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """(B, m, C, k, k), (B, m), (B, cout, m), (B, cout) weights of B output heads."""
    return (
        torch.stack([o[0].weight for o in outputs]),
        torch.stack([o[0].bias for o in outputs]),
        torch.stack([o[2].weight.flatten(1) for o in outputs]),
        torch.stack([o[2].bias for o in outputs]),
    )


def _full_map(outputs: list[nn.Sequential], x: Tensor) -> Tensor:
    """Each sample's own output head on its own features x (B, C, G, G) → (B, cout, G, G):
    the k×k convs of all heads as one grouped convolution."""
    conv = outputs[0][0]
    weight, bias, project, project_bias = _stacked(outputs)
    B, C, G, W = x.shape
    grouped = x.contiguous().reshape(1, B * C, G, W)
    hidden = F.conv2d(
        grouped,
        weight.flatten(0, 1),
        bias.flatten(),
        conv.stride,
        conv.padding,
        conv.dilation,
        groups=B,
    )
    hidden = hidden.relu_().reshape(B, -1, G, W)  # (B, m, G, G)
    return torch.einsum("bmhw,bom->bohw", hidden, project) + project_bias[:, :, None, None]


def _at_cell(outputs: list[nn.Sequential], x: Tensor, index: Tensor) -> Tensor:
    """Each sample's own output head at its flat cell ``index`` (B,) → (B, cout)."""
    weight, bias, project, project_bias = _stacked(outputs)
    window = neighbourhood(x, index, weight.shape[-1])  # (B, C, k, k)
    hidden = torch.relu(torch.einsum("bckl,bmckl->bm", window, weight) + bias)
    return torch.einsum("bm,bom->bo", hidden, project) + project_bias


def peaks_with_output_heads(shared: nn.Module, canvas: Tensor, heads: list) -> dict[str, Tensor]:
    """``forward_peak`` of the shared V2B head ``shared`` on canvases (B, C, G, G) with each
    input's own :class:`OutputHeads` (None: the shared head's) on the shared neck."""
    x = shared.neck(canvas)
    own = [shared if head is None else head for head in heads]
    heatmap = _full_map([h.heatmap for h in own], x)  # (B, 1, G, G) logits
    index = heatmap.flatten(1).argmax(dim=1)
    return {
        "heatmap": heatmap,
        "index": index,
        "offset": _at_cell([h.offset for h in own], x, index),
        "z": _at_cell([h.z for h in own], x, index)[:, 0],
    }


def peaks_with_heads(network: nn.Module, template: Tensor, search: Tensor, heads: list):
    """``MCSTN.forward_peak`` with per-input heads (None: the shared one): the network's BEV
    canvases for the whole batch, then the heads → the same dict, rows in input order."""
    canvas = network.bev_features(template, search)[-1]  # (B, C, G, G)
    if all(head is None or isinstance(head, OutputHeads) for head in heads):
        return peaks_with_output_heads(network.head, canvas, heads)
    peaks = [
        head.forward_peak(canvas[k : k + 1])
        if isinstance(head, nn.Module) and not isinstance(head, OutputHeads)
        else peaks_with_output_heads(network.head, canvas[k : k + 1], [head])
        for k, head in enumerate(heads)
    ]  # whole heads of their own: one object at a time
    return {name: torch.cat([p[name] for p in peaks]) for name in peaks[0]}
