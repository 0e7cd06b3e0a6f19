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
        H = self.num_heads
        p = x + self.pos(coords)  # (B, L, C)
        if source is None:
            src, src_mask = p, mask
        else:
            src, src_mask = source, source_mask
        q = self.q_proj(p).view(B, L, H, C // H)
        k = self.k_proj(src).view(B, src.shape[1], H, C // H)
        v = self.v_proj(src).view(B, src.shape[1], H, C // H)
        msg = linear_attention(q, k, v, src_mask).reshape(B, L, C)
        msg = self.norm1(self.merge(msg))
        msg = self.norm2(self.mlp(torch.cat([x, msg], dim=-1)))
        return (x + msg) * mask[..., None].to(x.dtype)
