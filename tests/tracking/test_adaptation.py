"""First-frame adaptation (design §3.5): per-object heads trained on first-scan pairs, the
shared network untouched, deterministic for a seed, and the lockstep evaluator agreeing with
the one-object tracker."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from mcstn.model.head import V2BHead
from mcstn.tracking import Tracker
from mcstn.tracking.heads import OutputHeads, peaks_with_heads
from mcstn.tracking.lockstep import track_lockstep, track_sequential
from mcstn.tracking.stages.adaptation import adapt_head, adapted_parameters, first_scan_pairs
from mcstn.tracking.state import check_points, crop_settings, start_state

from .runs import configured, seeded_model


def _adapted(cfg, steps=3, pairs=8, layers="head", calibration=False):
    return configured(
        cfg,
        "tracker.adaptation.enabled=true",
        f"tracker.adaptation.steps={steps}",
        f"tracker.adaptation.pairs={pairs}",
        f"tracker.adaptation.layers={layers}",
        f"tracker.calibration.enabled={str(calibration).lower()}",
    )


def _first_state(dataset, tracklet, cfg, seed=0):
    points = check_points(dataset.load_points(tracklet, 0))
    settings = crop_settings(cfg.tracker, cfg.model)
    state = start_state(points, tracklet.boxes[0], settings, np.random.default_rng(seed))
    return state, points, settings


def _parameters(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def test_first_scan_pairs_follow_the_sampler(toy_dataset, tiny_config):
    state, points, settings = _first_state(toy_dataset, toy_dataset.tracklets[0], tiny_config)
    pairs = first_scan_pairs(state, points, settings, tiny_config, 8, np.random.default_rng(1))
    model_cfg = tiny_config.model
    assert len(pairs) == 8
    assert pairs.template.shape == (8, model_cfg.template_points, 3)
    assert pairs.search.shape == (8, model_cfg.search_points, 3)
    # the given box seen from displaced boxes: small, varied offsets; its size
    assert (np.abs(pairs.gt[:, :2]) < 2.5).all() and np.ptp(pairs.gt[:, 0]) > 0
    np.testing.assert_allclose(pairs.box_size, np.tile(state.first_box[3:6], (8, 1)), atol=1e-5)


@pytest.mark.parametrize("layers", ["head", "outputs", "projections"])
def test_loss_on_first_scan_pairs_decreases(toy_dataset, tiny_config, layers):
    cfg = _adapted(tiny_config, steps=15, layers=layers)
    model = seeded_model(cfg)
    state, points, settings = _first_state(toy_dataset, toy_dataset.tracklets[0], cfg)
    rng = np.random.default_rng(1)
    adaptation = adapt_head(
        state, points, model, cfg, cfg.tracker.adaptation, settings, torch.device("cpu"), rng
    )
    assert adaptation.pairs == 8 and len(adaptation.losses) == 15
    assert adaptation.losses[-1] < adaptation.losses[0]
    assert not state.head.training
    assert not any(p.requires_grad for p in state.head.parameters())
    assert isinstance(state.head, V2BHead if layers == "head" else OutputHeads)
    trained = {id(p) for p in adapted_parameters(state.head, layers)}
    shared = dict(model.head.named_parameters())
    for name, own in state.head.named_parameters():
        assert torch.equal(shared[name], own) != (id(own) in trained), name  # only those changed


def test_tracklets_get_their_own_heads_and_the_shared_model_is_unchanged(toy_dataset, tiny_config):
    cfg = _adapted(tiny_config, calibration=True)
    model = seeded_model(cfg)
    before = copy.deepcopy(model.state_dict())
    trackers = []
    for tracklet in toy_dataset.tracklets[:2]:
        tracker = Tracker(model, cfg)
        tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0])
        tracker.track(toy_dataset.load_points(tracklet, 1))
        trackers.append(tracker)
    heads = [t.state.head for t in trackers]
    assert heads[0] is not heads[1] and all(h is not model.head for h in heads)
    assert any(not torch.equal(a, b) for a, b in zip(*map(_parameters, heads)))
    after = model.state_dict()
    assert after.keys() == before.keys()
    for name, value in before.items():
        assert torch.equal(after[name], value), name


def test_same_seed_same_head_and_boxes(toy_dataset, tiny_config):
    cfg = _adapted(tiny_config)
    model = seeded_model(cfg)
    tracklet = toy_dataset.tracklets[1]

    def run(seed):
        tracker = Tracker(model, cfg)
        tracker.init(toy_dataset.load_points(tracklet, 0), tracklet.boxes[0], seed=seed)
        boxes = [tracker.track(toy_dataset.load_points(tracklet, i)).box for i in (1, 2, 3)]
        return _parameters(tracker.state.head), np.stack(boxes)

    (head_a, boxes_a), (head_b, boxes_b), (head_c, _) = run(3), run(3), run(4)
    assert all(torch.equal(a, b) for a, b in zip(head_a, head_b))
    np.testing.assert_array_equal(boxes_a, boxes_b)
    assert any(not torch.equal(a, c) for a, c in zip(head_a, head_c))


@pytest.mark.parametrize("kind", ["V2BHead", "OutputHeads"])
def test_per_input_heads_equal_the_shared_forward_peak(tiny_config, kind):
    model = seeded_model(tiny_config)
    generator = torch.Generator().manual_seed(0)
    template = torch.randn(3, tiny_config.model.template_points, 3, generator=generator)
    search = torch.randn(3, tiny_config.model.search_points, 3, generator=generator)
    own = copy.deepcopy(model.head)
    if kind == "OutputHeads":
        own = OutputHeads(own.heatmap, own.offset, own.z)
    with torch.inference_mode():
        expected = model.forward_peak(template, search)
        mixed = peaks_with_heads(model, template, search, [None, own, None])
    assert mixed.keys() == expected.keys()
    for name, value in expected.items():
        torch.testing.assert_close(mixed[name], value, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("calibration", [False, True])
def test_adapted_lockstep_equals_one_object_trackers(toy_dataset, tiny_config, calibration):
    cfg = _adapted(tiny_config, calibration=calibration)
    model = seeded_model(cfg)
    tracklets = toy_dataset.tracklets[:3]
    batched = track_lockstep(model, cfg, toy_dataset, tracklets, batch_size=2, progress=False)
    single = track_sequential(
        lambda: Tracker(model, cfg), cfg, toy_dataset, tracklets, progress=False
    )
    plain = track_lockstep(model, tiny_config, toy_dataset, tracklets, progress=False)
    by_id = {r.tracklet.id: r for r in batched.runs}
    plain_by_id = {r.tracklet.id: r for r in plain.runs}
    differs = False
    for run in single.runs:
        boxes = np.stack(run.boxes)
        np.testing.assert_allclose(boxes, np.stack(by_id[run.tracklet.id].boxes), atol=1e-4)
        differs |= not np.allclose(boxes, np.stack(plain_by_id[run.tracklet.id].boxes))
    assert differs  # adaptation changed the predictions


@pytest.mark.parametrize("layers", ["head", "outputs", "projections"])
def test_adapted_maps_give_the_full_maps_loss_and_gradients(toy_dataset, tiny_config, layers):
    from mcstn.model import MCSTNLoss, encode_targets
    from mcstn.tracking.stages.adaptation import adapted_maps, frozen_features, trainable_copy

    model = seeded_model(tiny_config)
    state, points, settings = _first_state(toy_dataset, toy_dataset.tracklets[2], tiny_config)
    pairs = first_scan_pairs(state, points, settings, tiny_config, 6, np.random.default_rng(2))
    pairs.gt[0, :2] = 4.7  # a centre on the canvas border: windows cut by its edge
    with torch.no_grad():
        template, search = torch.from_numpy(pairs.template), torch.from_numpy(pairs.search)
        canvas = model.bev_features(template, search)[-1]
        targets = encode_targets(
            torch.from_numpy(pairs.gt), torch.from_numpy(pairs.box_size), tiny_config.model
        )
    criterion = MCSTNLoss(tiny_config.model)
    losses, gradients = [], []
    for full in (True, False):
        head = trainable_copy(model.head, layers)
        if full:
            maps = head(canvas)
        else:
            features = frozen_features(head, canvas, layers)
            maps = adapted_maps(head, features, layers, targets, tiny_config.model)
        loss, _ = criterion([maps], targets)
        loss.backward()
        losses.append(loss.detach())
        gradients.append([p.grad for p in adapted_parameters(head, layers)])
    torch.testing.assert_close(losses[0], losses[1], atol=1e-5, rtol=1e-5)
    for full, windowed in zip(*gradients):
        torch.testing.assert_close(full, windowed, atol=1e-5, rtol=1e-4)
