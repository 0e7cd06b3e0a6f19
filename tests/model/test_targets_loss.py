"""Targets ↔ decoding are inverses; focal and L1 terms vs hand-computed values."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from mcstn.config.schema import LossConfig, ModelConfig
from mcstn.model import MCSTNLoss, decode_predictions, encode_targets
from mcstn.model.loss import focal_loss, masked_l1


def _perfect(t):
    return {
        "heatmap": torch.logit(t["heatmap"].clamp(1e-4, 1 - 1e-4)),
        "offset": t["offset"].clone(),
        "z": t["z"].clone(),
    }


def test_encode_decode_roundtrip():
    torch.manual_seed(0)
    for unit in ("degrees", "radians"):
        cfg = ModelConfig(loss=LossConfig(yaw_unit=unit))
        B = 12
        gt = torch.empty(B, 4)
        gt[:, :2] = (torch.rand(B, 2) * 2 - 1) * 4.0
        gt[:, 2] = torch.randn(B) * 0.5
        gt[:, 3] = torch.randn(B) * 0.2
        # centres on and next to cell borders (multiples of 0.3 m), and at the grid centre
        gt[0, :2] = torch.tensor([0.0, 0.0])
        gt[1, :2] = torch.tensor([0.3, -0.6])
        gt[2, :2] = torch.tensor([0.3 - 1e-4, -0.6 + 1e-4])
        gt[3, :2] = torch.tensor([-4.79, 4.79])
        size = torch.tensor([[1.8, 4.0, 1.5]]).repeat(B, 1)
        size[4:] = torch.tensor([0.6, 0.8, 1.7])  # pedestrians
        t = encode_targets(gt, size, cfg)
        offsets, scores = decode_predictions(_perfect(t), cfg)
        assert torch.allclose(offsets, gt, atol=1e-5), (offsets - gt).abs().max()
        assert (scores > 0.99).all()
        # exactly one positive (value 1) per sample, at center_index
        hm = t["heatmap"].view(B, -1)
        assert (hm.eq(1).sum(1) == 1).all()
        assert torch.equal(hm.argmax(1), t["center_index"])


def test_heatmap_values():
    cfg = ModelConfig()
    gt = torch.tensor([[0.15, 0.15, 0.0, 0.0]])  # centre of cell (16, 16)
    t = encode_targets(gt, torch.tensor([[1.8, 4.0, 1.5]]), cfg)
    hm = t["heatmap"][0, 0]  # [iy, ix]
    assert hm[16, 16] == 1.0
    for iy, ix in ((15, 16), (17, 16), (16, 15), (16, 17)):
        assert math.isclose(float(hm[iy, ix]), 0.8, rel_tol=1e-6)
    assert math.isclose(float(hm[17, 17]), 1 / math.sqrt(2), rel_tol=1e-6)
    assert math.isclose(float(hm[16, 22]), 1 / 6, rel_tol=1e-6)  # 4 m long box: x ∈ [−1.85, 2.15]
    # the rectangle: x cells floor((−1.85+4.8)/0.3)=9 .. floor((2.15+4.8)/0.3)=23; y 13..19
    nz = hm > 0
    assert nz[16, 9] and nz[16, 23] and not nz[16, 8] and not nz[16, 24]
    assert nz[13, 16] and nz[19, 16] and not nz[12, 16] and not nz[20, 16]
    off = t["offset"][0]
    assert math.isclose(float(off[0, 16, 16]), 0.5, abs_tol=1e-5)
    assert math.isclose(float(off[0, 18, 14]), 2.5, abs_tol=1e-5)  # c_x − ix = 16.5 − 14
    assert math.isclose(float(off[1, 18, 14]), -1.5, abs_tol=1e-5)  # c_y − iy = 16.5 − 18
    assert t["offset_mask"].sum() == 25 and t["z_mask"].sum() == 1


def test_focal_loss_hand_computed():
    logits = torch.tensor([[[[0.0, 2.0], [-1.0, 1.0]]]])  # (1,1,2,2)
    target = torch.tensor([[[[1.0, 0.5], [0.0, 0.8]]]])
    p = torch.sigmoid(logits).flatten().tolist()
    pos = -((1 - p[0]) ** 2) * math.log(p[0])
    neg = -sum((1 - y) ** 4 * pi**2 * math.log(1 - pi) for pi, y in zip(p[1:], (0.5, 0.0, 0.8)))
    assert math.isclose(float(focal_loss(logits, target)), pos + neg, rel_tol=1e-5)
    # two positives → normalised by 2
    target2 = torch.tensor([[[[1.0, 1.0], [0.0, 0.8]]]])
    pos2 = pos - (1 - p[1]) ** 2 * math.log(p[1])
    neg2 = -sum((1 - y) ** 4 * pi**2 * math.log(1 - pi) for pi, y in zip(p[2:], (0.0, 0.8)))
    assert math.isclose(float(focal_loss(logits, target2)), (pos2 + neg2) / 2, rel_tol=1e-5)


def test_l1_terms_and_total_hand_computed():
    cfg = dataclasses.replace(ModelConfig(), grid_size=4, cell_size=2.4)
    pred_off = torch.zeros(1, 3, 4, 4)
    tgt_off = torch.zeros(1, 3, 4, 4)
    mask = torch.zeros(1, 1, 4, 4, dtype=torch.bool)
    mask[0, 0, 1, 1] = mask[0, 0, 1, 2] = True
    tgt_off[0, :, 1, 1] = torch.tensor([0.5, -0.5, 3.0])
    tgt_off[0, :, 1, 2] = torch.tensor([1.0, 1.0, 1.0])
    pred_off[0, :, 3, 3] = 100.0  # outside the mask: ignored
    expect = (0.5 + 0.5 + 3.0 + 1.0 + 1.0 + 1.0) / 6
    assert math.isclose(float(masked_l1(pred_off, tgt_off, mask)), expect, rel_tol=1e-6)
    heat = torch.zeros(1, 1, 4, 4)
    heat[0, 0, 1, 1] = 1.0
    zt = torch.zeros(1, 1, 4, 4)
    zt[0, 0, 1, 1] = 0.7
    targets = {
        "heatmap": heat, "offset": tgt_off, "offset_mask": mask,
        "z": zt, "z_mask": heat.bool(),
    }  # fmt: skip
    logits = torch.full((1, 1, 4, 4), -3.0)
    pred = {"heatmap": logits, "offset": pred_off, "z": torch.full((1, 1, 4, 4), 0.2)}
    p = 1 / (1 + math.exp(3.0))
    focal = -((1 - p) ** 2) * math.log(p) - 15 * p**2 * math.log(1 - p)
    total, parts = MCSTNLoss(cfg)([pred, pred], targets)
    last = focal + 1.0 * expect + 2.0 * 0.5
    assert math.isclose(parts["focal"], focal, rel_tol=1e-5)
    assert math.isclose(parts["z"], 0.5, rel_tol=1e-5)
    assert math.isclose(float(total.detach()), last * 1.1, rel_tol=1e-5)


def _peak_at_centre(dx_m: list[float], dy_m: list[float], dz_m: list[float]) -> dict:
    """Maps whose peak is the centre cell (16, 16) with the given metric offsets."""
    cfg = ModelConfig()
    G, B = cfg.grid_size, len(dx_m)
    pred = {
        "heatmap": torch.zeros(B, 1, G, G),
        "offset": torch.zeros(B, 3, G, G),
        "z": torch.zeros(B, 1, G, G),
    }
    pred["heatmap"][:, 0, 16, 16] = 5.0
    pred["offset"][:, 0, 16, 16] = torch.tensor(dx_m) / cfg.cell_size  # Δx cells
    pred["offset"][:, 1, 16, 16] = torch.tensor(dy_m) / cfg.cell_size
    pred["z"][:, 0, 16, 16] = torch.tensor(dz_m)
    return pred


def test_legacy_clamp_follows_the_release_rule():
    cfg = dataclasses.replace(ModelConfig(), legacy_clamp=True)
    car = [1.6, 3.9, 1.5]  # w, l, h metres
    small = [0.6, 0.8, 0.4]
    # 0: dx 0.5 m (Δx = 1.67 cells: the old cell rule randomised it) → kept
    # 1: dx 2.0 m > w = 1.6 → U(−1, 1); dy 1.5 < min(l, 2) kept; dz 0.4 < 0.5 kept
    # 2: dx −3 m (one-sided: kept), dy 2.5 > min(3.9, 2) → U(−1, 1), dz 0.6 > 0.5 → U(±0.5)
    # 3: small box: dx 0.5 < 0.6 kept, dy 0.9 > min(0.8, 2) → noise, dz 0.45 > min(0.4, .5)
    pred = _peak_at_centre([0.5, 2.0, -3.0, 0.5], [0.0, 1.5, 2.5, 0.9], [0.0, 0.4, 0.6, 0.45])
    sizes = torch.tensor([car, car, car, small])
    plain, _ = decode_predictions(pred, ModelConfig())
    np.testing.assert_allclose(plain[:, 0].numpy(), [0.5, 2.0, -3.0, 0.5], atol=1e-6)
    kept = torch.tensor(
        [[True, True, True], [False, True, True], [True, False, False], [True, False, False]]
    )
    for seed in range(20):
        gen = torch.Generator().manual_seed(seed)
        out, _ = decode_predictions(pred, cfg, generator=gen, sizes=sizes)
        xyz = out[:, :3]
        np.testing.assert_allclose(xyz[kept].numpy(), plain[:, :3][kept].numpy(), atol=1e-6)
        noise = xyz[~kept]
        limit = torch.tensor([1.0, 1.0, 0.5, 1.0, 0.5])  # x1, y2, z2, y3, z3
        assert bool((noise.abs() < limit).all())
        assert bool((noise != plain[:, :3][~kept]).all())
    draws = torch.stack(
        [
            decode_predictions(pred, cfg, torch.Generator().manual_seed(s), sizes)[0][1, 0]
            for s in range(200)
        ]
    )
    assert float(draws.min()) < -0.5 and float(draws.max()) > 0.5  # U(−1, 1), not U(0, 1)


def test_legacy_clamp_needs_the_box_sizes():
    cfg = dataclasses.replace(ModelConfig(), legacy_clamp=True)
    with pytest.raises(ValueError, match="sizes"):
        decode_predictions(_peak_at_centre([0.0], [0.0], [0.0]), cfg)
