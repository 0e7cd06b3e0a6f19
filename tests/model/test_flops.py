"""count_flops counts the steady-state forward, not the one-off inference cache fill."""

from __future__ import annotations

import torch
from torch.utils.flop_counter import FlopCounterMode

from mcstn.model import MCSTN, count_flops
from mcstn.model.flops import example_inputs


def _counted(model, inputs) -> int:
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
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
