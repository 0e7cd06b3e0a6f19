"""Inference fast paths: folded BatchNorm, matmul deconvolution, peak-only head, cached weights.

Each fast path must compute what the plain modules compute, fall back whenever it would not
(training, autograd on, export), and notice every change of the weights it was derived from.
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from mcstn.model import MCSTN, decode_peak, decode_predictions, fastpath
from mcstn.model.attention import linear_attention, linear_attention_pair
from mcstn.model.fastpath import (
    ConvBNReLU,
    conv_relu,
    fold_batch_norm,
    fused_inference,
    pack_conv_weight,
    packed_conv_applies,
    use_fused_path,
)
from mcstn.model.head import neighbourhood, output_at

from .conftest import make_pair


def randomise_batch_norms(model: torch.nn.Module, seed: int = 0) -> None:
    """Non-trivial BatchNorm statistics and affine terms, so folding has something to fold."""
    g = torch.Generator().manual_seed(seed)
    for module in model.modules():
        if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
            c = module.num_features
            module.running_mean.copy_(torch.randn(c, generator=g) * 0.3)
            module.running_var.copy_(torch.rand(c, generator=g) * 1.5 + 0.5)
            with torch.no_grad():
                module.weight.copy_(torch.rand(c, generator=g) + 0.5)
                module.bias.copy_(torch.randn(c, generator=g) * 0.2)


def assert_maps_close(a: dict, b: dict, atol: float = 2e-5) -> None:
    assert a.keys() == b.keys()
    for key in a:
        torch.testing.assert_close(a[key], b[key], atol=atol, rtol=1e-4, msg=key)


@pytest.fixture
def model(tiny_cfg):
    net = MCSTN(tiny_cfg).eval()
    randomise_batch_norms(net)
    return net


def test_fold_batch_norm_known_answer():
    bn = torch.nn.BatchNorm1d(2).eval()
    bn.running_mean.copy_(torch.tensor([1.0, -2.0]))
    bn.running_var.copy_(torch.tensor([4.0, 0.25]))
    with torch.no_grad():
        bn.weight.copy_(torch.tensor([2.0, 1.0]))
        bn.bias.copy_(torch.tensor([0.5, 0.0]))
    bn.eps = 0.0
    weight = torch.tensor([[1.0, 0.0], [0.0, 3.0]])
    folded_w, folded_b = fold_batch_norm(weight, torch.tensor([1.0, 1.0]), bn)
    # scale = γ/σ = (1, 2); bias = β − μ·scale + b·scale
    torch.testing.assert_close(folded_w, torch.tensor([[1.0, 0.0], [0.0, 6.0]]))
    torch.testing.assert_close(folded_b, torch.tensor([0.5 - 1.0 + 1.0, 0.0 + 4.0 + 2.0]))


def test_fused_forward_equals_plain_modules(model):
    template, search = make_pair(batch=3)
    with torch.inference_mode():
        fused = model(template, search)[-1]
        with fused_inference(False):
            plain = model(template, search)[-1]
    assert_maps_close(fused, plain)


def test_fused_path_only_without_autograd_in_eval(model):
    block = model.bev.convs[0]
    assert isinstance(block, ConvBNReLU)
    with torch.no_grad():
        assert use_fused_path(block)
        model.train()
        assert not use_fused_path(block)
        model.eval()
        with fused_inference(False):
            assert not use_fused_path(block)
    assert not use_fused_path(block)  # autograd on: gradients must reach the BatchNorm
    template, search = make_pair()
    out = model(template, search)[-1]
    out["heatmap"].sum().backward()
    assert block[1].weight.grad is not None and block[1].weight.grad.abs().sum() > 0


def test_cache_follows_weight_changes(model):
    template, search = make_pair(batch=2)
    with torch.inference_mode():
        before = model(template, search)[-1]
    # an optimizer step changes the conv weights in place
    optimizer = torch.optim.SGD(model.parameters(), lr=0.05)
    model.train()
    out = model(template, search)[-1]
    (out["heatmap"].square().mean() + out["offset"].square().mean()).backward()
    optimizer.step()
    model.eval()
    with torch.inference_mode():
        after = model(template, search)[-1]
        with fused_inference(False):
            plain = model(template, search)[-1]
    assert (after["heatmap"] - before["heatmap"]).abs().max() > 1e-4
    assert_maps_close(after, plain)
    # load_state_dict copies into the same tensors: the caches must see it too
    fresh = MCSTN(model.cfg).eval()
    randomise_batch_norms(fresh, seed=7)
    model.load_state_dict(fresh.state_dict())
    with torch.inference_mode():
        assert_maps_close(model(template, search)[-1], fresh(template, search)[-1])


def test_state_dict_keys_match_plain_layout(model):
    keys = set(model.state_dict())
    for expected in (
        "bev.convs.0.0.weight",
        "bev.convs.0.1.running_var",
        "head.branch_b.0.0.weight",
        "head.branch_b.3.weight",
        "head.branch_b.4.running_mean",
        "head.heatmap.0.weight",
        "backbone.stages.0.self_attn.q_proj.weight",
    ):
        assert expected in keys
    assert not any("_folded" in k or "_qkv_weight" in k for k in keys)


def test_deconv_fast_path_matches_conv_transpose(model):
    branch = model.head.branch_b
    x = torch.randn(2, model.cfg.feature_dim, 16, 16).contiguous(memory_format=torch.channels_last)
    with torch.no_grad():
        plain = branch[5](branch[4](branch[3](branch[2](branch[1](branch[0](x))))))
        fast = branch(x)
    torch.testing.assert_close(fast, plain, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("corner", [0, 1, 7, 8 * 3 + 5, 63])
def test_output_at_equals_full_map_at_every_border(model, corner):
    """Peak cells on the canvas edge see the same zero padding as the full conv."""
    g = model.cfg.grid_size
    index = torch.tensor([corner % (g * g), (corner * 7 + 3) % (g * g)])
    x = torch.randn(2, model.cfg.feature_dim, g, g)
    with torch.no_grad():
        full = model.head.offset(x).flatten(2)  # (B, 3, G·G)
        at = output_at(model.head.offset, x, index)
    torch.testing.assert_close(at, full[torch.arange(2), :, index], atol=1e-5, rtol=1e-4)


def test_neighbourhood_zero_outside():
    x = torch.arange(16.0).view(1, 1, 4, 4)
    window = neighbourhood(x, torch.tensor([0]), 3)[0, 0]
    torch.testing.assert_close(window, torch.tensor([[0.0, 0, 0], [0, 0, 1], [0, 4, 5]]))
    window = neighbourhood(x, torch.tensor([15]), 3)[0, 0]
    torch.testing.assert_close(window, torch.tensor([[10.0, 11, 0], [14, 15, 0], [0, 0, 0]]))


def test_forward_peak_decodes_like_full_forward(model):
    template, search = make_pair(batch=4, seed=3)
    with torch.inference_mode():
        full = model(template, search)[-1]
        peak = model.forward_peak(template, search)
    offsets, scores = decode_predictions(full, model.cfg)
    peak_offsets, peak_scores = decode_peak(peak, model.cfg)
    assert torch.equal(peak["index"], full["heatmap"].flatten(1).argmax(1))
    torch.testing.assert_close(peak_offsets, offsets, atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(peak_scores, scores)


def test_attention_pair_equals_two_calls():
    q, k, v = (torch.randn(2, 11, 4, 8) for _ in range(3))
    mask = torch.rand(2, 11) > 0.3
    mask[:, 0] = True
    pair = linear_attention_pair(q, k, v, mask, split=6)
    first = linear_attention(q[:, :6], k[:, :6], v[:, :6], mask[:, :6])
    second = linear_attention(q[:, 6:], k[:, 6:], v[:, 6:], mask[:, 6:])
    torch.testing.assert_close(pair, torch.cat([first, second], 1))


def test_stacked_weight_cache_follows_in_place_change(model):
    att = model.backbone.stages[0].self_attn
    p = torch.randn(1, 5, att.dim)
    with torch.no_grad():
        q, _, _ = att._qkv(p)
        att.q_proj.weight.mul_(2.0)
        q2, _, _ = att._qkv(p)
    torch.testing.assert_close(q2, 2 * q)
    torch.testing.assert_close(q2, F.linear(p, att.q_proj.weight))


def test_encoder_pair_equals_separate_branches(model):
    template, search = make_pair(batch=2, nt=64, ns=200, seed=5)
    search_mask = torch.rand(2, 200) > 0.2
    with torch.no_grad():
        t, s = model.encoder.forward_pair(template, None, search, search_mask)
        t_ref, s_ref = model.encoder(template), model.encoder(search, search_mask)
    for got, ref in ((t, t_ref), (s, s_ref)):
        torch.testing.assert_close(got.features, ref.features, atol=1e-5, rtol=1e-4)
        assert torch.equal(got.cells, ref.cells) and torch.equal(got.mask, ref.mask)


def test_merged_output_heads_equal_separate_heads(model):
    x = torch.randn(2, model.cfg.feature_dim, model.cfg.grid_size, model.cfg.grid_size)
    with torch.no_grad():
        merged = model.head(x)
        with fused_inference(False):
            plain = model.head(x)
    assert_maps_close(merged, plain)


@pytest.mark.parametrize("dilation_index", [0, 2])
def test_sparse_first_conv_equals_dense_conv(model, dilation_index):
    """The pillar-wise conv equals the conv of the scattered canvas (both dilations, padding
    slots, pillars on the canvas edge)."""
    from mcstn.model.bev import scatter_to_bev, sparse_conv_bn_relu

    g, c = model.cfg.grid_size, model.cfg.feature_dim
    B, M = 2, 9
    cells = torch.stack([torch.randperm(g * g)[:M] + b * g * g for b in range(B)])
    cells[0, :3] = torch.tensor([0, g - 1, g * g - 1])  # corners
    cells[1, -2:] = B * g * g  # padding slots
    features = torch.randn(B, M, c)
    features[1, -2:] = 5.0  # padded slots are ignored, whatever they hold
    block = model.bev.convs[dilation_index]
    with torch.no_grad():
        canvas = scatter_to_bev(features, cells, g).contiguous(memory_format=torch.channels_last)
        dense = block(canvas)
        sparse = sparse_conv_bn_relu(features, cells, block, g)
    torch.testing.assert_close(sparse, dense, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("batch", [1, 3])
def test_bev_takes_the_sparse_first_conv_within_its_threshold(model, monkeypatch, batch):
    """One sample up to half the cells, a batch up to a third per sample (padded slots
    counted): the BEV reads the pillars for its first conv, and equals the plain modules."""
    import mcstn.model.bev as bev_module

    g, c = model.cfg.grid_size, model.cfg.feature_dim
    calls = []
    real = bev_module.sparse_conv_bn_relu
    monkeypatch.setattr(
        bev_module, "sparse_conv_bn_relu", lambda *a, **k: calls.append(1) or real(*a, **k)
    )
    limit = g * g // 2 if batch == 1 else g * g // 3
    for slots, sparse in ((limit, True), (limit + 1, False)):
        cells = torch.stack([torch.randperm(g * g)[:slots] + b * g * g for b in range(batch)])
        if batch > 1:
            cells[-1, -5:] = batch * g * g  # the last sample has fewer pillars: padding
        features = torch.randn(batch, slots, c)
        calls.clear()
        with torch.inference_mode():
            fused = model.bev(features, cells)
            with fused_inference(False):
                plain = model.bev(features, cells)
        assert bool(calls) == sparse, (slots, calls)
        torch.testing.assert_close(fused, plain, atol=1e-4, rtol=1e-4)


def test_model_built_under_inference_mode_runs_uncached(tiny_cfg):
    """Inference tensors carry no version counter: the fast paths compute without caching."""
    template, search = make_pair(nt=64, ns=128)
    with torch.inference_mode():
        model = MCSTN(tiny_cfg).eval()
        fused = model(template, search)[-1]
        peak = model.forward_peak(template, search)
        with fused_inference(False):
            plain = model(template, search)[-1]
    assert_maps_close(fused, plain)
    assert torch.equal(peak["index"], plain["heatmap"].flatten(1).argmax(1))


def _grads(module: torch.nn.Module, loss: torch.Tensor) -> list[torch.Tensor]:
    params = [p for p in module.parameters() if p.requires_grad]
    return list(torch.autograd.grad(loss, params, allow_unused=True))


def _assert_grads_close(got: list, ref: list) -> None:
    assert len(got) == len(ref)
    for a, b in zip(got, ref):
        if a is None or b is None:
            assert a is None and b is None
        else:
            torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)


def test_training_merged_output_heads_equal_separate_heads_with_gradients(model):
    """Training builds the merged conv from each head's weights: same maps, same gradients
    for every head's own parameters as the three separate heads."""
    head = model.head.train()
    x = torch.randn(2, model.cfg.feature_dim, model.cfg.grid_size, model.cfg.grid_size)
    neck = head.neck(x)
    merged = head._outputs_merged(neck)
    separate = {"heatmap": head.heatmap(neck), "offset": head.offset(neck), "z": head.z(neck)}
    assert_maps_close(merged, separate)
    weights = {k: torch.randn_like(v) for k, v in separate.items()}

    def loss(maps):
        return sum((maps[k] * weights[k]).sum() for k in maps)

    outputs = [head.heatmap, head.offset, head.z]
    got = [g for m in outputs for g in _grads(m, loss(head._outputs_merged(neck.detach())))]
    ref_maps = {"heatmap": head.heatmap, "offset": head.offset, "z": head.z}
    ref = [
        g
        for m in outputs
        for g in _grads(m, loss({k: h(neck.detach()) for k, h in ref_maps.items()}))
    ]
    _assert_grads_close(got, ref)


@pytest.mark.parametrize("training", [True, False])
def test_attention_mlp_without_concatenation_equals_concatenated_input(model, training):
    attn = model.backbone.stages[0].self_attn.train(training)
    C = attn.dim
    x, msg = torch.randn(2, 7, C), torch.randn(2, 7, C)
    reference = attn.mlp[0](torch.cat([x, msg], dim=-1))
    torch.testing.assert_close(attn._mlp_input_layer(x, msg), reference, atol=1e-5, rtol=1e-4)
    if training:
        got = _grads(attn.mlp, attn._mlp_input_layer(x, msg).square().sum())
        ref = _grads(attn.mlp, attn.mlp[0](torch.cat([x, msg], dim=-1)).square().sum())
        _assert_grads_close(got, ref)


@pytest.mark.parametrize("training", [True, False])
def test_pillar_second_layer_equals_concatenated_features(model, training):
    """linear2 on [h ‖ pooled[slot]] (the SPEC's form) equals the per-slot split, with the
    BatchNorm in training mode (batch statistics) and folded at inference."""
    encoder = model.encoder.train(training)
    c1 = encoder.linear1.out_features
    slot = torch.tensor([0, 0, 1, 3, 3, 3, 2])
    h, pooled = torch.rand(7, c1), torch.rand(4, c1)

    def reference():
        cat = torch.cat([h, pooled[slot]], dim=1)
        return torch.relu(encoder.norm2(encoder.linear2(cat)))

    with torch.set_grad_enabled(training):  # eval under no_grad: the folded BatchNorm path
        got, ref = encoder._second_layer(h, pooled, slot), reference()
    torch.testing.assert_close(got, ref, atol=1e-5, rtol=1e-4)
    if training:
        _assert_grads_close(
            _grads(encoder, encoder._second_layer(h, pooled, slot).square().sum()),
            _grads(encoder, reference().square().sum()),
        )


def test_pointwise_block_on_parts_equals_conv_of_concatenation():
    torch.manual_seed(0)
    block = ConvBNReLU(6, 5, k=1).eval()
    randomise_batch_norms(block)
    cl = torch.channels_last
    a = torch.randn(2, 4, 3, 5).contiguous(memory_format=cl)
    b = torch.randn(2, 2, 3, 5).contiguous(memory_format=cl)
    with torch.no_grad():
        out = block.pointwise([a, b])
        with fused_inference(False):
            ref = block(torch.cat([a, b], dim=1))
        assert out.is_contiguous(memory_format=cl)
        torch.testing.assert_close(out, ref, atol=1e-5, rtol=1e-4)
        # the conv path (NCHW input) keeps its own folded weights next to the pointwise ones
        torch.testing.assert_close(block(torch.cat([a, b], 1).contiguous()), ref)
        torch.testing.assert_close(block(torch.cat([a, b], 1)), ref)


def test_training_pointwise_block_equals_conv_of_concatenation_with_gradients():
    torch.manual_seed(0)
    block = ConvBNReLU(6, 5, k=1).train()
    cl = torch.channels_last
    a = torch.randn(4, 4, 3, 5).contiguous(memory_format=cl).requires_grad_()
    b = torch.randn(4, 2, 3, 5).contiguous(memory_format=cl).requires_grad_()
    weights = torch.randn(4, 5, 3, 5)
    out = block.pointwise([a, b])
    ref = block(torch.cat([a, b], dim=1))  # batch statistics in both
    torch.testing.assert_close(out, ref, atol=1e-5, rtol=1e-4)
    got = torch.autograd.grad((out * weights).sum(), [a, b, *block.parameters()])
    want = torch.autograd.grad((ref * weights).sum(), [a, b, *block.parameters()])
    _assert_grads_close(list(got), list(want))
    # the branches' gradients keep their channels-last layout
    assert got[0].is_contiguous(memory_format=cl) and got[1].is_contiguous(memory_format=cl)


onednn = pytest.mark.skipif(not fastpath._ONEDNN_CONV, reason="torch built without oneDNN")


@onednn
@pytest.mark.parametrize("stride, dilation", [(1, 1), (1, 2), (2, 1)])
def test_packed_conv_equals_plain_conv_at_any_batch(stride, dilation):
    """A weight packed for batch 1 gives relu(conv2d) at batch 1 and at other batch sizes."""
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(6, 10, 3, stride=stride, padding=dilation, dilation=dilation)
    packed = pack_conv_weight(conv.weight.detach(), conv, (6, 12, 12))
    assert packed.layout == torch._mkldnn
    with torch.inference_mode():
        for batch in (1, 3):
            x = torch.randn(batch, 6, 12, 12).contiguous(memory_format=torch.channels_last)
            ref = torch.relu(conv(x))
            got = conv_relu(x, conv, packed, conv.bias)
            torch.testing.assert_close(got, ref, atol=1e-5, rtol=1e-5)
            assert torch.equal(conv_relu(x, conv, conv.weight, conv.bias), ref)  # plain weight


@onednn
def test_packed_conv_applies_only_to_float32_channels_last_outside_autocast():
    x = torch.randn(1, 4, 8, 8)
    weight = torch.randn(4, 4, 3, 3)
    assert not packed_conv_applies(x, weight)  # NCHW
    x = x.contiguous(memory_format=torch.channels_last)
    assert packed_conv_applies(x, weight)
    assert not packed_conv_applies(x.double(), weight)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert not packed_conv_applies(x, weight)
    with torch.inference_mode():
        frozen = torch.randn(4, 4, 3, 3)
    assert not packed_conv_applies(x, frozen)  # no version counter to cache on


@onednn
def test_forward_caches_packed_convs_that_copies_and_pickles_drop(model):
    """The packed weights live in the inference caches: a deep copy or a pickle of the model
    starts with empty caches (oneDNN tensors do not copy or pickle) and computes the same."""
    import copy
    import pickle

    template, search = make_pair(batch=2)
    with torch.inference_mode():
        out = model(template, search)[-1]
    weight, _ = model.bev.convs[1]._folded._value
    assert weight.layout == torch._mkldnn  # the forward took the packed conv
    for clone in (copy.deepcopy(model), pickle.loads(pickle.dumps(model))):
        assert clone.bev.convs[1]._folded._value is None
        with torch.inference_mode():
            assert_maps_close(clone(template, search)[-1], out)
