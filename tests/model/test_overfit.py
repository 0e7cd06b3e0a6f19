"""A small MCSTN learns one fixed training pair until the decoded centre is within 0.1 m."""

from __future__ import annotations

import time

import torch

from mcstn.model import MCSTN, MCSTNLoss, decode_predictions, encode_targets

from .conftest import box_surface


def test_overfit_one_pair(tiny_cfg):
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    gt = torch.tensor([[0.47, -0.31, 0.12, 0.06]])  # x, y, z m, yaw rad (search frame)
    size = torch.tensor([[1.8, 4.0, 1.5]])
    template = box_surface(256, g=g)[None]
    car = box_surface(384, centre=tuple(gt[0, :3].tolist()), yaw=float(gt[0, 3]), g=g)
    clutter = (torch.rand(128, 3, generator=g) * 2 - 1) * torch.tensor([4.7, 4.7, 2.3])
    search = torch.cat([car, clutter])[None]
    model = MCSTN(tiny_cfg).train()
    crit = MCSTNLoss(tiny_cfg)
    targets = encode_targets(gt, size, tiny_cfg)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    start = time.perf_counter()
    err = float("inf")
    for step in range(600):
        preds = model(template, search)
        loss, _ = crit(preds, targets)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % 10 == 9:
            with torch.no_grad():
                off, _ = decode_predictions(model(template, search)[-1], tiny_cfg)
            err = float((off[0, :3] - gt[0, :3]).norm())
            if err < 0.1 and step >= 50:
                break
    elapsed = time.perf_counter() - start
    print(f"overfit: {step + 1} steps, {elapsed:.1f} s, centre error {err:.3f} m")
    assert err < 0.1, f"centre error {err:.3f} m after {step + 1} steps"
    assert elapsed < 60
    # yaw is learned too (degrees target by default)
    assert abs(float(off[0, 3] - gt[0, 3])) < 0.05
