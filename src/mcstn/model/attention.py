"""Linear attention (Katharopoulos et al. 2020) and the LoFTR-style attention module (SPEC §2)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mcstn.model.position import PositionEncoding


def linear_attention(
    q: Tensor, k: Tensor, v: Tensor, kv_mask: Tensor | None = None, eps: float = 1e-6
) -> Tensor:
    """out = φ(Q)(φ(K)ᵀV) / (φ(Q)·Σφ(K) + eps), φ = elu + 1; masked keys are zero in φ(K), V.

    q (B, L, H, D), k (B, S, H, D), v (B, S, H, Dv), kv_mask (B, S) bool → (B, L, H, Dv).
    Computed in float32 (also under autocast).
    """
    dtype = q.dtype
    with torch.autocast(device_type=q.device.type, enabled=False):
        Q = F.elu(q.float()) + 1.0
        K = F.elu(k.float()) + 1.0
        V = v.float()
        if kv_mask is not None:
            m = kv_mask[:, :, None, None].to(K.dtype)
            K = K * m
            V = V * m
        n = V.shape[1]
        V = V / max(n, 1)  # keep φ(K)ᵀV small (rescaled back below)
        KV = torch.einsum("bshd,bshv->bhdv", K, V)  # (B, H, D, Dv)
        z = 1.0 / (torch.einsum("blhd,bhd->blh", Q, K.sum(dim=1)) + eps)  # (B, L, H)
        out = torch.einsum("blhd,bhdv->blhv", Q, KV) * (z[..., None] * max(n, 1))
    return out.to(dtype)


class AttentionModule(nn.Module):
    """LoFTR-style layer with its own positional MLP.

    Self-attention: P = F + E(coords); q, k, v = W·P. Cross-attention: q = W_q(F + E), k, v from
    the source features with no positional term. msg = LN(W_m·attn); msg = LN(MLP([F ‖ msg]));
    output F + msg, zero on padded tokens.
    """

    def __init__(self, dim: int, num_heads: int):
        super().__init__()
        self.dim = dim
        self.num_heads = num_heads
        self.pos = PositionEncoding(dim)
        self.q_proj = nn.Linear(dim, dim, bias=False)
        self.k_proj = nn.Linear(dim, dim, bias=False)
        self.v_proj = nn.Linear(dim, dim, bias=False)
        self.merge = nn.Linear(dim, dim, bias=False)
        self.norm1 = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(
            nn.Linear(2 * dim, 2 * dim, bias=False),
            nn.ReLU(inplace=True),
            nn.Linear(2 * dim, dim, bias=False),
        )
        self.norm2 = nn.LayerNorm(dim)

    def _heads(self, x: Tensor) -> Tensor:
        B, L, C = x.shape
        return x.reshape(B, L, self.num_heads, C // self.num_heads)

    def _qkv(self, p: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        w = torch.cat([self.q_proj.weight, self.k_proj.weight, self.v_proj.weight])  # (3C, C)
        return F.linear(p, w).chunk(3, dim=-1)  # one matmul instead of three

    def _finish(self, x: Tensor, attn: Tensor, mask: Tensor) -> Tensor:
        msg = self.norm1(self.merge(attn))
        msg = self.norm2(self.mlp(torch.cat([x, msg], dim=-1)))
        return (x + msg) * mask[..., None].to(x.dtype)

    def forward(
        self,
        x: Tensor,
        coords: Tensor,
        mask: Tensor,
        source: Tensor | None = None,
        source_mask: Tensor | None = None,
    ) -> Tensor:
        """x (B, L, C), coords (B, L, 3), mask (B, L); source (B, S, C) for cross-attention."""
        B, L, C = x.shape
        p = x + self.pos(coords)  # (B, L, C)
        if source is None:
            q, k, v = self._qkv(p)
            kv_mask = mask
        else:
            q = self.q_proj(p)
            w = torch.cat([self.k_proj.weight, self.v_proj.weight])  # (2C, C)
            k, v = F.linear(source, w).chunk(2, dim=-1)
            kv_mask = source_mask
        attn = linear_attention(self._heads(q), self._heads(k), self._heads(v), kv_mask)
        return self._finish(x, attn.reshape(B, L, C), mask)

    def forward_siamese(
        self, x1: Tensor, c1: Tensor, m1: Tensor, x2: Tensor, c2: Tensor, m2: Tensor
    ) -> tuple[Tensor, Tensor]:
        """Self-attention of two token sets (search, template) with the same weights.

        Token-wise layers run once on the concatenated tokens; attention stays per set, so the
        result equals two separate calls. x1 (B, L1, C), x2 (B, L2, C) → same shapes.
        """
        B, L1, C = x1.shape
        x = torch.cat([x1, x2], dim=1)  # (B, L1+L2, C)
        mask = torch.cat([m1, m2], dim=1)
        p = x + self.pos(torch.cat([c1, c2], dim=1))
        q, k, v = (self._heads(t) for t in self._qkv(p))
        a1 = linear_attention(q[:, :L1], k[:, :L1], v[:, :L1], m1)
        a2 = linear_attention(q[:, L1:], k[:, L1:], v[:, L1:], m2)
        out = self._finish(x, torch.cat([a1, a2], dim=1).reshape(B, x.shape[1], C), mask)
        return out[:, :L1], out[:, L1:]
