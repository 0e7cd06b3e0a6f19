"""First-frame adaptation (design §3.5): the network's head fine-tuned, per object, on training
pairs cut from the first scan, where the true box is known, before the object is tracked.

At ``init`` the training sampler's recipe (:mod:`mcstn.samples.pairs`) runs on the first scan
alone: the template is the given box's crop (first and previous template alike, as at the
first tracking step); each search region is cut from the same scan around the given box
displaced by the sampler's search offset (``first_sigma`` for every
``candidates_per_frame``-th pair, ``other_sigma`` for the others, as training draws its
candidates), redrawn while it holds too few points, then augmented as training augments
(:mod:`mcstn.samples.augment`; with augmentation off in the config, point dropout only) and
re-sampled to the network's point counts. The targets and the loss are training's
(:func:`mcstn.model.encode_targets`, :class:`mcstn.model.MCSTNLoss`).

The shared network computes the pairs' BEV canvases once, without gradients; then a copy of
its head takes ``steps`` full-batch Adam steps on them. The copy belongs to one tracklet
(``TrackState.head``); the shared network is never changed. Every random draw comes from the
stage's own stream of the object's seed, so a seed fixes the result. BatchNorm layers keep
their running statistics (32 pairs of one object are no population to re-estimate them on).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from mcstn.config import ExperimentConfig
from mcstn.config.schema import AdaptationConfig, AugmentConfig, ModelConfig
from mcstn.errors import ConfigError
from mcstn.geometry import CropSettings, apply_offset, crop_search_region, sample_points
from mcstn.model.fastpath import from_pixels, pixels
from mcstn.model.head import neighbourhood
from mcstn.samples.augment import augment_points, draw_augmentation, shift_ground, view_sample
from mcstn.samples.cache import cache_region, crop_cylinder
from mcstn.samples.offsets import draw_search_offset
from mcstn.samples.pairs import pair_target
from mcstn.samples.settings import SampleSettings
from mcstn.tracking.heads import OutputHeads
from mcstn.tracking.network import eager_network
from mcstn.tracking.stages.base import FirstScan, Stage
from mcstn.tracking.state import TrackState


@dataclass
class FirstScanPairs:
    """Training pairs of one object cut from its first scan (canonical frames, metres)."""

    template: np.ndarray  # (K, Nt, 3) float32, the given box's frame
    search: np.ndarray  # (K, Ns, 3) float32, each displaced box's frame
    gt: np.ndarray  # (K, 4) float32: x, y, z m, yaw rad of the given box in the search frame
    box_size: np.ndarray  # (K, 3) float32 w, l, h m (scaled with the points)

    def __len__(self) -> int:
        return len(self.gt)


@dataclass
class Adaptation:
    """What adapting one object's head did (the head itself is ``TrackState.head``)."""

    pairs: int  # training pairs cut from the first scan
    losses: list[float] = field(default_factory=list)  # training loss before each step
    seconds: float = 0.0  # wall time of the whole adaptation (pairs, canvases, steps)


def pair_augmentation(cfg: ExperimentConfig) -> AugmentConfig:
    """Training's augmentation when the config enables it, else point dropout only."""
    augment = cfg.samples.augment
    if augment.enabled:
        return augment
    return AugmentConfig(enabled=True, dropout=augment.dropout, jitter=0.0, scale=0.0)


def first_scan_pairs(
    state: TrackState,
    points: np.ndarray,
    settings: CropSettings,
    cfg: ExperimentConfig,
    count: int,
    rng: np.random.Generator,
) -> FirstScanPairs | None:
    """``count`` training pairs of ``state``'s object on its first scan ``points`` (N, 3),
    drawn from ``rng`` (the stage's stream); a pair whose every redraw left
    ``samples.min_points`` or fewer search points is left out. None when no pair could be cut."""
    box, samples, model_cfg = state.first_box, cfg.samples, cfg.model
    sample_settings = SampleSettings(samples, settings, model_cfg.search_points)
    near = crop_cylinder(points, box, *cache_region(box, sample_settings))  # every crop's points
    template_points = np.concatenate([state.first_template, state.previous_template], 0)
    if len(template_points) <= samples.min_points:
        return None
    augment = pair_augmentation(cfg)
    rows: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    for k in range(count):
        first = k % samples.candidates_per_frame == 0  # training's candidate 0
        sigma = samples.first_sigma if first else samples.other_sigma
        for _ in range(samples.max_redraws + 1):
            reference = apply_offset(box, draw_search_offset(rng, box, sigma))
            search = crop_search_region(near, reference, settings)
            if len(search) > samples.min_points:
                break
        else:
            continue
        target, size = pair_target(box, reference, settings)  # training's (§1.1)
        aug = draw_augmentation(rng, augment)
        search = shift_ground(search, float(target[2] - size[2] / 2), aug.ground_dz)
        template = shift_ground(template_points, float(-size[2] / 2), aug.ground_dz)
        search = augment_points(search, aug.keep_search, aug, rng)
        template = augment_points(template, aug.keep_template, aug, rng)
        target[:3] *= aug.scale
        template, search, target = view_sample(template, search, target, aug)
        search, _ = sample_points(search, model_cfg.search_points, rng)
        template, _ = sample_points(template, model_cfg.template_points, rng)
        rows.append((template, search, target, size * aug.scale))
    if not rows:
        return None
    template, search, gt, box_size = (np.stack(column) for column in zip(*rows))
    return FirstScanPairs(template, search, gt, box_size.astype(np.float32))


def trainable_copy(head: nn.Module, layers: str) -> nn.Module:
    """A copy of ``head`` whose ``layers`` (see :data:`ADAPTED_LAYERS`) train, in training
    mode with every BatchNorm in eval mode (running statistics used and kept)."""
    head = copy.deepcopy(head).train().requires_grad_(False)
    for module in head.modules():
        if isinstance(module, nn.modules.batchnorm._BatchNorm):
            module.eval()
    for parameter in adapted_parameters(head, layers):
        parameter.requires_grad_(True)
    return head


ADAPTED_LAYERS = {
    "head": "the whole V2B head (neck and output convolutions)",
    "outputs": "the three output heads (3x3 conv, ReLU, 1x1 conv); the neck stays frozen",
    "projections": "the output heads' last 1x1 convolutions only",
}


def _outputs(head: nn.Module) -> tuple[nn.Sequential, ...]:
    return head.heatmap, head.offset, head.z


def adapted_parameters(head: nn.Module, layers: str) -> list[nn.Parameter]:
    """The parameters of ``head`` that first-frame adaptation trains."""
    if layers == "head":
        return list(head.parameters())
    if layers == "outputs":
        return [p for output in _outputs(head) for p in output.parameters()]
    if layers == "projections":
        return [p for output in _outputs(head) for p in output[2].parameters()]
    raise ValueError(f"adaptation layers must be one of {sorted(ADAPTED_LAYERS)}: {layers!r}")


def frozen_features(head: nn.Module, canvas: torch.Tensor, layers: str):
    """What the frozen part of ``head`` makes of the canvases (B, C, G, G), computed once
    without gradients: the canvases (``head``), the neck's features (``outputs``) or each
    output head's hidden layer as a (B·G·G, m) pixel matrix (``projections``)."""
    if layers == "head":
        return canvas
    with torch.no_grad():
        features = head.neck(canvas)
        if layers == "outputs":
            return features
        return [pixels(torch.relu(output[0](features))).contiguous() for output in _outputs(head)]


def output_near(
    output: nn.Sequential, x: torch.Tensor, center: torch.Tensor, radius: int
) -> torch.Tensor:
    """An output head (k×k 'same' conv → ReLU → 1×1 conv) on x (B, C, G, G), evaluated only
    on the (2·radius + 1)² cells around each sample's flat cell ``center`` (B,) and zero
    elsewhere → (B, cout, G, G). Where the loss reads the map only there (the offset and z
    targets' masks), it sees the same values and gradients as from the full map."""
    conv, _, project = output
    size = 2 * radius + 1
    B, _, G, _ = x.shape
    window = neighbourhood(x, center, size + conv.kernel_size[0] - 1)  # zero off the canvas
    hidden = torch.relu(F.conv2d(window, conv.weight, conv.bias, dilation=conv.dilation))
    values = project(hidden).permute(0, 2, 3, 1)  # (B, size, size, cout)
    steps = torch.arange(-radius, radius + 1, device=x.device)
    rows = torch.div(center, G, rounding_mode="floor")[:, None, None] + steps[None, :, None]
    cols = (center % G)[:, None, None] + steps[None, None, :]
    rows, cols = torch.broadcast_tensors(rows, cols)  # (B, size, size)
    inside = (rows >= 0) & (rows < G) & (cols >= 0) & (cols < G)
    batch = torch.arange(B, device=x.device)[:, None, None].expand_as(rows)
    full = values.new_zeros(B, G, G, values.shape[-1])
    full = full.index_put((batch[inside], rows[inside], cols[inside]), values[inside])
    return full.permute(0, 3, 1, 2)


def adapted_maps(
    head: nn.Module, features, layers: str, targets: dict[str, torch.Tensor], cfg: ModelConfig
) -> dict[str, torch.Tensor]:
    """The head's output maps (``V2BHead.forward``) from :func:`frozen_features`, as far as
    the loss reads them: the offset and z maps only around the target's centre cell."""
    if layers == "projections":
        batch, grid = len(features[0]) // cfg.grid_size**2, cfg.grid_size
        maps = {}
        for name, output, hidden in zip(("heatmap", "offset", "z"), _outputs(head), features):
            project = output[2]
            rows = torch.addmm(project.bias, hidden, project.weight.flatten(1).T)  # (B·G·G, c)
            maps[name] = from_pixels(rows, batch, grid, grid)
        return maps
    x = head.neck(features) if layers == "head" else features
    center, radius = targets["center_index"], cfg.loss.offset_radius
    return {
        "heatmap": head.heatmap(x),
        "offset": output_near(head.offset, x, center, radius),
        "z": output_near(head.z, x, center, 0),
    }


def fit_head(
    model: nn.Module,
    cfg: ExperimentConfig,
    pairs: FirstScanPairs,
    adaptation: AdaptationConfig,
    device: torch.device,
) -> tuple[nn.Module, list[float]]:
    """A copy of ``model.head`` after ``adaptation.steps`` full-batch Adam steps (learning
    rate ``adaptation.lr``) on ``adaptation.layers`` for ``pairs``,
    whose canvases the frozen shared network computes once → (head in eval mode without
    gradients, the training loss before each step). With the neck frozen (``outputs``,
    ``projections``) the head kept is the object's :class:`OutputHeads` only."""
    from mcstn.model import MCSTNLoss, encode_targets

    network, layers = eager_network(model), adaptation.layers
    template = torch.from_numpy(pairs.template).to(device)
    search = torch.from_numpy(pairs.search).to(device)
    with torch.no_grad():
        canvas = network.bev_features(template, search)[-1]  # (K, C, G, G)
        targets = encode_targets(
            torch.from_numpy(pairs.gt).to(device),
            torch.from_numpy(pairs.box_size).to(device),
            cfg.model,
        )
    head = trainable_copy(network.head, layers)
    features = frozen_features(head, canvas, layers)
    criterion = MCSTNLoss(cfg.model)
    optimizer = torch.optim.Adam(adapted_parameters(head, layers), lr=adaptation.lr)
    losses = []
    for _ in range(adaptation.steps):
        optimizer.zero_grad(set_to_none=True)
        maps = adapted_maps(head, features, layers, targets, cfg.model)
        loss, _ = criterion([{k: v.float() for k, v in maps.items()}], targets)
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    head = head.eval().requires_grad_(False)
    if layers != "head":  # the neck is the shared one: keep the output heads only
        head = OutputHeads(head.heatmap, head.offset, head.z).eval()
    return head, losses


def adapt_head(
    state: TrackState,
    points: np.ndarray,
    model: nn.Module,
    cfg: ExperimentConfig,
    adaptation: AdaptationConfig,
    settings: CropSettings,
    device: torch.device,
    rng: np.random.Generator,
) -> Adaptation | None:
    """First-frame adaptation of ``state`` on its first scan ``points`` (N, 3) as
    ``adaptation`` says, drawing from ``rng``: sets ``state.head`` to the object's own head.
    None (and no head) when the scan gave no training pair."""
    start = time.perf_counter()
    if not hasattr(eager_network(model), "bev_features"):
        raise ConfigError("first-frame adaptation needs the PyTorch MCSTN network (bev_features)")
    pairs = first_scan_pairs(state, points, settings, cfg, adaptation.pairs, rng)
    if pairs is None:
        return None
    state.head, losses = fit_head(model, cfg, pairs, adaptation, device)
    return Adaptation(len(pairs), losses, time.perf_counter() - start)


class AdaptationStage(Stage):
    """First-frame adaptation (design §3.5): at start the object gets its own head, which the
    network's steps (and calibration's) then use; it adjusts no box."""

    name = "adaptation"

    def __init__(self, adaptation: Adaptation) -> None:
        self.adaptation = adaptation

    @classmethod
    def start(cls, first: FirstScan) -> AdaptationStage | None:
        runner = first.network
        rng = first.state.streams.stage(cls.name)
        adaptation = adapt_head(
            first.state,
            first.points,
            runner.model,
            first.cfg,
            first.tracker.adaptation,
            first.settings,
            runner.device,
            rng,
        )
        return None if adaptation is None else cls(adaptation)
