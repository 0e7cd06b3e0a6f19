"""Linear attention (Katharopoulos et al. 2020) and the LoFTR-style attention module (design §2)."""

from __future__ import annotations

import contextlib

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mcstn.model.fastpath import DerivedWeights, linear_of_concatenation, use_fused_path
from mcstn.model.position import PositionEncoding


def _float32(device: torch.device):
    """Context that computes in float32: autocast off where it is on (else nothing to undo)."""
    if torch.is_autocast_enabled(device.type):
        return torch.autocast(device_type=device.type, enabled=False)
    return contextlib.nullcontext()


def feature_map(x: Tensor) -> Tensor:
    """φ(x) = elu(x) + 1 in float32. Without autograd it is computed as exp(m) + (x − m) with
    m = min(x, 0): the same function (x − m is max(x, 0)), exact where elu + 1 cancels for
    very negative x. PyTorch's ELU kernel is slow on this CPU at inference sizes: 38–52 µs for
    59k values on 2 cores against 35 µs for these passes; the batch-1 backbone ran 3–5 %
    faster (benchmarks/RESULTS.md item 19). With autograd it is ELU, whose fused forward and
    backward were the faster pair in a training step."""
    x = x.float()
    if torch.is_grad_enabled() and x.requires_grad:
        return F.elu(x) + 1.0
    m = x.clamp_max(0.0)
    out = x - m
    return out.add_(m.exp_())


def _features(q: Tensor, k: Tensor, v: Tensor, kv_mask: Tensor | None):
    """φ(Q), φ(K) with masked keys zeroed, and V with a column of ones appended (float32).

    A zero φ(K) row removes that key from both sums below, so V needs no mask. The ones
    column makes φ(K)ᵀ[V 1] carry Σ_s φ(K_s) as its last column: numerator and normaliser come
    out of the same two products.
    """
    Q = feature_map(q)
    K = feature_map(k)
    if kv_mask is not None:
        K = K * kv_mask[:, :, None, None].to(K.dtype)
    V = F.pad(v.float(), (0, 1), value=1.0)  # (B, S, H, Dv + 1)
    return Q, K, V


def _attend(Q: Tensor, K: Tensor, V: Tensor) -> Tensor:
    """(B, L, H, Dv + 1): φ(Q)·φ(K)ᵀV in the first Dv columns, φ(Q)·Σφ(K) in the last.

    Batched matrix products over (B, H) on transposed views; the same sums as the einsums
    "bshd,bshv->bhdv" and "blhd,bhdv->blhv", with less dispatch per call."""
    KV = torch.matmul(K.permute(0, 2, 3, 1), V.transpose(1, 2))  # (B, H, D, Dv + 1)
    return torch.matmul(Q.transpose(1, 2), KV).transpose(1, 2)  # (B, L, H, Dv + 1)


def _normalise(out: Tensor, eps: float) -> Tensor:
    return out[..., :-1] / (out[..., -1:] + eps)


def linear_attention(
    q: Tensor, k: Tensor, v: Tensor, kv_mask: Tensor | None = None, eps: float = 1e-6
) -> Tensor:
    """out = φ(Q)(φ(K)ᵀV) / (φ(Q)·Σφ(K) + eps), φ = elu + 1; masked keys do not contribute.

    q (B, L, H, D), k (B, S, H, D), v (B, S, H, Dv), kv_mask (B, S) bool → (B, L, H, Dv).
    Computed in float32 (also under autocast).
    """
    with _float32(q.device):
        out = _normalise(_attend(*_features(q, k, v, kv_mask)), eps)
    return out.to(q.dtype)


def linear_attention_pair(
    q: Tensor, k: Tensor, v: Tensor, mask: Tensor | None, split: int, eps: float = 1e-6
) -> Tensor:
    """Self-attention of two token sets stored one after the other: tokens [:split] attend
    among themselves, tokens [split:] likewise; equals two ``linear_attention`` calls, with
    the element-wise work done once. q, k, v (B, L, H, D), mask (B, L) → (B, L, H, D)."""
    with _float32(q.device):
        Q, K, V = _features(q, k, v, mask)
        first = _attend(Q[:, :split], K[:, :split], V[:, :split])
        second = _attend(Q[:, split:], K[:, split:], V[:, split:])
        out = _normalise(torch.cat([first, second], dim=1), eps)
    return out.to(q.dtype)


class AttentionModule(nn.Module):
    """LoFTR-style layer with its own positional MLP.

    Self-attention: P = F + E(cell); q, k, v = W·P. Cross-attention: q = W_q(F + E), k, v from
    the source features with no positional term. msg = LN(W_m·attn); msg = LN(MLP([F ‖ msg]));
    output F + msg, zero on padded tokens.
    """

    def __init__(self, dim: int, num_heads: int, grid_size: int = 32):
        super().__init__()
        self.dim = dim
        self.num_heads = num_heads
        self.pos = PositionEncoding(dim, grid_size)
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
        self._qkv_weight, self._kv_weight = DerivedWeights(), DerivedWeights()  # inference caches

    def _heads(self, x: Tensor) -> Tensor:
        B, L, C = x.shape
        return x.reshape(B, L, self.num_heads, C // self.num_heads)

    def _stacked(self, cache: DerivedWeights, *layers: nn.Linear) -> Tensor:
        """The layers' weights stacked into one (n·C, C) matrix: one matmul instead of n."""
        weights = [layer.weight for layer in layers]
        if use_fused_path(self):
            return cache.get(lambda *ws: torch.cat(ws), *weights)
        return torch.cat(weights)

    def _qkv(self, p: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        w = self._stacked(self._qkv_weight, self.q_proj, self.k_proj, self.v_proj)  # (3C, C)
        return F.linear(p, w).chunk(3, dim=-1)

    def _finish(self, x: Tensor, attn: Tensor, mask: Tensor | None) -> Tensor:
        msg = self.norm1(self.merge(attn))
        msg = self.norm2(self.mlp[2](self.mlp[1](self._mlp_input_layer(x, msg))))
        if mask is None:  # no padded token
            return x + msg
        return (x + msg) * mask[..., None].to(x.dtype)

    def _mlp_input_layer(self, x: Tensor, msg: Tensor) -> Tensor:
        """The MLP's first linear layer on [x ‖ msg] (B, L, 2C), without building the
        concatenation: x·W_xᵀ + msg·W_mᵀ (``linear_of_concatenation``)."""
        B, L, C = x.shape
        parts = [x.reshape(B * L, C), msg.reshape(B * L, C)]
        return linear_of_concatenation(parts, self.mlp[0].weight.T, None).view(B, L, -1)

    def forward(
        self,
        x: Tensor,
        cells: Tensor,
        mask: Tensor | None,
        source: Tensor | None = None,
        source_mask: Tensor | None = None,
    ) -> Tensor:
        """x (B, L, C), cells (B, L) long grid cell iy·G + ix of each token (any cell on
        padding), mask (B, L) bool or None (no padding); source (B, S, C) for
        cross-attention, source_mask (B, S) or None."""
        B, L, C = x.shape
        p = x + self.pos.at_cells(cells)  # (B, L, C)
        if source is None:
            q, k, v = self._qkv(p)
            kv_mask = mask
        else:
            q = self.q_proj(p)
            w = self._stacked(self._kv_weight, self.k_proj, self.v_proj)  # (2C, C)
            k, v = F.linear(source, w).chunk(2, dim=-1)
            kv_mask = source_mask
        attn = linear_attention(self._heads(q), self._heads(k), self._heads(v), kv_mask)
        return self._finish(x, attn.reshape(B, L, C), mask)

    def forward_siamese(
        self,
        x1: Tensor,
        cells1: Tensor,
        m1: Tensor | None,
        x2: Tensor,
        cells2: Tensor,
        m2: Tensor | None,
    ) -> tuple[Tensor, Tensor]:
        """Self-attention of two token sets (search, template) with the same weights.

        Token-wise layers run once on the concatenated tokens; attention stays per set, so the
        result equals two separate calls. x1 (B, L1, C), x2 (B, L2, C) → same shapes; masks
        (B, L) bool or None (no padding).
        """
        B, L1, C = x1.shape
        x = torch.cat([x1, x2], dim=1)  # (B, L1+L2, C)
        mask = None
        if m1 is not None or m2 is not None:
            fill = x.new_ones(B, 1, dtype=torch.bool)
            m1 = m1 if m1 is not None else fill.expand(B, L1)
            m2 = m2 if m2 is not None else fill.expand(B, x2.shape[1])
            mask = torch.cat([m1, m2], dim=1)
        p = x + self.pos.at_cells(torch.cat([cells1, cells2], dim=1))
        q, k, v = (self._heads(t) for t in self._qkv(p))
        attn = linear_attention_pair(q, k, v, mask, L1)  # (B, L1+L2, H, D)
        out = self._finish(x, attn.reshape(B, x.shape[1], C), mask)
        return out[:, :L1], out[:, L1:]
