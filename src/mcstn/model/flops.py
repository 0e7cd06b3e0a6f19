"""FLOP counting of one forward pass (torch.utils.flop_counter; 1 multiply-add = 2 FLOPs).

Counts matmul/conv/einsum FLOPs only (element-wise ops, scatters and norms are not counted).
torch's counter has no formula for the in-place products ``addmm_`` and ``baddbmm_``, which
the inference paths use to accumulate into an existing result (``linear_of_concatenation``,
the pillar encoder), nor for oneDNN's fused conv (``mcstn.model.fastpath.conv_relu``):
``flop_counter`` adds them, so every count here includes them.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode, conv_flop_count


def example_inputs(
    cfg, batch_size: int = 1, device: str | torch.device = "cpu", seed: int = 0
) -> tuple[Tensor, Tensor]:
    """Random template (B, Nt, 3) and search (B, Ns, 3) points: a car-sized blob in the cube."""
    g = torch.Generator().manual_seed(seed)
    extent = torch.tensor([2.0, 1.0, 0.8])

    def blob(n: int, scale: float) -> Tensor:
        return (torch.rand(batch_size, n, 3, generator=g) * 2 - 1) * extent * scale

    t = blob(cfg.template_points, 1.0)
    s = blob(cfg.search_points, 2.0)
    return t.to(device), s.to(device)


def _in_place_product_flops(self_shape, a_shape, b_shape, out_shape=None, **kwargs) -> int:
    """``addmm_`` / ``baddbmm_``: the FLOPs of their out-of-place forms, 2·(batch)·m·k·n."""
    *batch, m, k = a_shape
    return 2 * math.prod(batch) * m * k * b_shape[-1]


def _onednn_conv_flops(x_shape, w_shape, *args, out_shape=None, **kwargs) -> int:
    """oneDNN's fused conv (``torch.ops.mkldnn._convolution_pointwise``, a packed weight of
    logical shape (O, C/groups, k, k)): the FLOPs of the plain convolution."""
    return conv_flop_count(list(x_shape), list(w_shape), list(out_shape), transposed=False)


EXTRA_FORMULAS = {
    torch.ops.aten.addmm_: _in_place_product_flops,
    torch.ops.aten.baddbmm_: _in_place_product_flops,
}
if hasattr(torch.ops.mkldnn, "_convolution_pointwise"):
    EXTRA_FORMULAS[torch.ops.mkldnn._convolution_pointwise] = _onednn_conv_flops


def flop_counter(depth: int | None = 2) -> FlopCounterMode:
    """torch's ``FlopCounterMode`` (no display) that also counts the in-place products and
    oneDNN's fused conv."""
    return FlopCounterMode(display=False, depth=depth, custom_mapping=EXTRA_FORMULAS)


@torch.no_grad()
def count_flops(
    model: nn.Module, inputs: tuple[Tensor, ...] | None = None, batch_size: int = 1
) -> tuple[int, dict[str, int]]:
    """FLOPs of one eval-mode forward → (total, per-module totals keyed by dotted name).

    Counts the steady state: a first, uncounted forward fills the inference caches (folded
    BatchNorm weights, per-cell position tables), which are computed once per weight change,
    not once per frame."""
    was_training = model.training
    model.eval()
    if inputs is None:
        dev = next(model.parameters()).device
        inputs = example_inputs(model.cfg, batch_size, dev)
    try:
        model(*inputs)  # warm the inference caches
        counter = flop_counter(depth=None)
        with counter:
            model(*inputs)
    finally:
        model.train(was_training)
    per_module: dict[str, int] = {}
    root = type(model).__name__
    for name, ops in counter.get_flop_counts().items():
        if name == "Global":
            continue
        key = (
            name[len(root) + 1 :] if name.startswith(root + ".") else ("" if name == root else name)
        )
        per_module[key] = int(sum(ops.values()))
    return int(counter.get_total_flops()), per_module
