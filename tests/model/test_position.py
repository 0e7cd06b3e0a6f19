"""Positional encoding: the per-cell table equals the MLP on each token's grid coordinates."""

from __future__ import annotations

import torch

from mcstn.model.position import PositionEncoding


def _tokens(G: int, B: int = 2, M: int = 9):
    cells = torch.randint(0, G * G, (B, M))
    coords = torch.stack([cells % G, cells // G, torch.zeros_like(cells)], dim=-1).float()
    return cells, coords


def test_table_rows_are_the_mlp_of_each_cell():
    torch.manual_seed(0)
    G = 8
    pos = PositionEncoding(16, G)
    grid = pos.grid_coords(torch.device("cpu"), torch.float32)
    assert grid.shape == (G * G, 3)
    assert grid[3 * G + 5].tolist() == [5.0, 3.0, 0.0]  # row iy·G + ix holds (ix, iy, 0)
    torch.testing.assert_close(pos.table(), pos(grid))


def test_lookup_equals_mlp_with_gradients():
    torch.manual_seed(0)
    pos = PositionEncoding(16, 8).train()
    cells, coords = _tokens(8)
    weights = torch.randn(2, 9, 16)
    looked_up = pos.at_cells(cells)
    torch.testing.assert_close(looked_up, pos(coords))
    grads_lookup = torch.autograd.grad((looked_up * weights).sum(), list(pos.parameters()))
    grads_mlp = torch.autograd.grad((pos(coords) * weights).sum(), list(pos.parameters()))
    for a, b in zip(grads_lookup, grads_mlp):
        torch.testing.assert_close(a, b)


def test_inference_table_is_cached_until_a_weight_changes():
    torch.manual_seed(0)
    pos = PositionEncoding(16, 8).eval()
    cells, coords = _tokens(8)
    with torch.no_grad():
        first = pos.table()
        assert pos.table() is first  # cached
        torch.testing.assert_close(pos.at_cells(cells), pos(coords))
        pos.mlp[2].bias.add_(1.0)  # an in-place update (optimizer step, load_state_dict)
        updated = pos.table()
        assert updated is not first
        torch.testing.assert_close(pos.at_cells(cells), pos(coords))
    pos.train()
    assert pos.table() is not updated  # training always recomputes (autograd)


def test_table_cached_under_autocast_stays_float32():
    """A first call under bfloat16 autocast must not leave a bfloat16 table for later
    float32 calls."""
    torch.manual_seed(0)
    pos = PositionEncoding(16, 8).eval()
    cells, coords = _tokens(8)
    with torch.no_grad():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            pos.at_cells(cells)
        assert pos.table().dtype == torch.float32
        torch.testing.assert_close(pos.at_cells(cells), pos(coords))
