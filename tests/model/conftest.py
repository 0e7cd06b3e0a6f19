"""Fixtures of the model tests: small configs and synthetic point clouds (canonical frame, m)."""

from __future__ import annotations

import math

import pytest
import torch

from mcstn.config.schema import ModelConfig
from mcstn.model import model_config


def box_surface(n: int, size=(1.8, 4.0, 1.5), centre=(0.0, 0.0, 0.0), yaw=0.0, g=None):
    """n points (n, 3) on the faces of a (w, l, h) box at ``centre`` turned by ``yaw`` rad."""
    w, length, h = size
    u = torch.rand(n, 3, generator=g) * 2 - 1
    face = torch.randint(0, 3, (n,), generator=g)
    sign = torch.randint(0, 2, (n,), generator=g).float() * 2 - 1
    u[torch.arange(n), face] = sign
    p = u * torch.tensor([length / 2, w / 2, h / 2])
    c, s = math.cos(yaw), math.sin(yaw)
    x = c * p[:, 0] - s * p[:, 1] + centre[0]
    y = s * p[:, 0] + c * p[:, 1] + centre[1]
    return torch.stack([x, y, p[:, 2] + centre[2]], dim=1)


def make_pair(batch: int = 1, nt: int = 128, ns: int = 256, seed: int = 0):
    """(template (B, nt, 3), search (B, ns, 3)) of a car; search shifted and with clutter."""
    g = torch.Generator().manual_seed(seed)
    ts, ss = [], []
    for b in range(batch):
        ts.append(box_surface(nt, g=g))
        car = box_surface(ns * 3 // 4, centre=(0.5 + 0.3 * b, -0.4, 0.1), yaw=0.1, g=g)
        clutter = (torch.rand(ns - car.shape[0], 3, generator=g) * 2 - 1) * torch.tensor(
            [4.7, 4.7, 2.3]
        )
        ss.append(torch.cat([car, clutter]))
    return torch.stack(ts), torch.stack(ss)


@pytest.fixture
def tiny_cfg() -> ModelConfig:
    return model_config("mcstn_tiny")


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
