"""count_flops counts the steady-state forward, not the one-off inference cache fill."""

from __future__ import annotations

import torch

from mcstn.model import MCSTN, count_flops
from mcstn.model.flops import example_inputs, flop_counter


def _counted(model, inputs) -> int:
    with torch.no_grad(), flop_counter() as counter:
        model(*inputs)
    return counter.get_total_flops()


def test_count_flops_skips_the_cache_fill(tiny_cfg):
    model = MCSTN(tiny_cfg).eval()
    inputs = example_inputs(tiny_cfg, 1)
    cold = _counted(model, inputs)  # fills the position tables: G² rows per attention module
    warm = _counted(model, inputs)
    G, C = tiny_cfg.grid_size, tiny_cfg.feature_dim
    modules = sum(1 for m in model.modules() if type(m).__name__ == "PositionEncoding")
    table_flops = modules * 2 * G * G * (3 * C + C * C)
    assert cold - warm == table_flops
    total, per_module = count_flops(MCSTN(tiny_cfg), inputs)  # a fresh model: cold caches
    assert total == warm
    assert per_module["head"] > 0 and per_module["bev"] > 0


def test_flop_counter_counts_in_place_products():
    """addmm_ / baddbmm_ (torch's counter skips them) count as their out-of-place forms, so a
    linear layer on a concatenation counts the same whichever way it is computed."""
    from mcstn.model.fastpath import linear_of_concatenation

    a, b = torch.randn(10, 3), torch.randn(10, 5)
    weight, bias = torch.randn(8, 4), torch.randn(4)

    def counted(fn) -> int:
        with flop_counter() as counter:
            fn()
        return counter.get_total_flops()

    split = counted(lambda: linear_of_concatenation([a, b], weight, bias))
    joint = counted(lambda: torch.addmm(bias, torch.cat([a, b], dim=1), weight))
    assert split == joint == 2 * 10 * 8 * 4
    batched = counted(
        lambda: torch.zeros(2, 10, 4).baddbmm_(torch.randn(2, 10, 8), torch.randn(2, 8, 4))
    )
    assert batched == 2 * 2 * 10 * 8 * 4


def test_packed_convs_count_as_the_plain_convs(tiny_cfg, monkeypatch):
    """oneDNN's fused conv (no formula in torch's counter) counts as the convolution."""
    from mcstn.model import fastpath

    model = MCSTN(tiny_cfg).eval()
    inputs = example_inputs(tiny_cfg, 2)
    packed, _ = count_flops(model, inputs)
    if fastpath._ONEDNN_CONV:  # the count ran through the packed convs
        assert model.bev.convs[-1]._folded._value[0].layout == torch._mkldnn
    monkeypatch.setattr(fastpath, "_ONEDNN_CONV", False)
    plain, _ = count_flops(model, inputs)
    assert packed == plain > 0
