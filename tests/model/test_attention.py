"""Linear attention vs a naive reference with explicit sums; the attention module with masks."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from mcstn.model.attention import AttentionModule, linear_attention


def naive_linear_attention(q, k, v, kv_mask, eps=1e-6):
    """Explicit loops/sums of out_i = Σ_j φ(q_i)·φ(k_j) v_j / (Σ_j φ(q_i)·φ(k_j) + eps)."""
    B, L, H, D = q.shape
    S = k.shape[1]
    out = torch.zeros(B, L, H, v.shape[-1], dtype=torch.float64)
    phi = lambda x: F.elu(x.double()) + 1  # noqa: E731
    for b in range(B):
        for h in range(H):
            for i in range(L):
                num = torch.zeros(v.shape[-1], dtype=torch.float64)
                den = 0.0
                for j in range(S):
                    if kv_mask is not None and not kv_mask[b, j]:
                        continue
                    sim = float((phi(q[b, i, h]) * phi(k[b, j, h])).sum())
                    num += sim * v[b, j, h].double()
                    den += sim
                out[b, i, h] = num / (den + eps)
    return out


def test_linear_attention_matches_naive_with_masks():
    torch.manual_seed(0)
    B, L, S, H, D = 2, 5, 7, 2, 4
    q, k, v = torch.randn(B, L, H, D), torch.randn(B, S, H, D), torch.randn(B, S, H, D)
    mask = torch.ones(B, S, dtype=torch.bool)
    mask[0, 4:] = False
    mask[1, :2] = False
    out = linear_attention(q, k, v, mask)
    ref = naive_linear_attention(q, k, v, mask)
    assert torch.allclose(out.double(), ref, atol=1e-5)
    ref_nomask = naive_linear_attention(q, k, v, None)
    assert torch.allclose(linear_attention(q, k, v).double(), ref_nomask, atol=1e-5)
    # masked keys are ignored: changing them changes nothing
    k2, v2 = k.clone(), v.clone()
    k2[0, 4:] = 100.0
    v2[1, :2] = -50.0
    assert torch.allclose(linear_attention(q, k2, v2, mask), out, atol=1e-6)


def test_attention_module_padding_invariant():
    torch.manual_seed(0)
    m = AttentionModule(32, 4).eval()
    x, src = torch.randn(1, 6, 32), torch.randn(1, 9, 32)
    cx = torch.randint(0, 1024, (1, 6))  # grid cells iy·G + ix
    one = torch.ones(1, 6, dtype=torch.bool)
    ref_self = m(x, cx, one)
    ref_cross = m(x, cx, one, source=src, source_mask=torch.ones(1, 9, dtype=torch.bool))
    # pad queries with 3 and keys with 4 junk tokens
    xp = torch.cat([x, torch.randn(1, 3, 32) * 10], 1)
    cxp = torch.cat([cx, torch.randint(0, 1024, (1, 3))], 1)
    mp = torch.cat([one, torch.zeros(1, 3, dtype=torch.bool)], 1)
    srcp = torch.cat([src, torch.randn(1, 4, 32) * 10], 1)
    smp = torch.cat([torch.ones(1, 9, dtype=torch.bool), torch.zeros(1, 4, dtype=torch.bool)], 1)
    out_self = m(xp, cxp, mp)
    out_cross = m(xp, cxp, mp, source=srcp, source_mask=smp)
    assert torch.allclose(out_self[:, :6], ref_self, atol=1e-5)
    assert torch.allclose(out_cross[:, :6], ref_cross, atol=1e-5)
    assert out_self[:, 6:].abs().max() == 0 and out_cross[:, 6:].abs().max() == 0


def test_siamese_self_attention_equals_separate_calls():
    torch.manual_seed(0)
    m = AttentionModule(32, 4).eval()
    s, t = torch.randn(2, 7, 32), torch.randn(2, 4, 32)
    cs, ct = torch.randint(0, 1024, (2, 7)), torch.randint(0, 1024, (2, 4))
    ms, mt = torch.rand(2, 7) > 0.3, torch.rand(2, 4) > 0.3
    a, b = m.forward_siamese(s, cs, ms, t, ct, mt)
    assert torch.allclose(a, m(s, cs, ms), atol=1e-6)
    assert torch.allclose(b, m(t, ct, mt), atol=1e-6)


def test_no_mask_equals_all_true_mask():
    """mask None (no padded token; what the backbone passes then) is the all-True mask."""
    torch.manual_seed(0)
    m = AttentionModule(32, 4).eval()
    s, t = torch.randn(1, 7, 32), torch.randn(1, 4, 32)
    cs, ct = torch.randint(0, 1024, (1, 7)), torch.randint(0, 1024, (1, 4))
    ones_s, ones_t = torch.ones(1, 7, dtype=torch.bool), torch.ones(1, 4, dtype=torch.bool)
    torch.testing.assert_close(m(s, cs, None), m(s, cs, ones_s))
    torch.testing.assert_close(
        m(s, cs, None, source=t, source_mask=None), m(s, cs, ones_s, source=t, source_mask=ones_t)
    )
    mt = torch.tensor([[True, False, True, True]])
    for got, ref in zip(
        m.forward_siamese(s, cs, None, t, ct, mt), (m(s, cs, ones_s), m(t, ct, mt))
    ):
        torch.testing.assert_close(got, ref, atol=1e-6, rtol=1e-5)
    for got, ref in zip(
        m.forward_siamese(s, cs, None, t, ct, None), (m(s, cs, None), m(t, ct, None))
    ):
        torch.testing.assert_close(got, ref, atol=1e-6, rtol=1e-5)


def test_feature_map_equals_elu_plus_one_with_and_without_autograd():
    from mcstn.model.attention import feature_map

    x = torch.cat([torch.linspace(-30, 30, 601), torch.tensor([0.0, -0.0, 1e-30, -1e-30])])
    exact = torch.where(x > 0, x.double() + 1.0, torch.exp(x.double()))  # elu(x) + 1
    with torch.no_grad():
        fast = feature_map(x)
    assert fast.dtype == torch.float32 and (fast > 0).all()
    torch.testing.assert_close(fast.double(), exact, rtol=1e-6, atol=0.0)
    # what ELU computes in float32 (elu + 1 cancels for very negative x: absolute closeness)
    torch.testing.assert_close(fast, F.elu(x) + 1.0, rtol=0.0, atol=1e-6)
    leaf = x.clone().requires_grad_()
    value = feature_map(leaf)  # ELU under autograd
    torch.testing.assert_close(value.detach(), F.elu(x) + 1.0, rtol=0.0, atol=0.0)
    value.sum().backward()
    elu_leaf = x.clone().requires_grad_()
    (F.elu(elu_leaf) + 1.0).sum().backward()
    torch.testing.assert_close(leaf.grad, elu_leaf.grad)
    torch.testing.assert_close(leaf.grad, torch.where(x >= 0, torch.ones_like(x), torch.exp(x)))
