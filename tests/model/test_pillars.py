"""Dynamic voxelization and the 9-feature decoration vs a per-sample Python reference."""

from __future__ import annotations

import torch

from mcstn.model.bev import scatter_to_bev
from mcstn.model.pillars import PillarEncoder, voxelize


def test_voxelize_matches_reference(tiny_cfg):
    torch.manual_seed(0)
    cfg = tiny_cfg
    G, cell = cfg.grid_size, cfg.cell_size
    B, N = 3, 40
    pts = (torch.rand(B, N, 3) * 2 - 1) * torch.tensor([4.79, 4.79, 2.3])
    pts[0, :10] = torch.tensor([0.01, -0.01, 0.5])  # many points in one pillar
    mask = torch.rand(B, N) > 0.3
    mask[2] = False
    mask[2, :3] = True  # few points in sample 2
    a, pmask, cells = voxelize(pts, mask, cfg)
    M = pmask.shape[1]
    feats9 = PillarEncoder(cfg).decorate(a)
    for b in range(B):
        p = pts[b][mask[b]]
        ix = torch.floor((p[:, 0] + cfg.cube[0]) / cell).long()
        iy = torch.floor((p[:, 1] + cfg.cube[1]) / cell).long()
        ids = sorted(set((iy * G + ix).tolist()))
        assert int(pmask[b].sum()) == len(ids)
        assert cells[b, : len(ids)].tolist() == [b * G * G + i for i in ids]
        assert (cells[b, len(ids) :] == B * G * G).all()
    # decoration of every valid point
    sel = mask.reshape(-1)
    flat_pts = pts.reshape(-1, 3)[sel]
    for i in range(flat_pts.shape[0]):
        slot = int(a.slot[i])
        members = flat_pts[a.slot == slot]
        p = flat_pts[i]
        b = slot // M
        cid = int(cells.view(-1)[slot]) - b * G * G
        centre = torch.tensor([(cid % G + 0.5) * cell - 4.8, (cid // G + 0.5) * cell - 4.8])
        ref = torch.cat([p, p - members.mean(0), p[:2] - centre, p[2:]])
        assert torch.allclose(feats9[i], ref, atol=1e-5)


def test_scatter_to_bev_layout(tiny_cfg):
    G = tiny_cfg.grid_size
    pts = torch.tensor([[[-4.7, 4.7, 0.0], [1.0, -2.0, 0.0]]])  # ix 0, iy 31 ; ix 19, iy 9
    enc = PillarEncoder(tiny_cfg).eval()
    with torch.no_grad():
        p = enc(pts)
        bev = scatter_to_bev(p.features, p.cells, G)  # (1, C, G, G)
    occupied = bev.abs().sum(1)[0] > 0  # (G, G) [iy, ix]
    expect = torch.zeros(G, G, dtype=torch.bool)
    expect[31, 0] = True
    expect[int((-2.0 + 4.8) // 0.3), int((1.0 + 4.8) // 0.3)] = True
    assert torch.equal(occupied, expect)
