"""End-to-end behaviour of MCSTN: invariances, template intact, stages, dense sums, params."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from mcstn.config.schema import LossConfig, ModelConfig
from mcstn.model import MCSTN, MCSTNLoss, create_model, encode_targets, model_config
from mcstn.model.attention import AttentionModule
from mcstn.model.fastpath import fused_inference

from .conftest import make_pair


def _close(a, b, atol=1e-5):
    return all(torch.allclose(a[k], b[k], atol=atol) for k in ("heatmap", "offset", "z"))


def test_default_parameter_count():
    n = sum(p.numel() for p in MCSTN(ModelConfig()).parameters())
    assert abs(n - 1.97e6) / 1.97e6 < 0.02, n
    assert n == 1_966_277  # encoder 17,344 + stages 725,504 + BEV 443,136 + head 780,293


def test_padding_and_order_invariance(tiny_cfg):
    model = MCSTN(tiny_cfg).eval()
    t, s = make_pair(2, 96, 192)
    with torch.no_grad():
        ref = [model(t[b : b + 1], s[b : b + 1])[-1] for b in range(2)]
        # pad each sample with junk points (masked) to different lengths, batch them together
        tp = torch.cat([t, torch.randn(2, 40, 3) * 3], 1)
        sp = torch.cat([s, torch.randn(2, 70, 3) * 3], 1)
        tm = torch.zeros(2, tp.shape[1], dtype=torch.bool)
        sm = torch.zeros(2, sp.shape[1], dtype=torch.bool)
        tm[:, :96] = True
        sm[0, :192] = True
        sm[1, :150] = True  # sample 1 keeps fewer points: compare against that subset
        out = model(tp, sp, tm, sm)[-1]
        ref1 = model(t[1:2], s[1:2, :150])[-1]
        assert _close({k: v[0:1] for k, v in out.items()}, ref[0])
        assert _close({k: v[1:2] for k, v in out.items()}, ref1)
        # shuffled point order
        pt, ps = torch.randperm(96), torch.randperm(192)
        out = model(t[:1, pt], s[:1, ps])[-1]
        assert _close(out, ref[0])


def _stage_hooks(model):
    rec = {"stage_in": [], "stage_out": [], "t_out": [], "enc": [], "bev_in": []}

    def on_stage(m, a, o):
        rec["stage_in"].append(a[0])
        rec["stage_out"].append(o[0])
        rec["t_out"].append(o[1])

    for st in model.backbone.stages:
        st.register_forward_hook(on_stage)
    # encoder outputs as the backbone receives them: (template, search)
    model.backbone.register_forward_pre_hook(
        lambda m, a: rec["enc"].extend([a[1].features, a[0].features])
    )
    model.bev.register_forward_hook(lambda m, a, o: rec["bev_in"].append(a[0]))
    return rec


@pytest.mark.parametrize("fusion", ["one_way", "two_way"])
@pytest.mark.parametrize("update", ["reread", "updated"])
def test_template_branch_intact(tiny_cfg, fusion, update):
    cfg = dataclasses.replace(tiny_cfg, fusion=fusion, template_update=update, num_stages=3)
    model = MCSTN(cfg).eval()
    rec = _stage_hooks(model)
    t, s1 = make_pair(1, seed=0)
    _, s2 = make_pair(1, seed=1)
    with torch.no_grad():
        model(t, s1)
        t_a = [x.clone() for x in rec["t_out"]]
        rec["t_out"].clear()
        model(t, s2)
        t_b = rec["t_out"]
    same = all(torch.equal(a, b) for a, b in zip(t_a, t_b))
    assert same == (fusion == "one_way")


@pytest.mark.parametrize("dense", ["none", "stages", "stages_localization"])
def test_dense_connection_sums(tiny_cfg, dense):
    cfg = dataclasses.replace(tiny_cfg, dense=dense, num_stages=3)
    model = MCSTN(cfg).eval()
    rec = _stage_hooks(model)
    conv_io = []
    for c in model.bev.convs:
        c.register_forward_hook(lambda m, a, o: conv_io.append((a[0], o)))
    t, s = make_pair(1)
    # the plain modules, so every conv is a module call the hooks see (the fused path is
    # checked against them in test_fusion.py)
    with torch.no_grad(), fused_inference(False):
        model(t, s)
    s0 = rec["enc"][1]  # search pillar features
    outs, ins = rec["stage_out"], rec["stage_in"]
    assert torch.equal(ins[0], s0)
    for i in range(1, 3):
        expect = s0 + sum(outs[:i]) if dense != "none" else outs[i - 1]
        assert torch.allclose(ins[i], expect, atol=1e-6)
    loc = s0 + sum(outs) if dense != "none" else outs[-1]
    assert torch.allclose(rec["bev_in"][0], loc, atol=1e-6)
    for k in range(1, 3):
        x_prev, y_prev = conv_io[k - 1]
        expect = x_prev + y_prev if dense == "stages_localization" else y_prev
        assert torch.allclose(conv_io[k][0], expect, atol=1e-6)


@pytest.mark.parametrize("stages", [1, 2, 3])
@pytest.mark.parametrize("correlation", ["multi", "single"])
def test_stage_counts_and_predictions(tiny_cfg, stages, correlation):
    cfg = dataclasses.replace(tiny_cfg, num_stages=stages, correlation=correlation)
    model = MCSTN(cfg)
    n_cross = sum(st.cross_attn is not None for st in model.backbone.stages)
    assert n_cross == (stages if correlation == "multi" else 1)
    assert model.backbone.stages[-1].cross_attn is not None
    calls = []
    for m in model.modules():
        if isinstance(m, AttentionModule):
            m.register_forward_hook(lambda m, a, o: calls.append(m))
    t, s = make_pair(2)
    preds = model.train()(t, s)
    assert len(preds) == (stages if correlation == "multi" else 1)
    G = cfg.grid_size
    for p in preds:
        assert p["heatmap"].shape == (2, 1, G, G) and p["offset"].shape == (2, 3, G, G)
        assert p["z"].shape == (2, 1, G, G)
    cross = [m for m in calls if any(m is st.cross_attn for st in model.backbone.stages)]
    assert len(cross) == n_cross
    with torch.no_grad():
        assert len(model.eval()(t, s)) == 1
    # two-way adds one module per correlating stage
    two = MCSTN(dataclasses.replace(cfg, fusion="two_way"))
    n_two = sum(st.template_cross_attn is not None for st in two.backbone.stages)
    assert n_two == n_cross


def test_alpha_zero_is_last_stage_loss_only(tiny_cfg):
    t, s = make_pair(2)
    gt = torch.tensor([[0.5, -0.4, 0.1, 0.1], [0.8, -0.4, 0.1, 0.1]])
    size = torch.tensor([[1.8, 4.0, 1.5]] * 2)
    torch.manual_seed(1)
    m01 = MCSTN(tiny_cfg).train()
    preds = m01(t, s)
    assert len(preds) == 2
    tg = encode_targets(gt, size, tiny_cfg)
    loss01, parts = MCSTNLoss(tiny_cfg)(preds, tg)
    s0, s1 = parts["stage0/loss"], parts["stage1/loss"]
    assert abs(parts["loss"] - (s1 + 0.1 * s0)) < 1e-4
    cfg0 = dataclasses.replace(tiny_cfg, loss=LossConfig(deep_supervision_weight=0.0))
    loss0, parts0 = MCSTNLoss(cfg0)(preds, tg)
    assert abs(float(loss0.detach()) - s1) < 1e-5
    m0 = MCSTN(cfg0)
    m0.load_state_dict(m01.state_dict())
    assert len(m0.train()(t, s)) == 1  # no intermediate predictions when α = 0


def test_gradients_reach_every_parameter(tiny_cfg):
    for cfg in (
        tiny_cfg,
        dataclasses.replace(tiny_cfg, fusion="two_way", template_update="updated"),
        dataclasses.replace(tiny_cfg, correlation="single", num_stages=3, dense="none"),
    ):
        model = MCSTN(cfg).train()
        t, s = make_pair(2)
        gt = torch.tensor([[0.5, -0.4, 0.1, 0.1], [0.8, -0.4, 0.1, 0.1]])
        tg = encode_targets(gt, torch.tensor([[1.8, 4.0, 1.5]] * 2), cfg)
        loss, _ = MCSTNLoss(cfg)(model(t, s), tg)
        loss.backward()
        missing = [
            n for n, p in model.named_parameters() if p.grad is None or p.grad.abs().sum() == 0
        ]
        assert not missing, missing


def test_xavier_init_of_attention_stages():
    torch.manual_seed(0)
    model = create_model("mcstn_tiny")
    w = model.backbone.stages[0].self_attn.mlp[0].weight  # (2C, 2C) = (64, 64)
    bound = (6 / (w.shape[0] + w.shape[1])) ** 0.5
    assert w.abs().max() <= bound and w.abs().max() > 0.9 * bound
    # PyTorch default (kaiming-uniform, bound 1/sqrt(fan_in)) elsewhere
    lin = model.encoder.linear1.weight
    assert lin.abs().max() <= 1 / 9**0.5


def test_registry_names():
    from mcstn.model import list_models

    assert "mcstn" in list_models() and "mcstn_tiny" in list_models()
    assert model_config("mcstn_single").correlation == "single"
    m = create_model("mcstn_s3", num_heads=4)
    assert m.cfg.num_stages == 3 and m.cfg.num_heads == 4
