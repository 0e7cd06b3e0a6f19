"""The network's part of a tracking step: one batched forward pass over the step inputs of
many objects, decoded into boxes in the sensor frame (design §1, §3.1)."""

from __future__ import annotations

import numpy as np
import torch

from mcstn.config import ExperimentConfig, TrackerConfig
from mcstn.geometry import apply_offset, box_offset
from mcstn.hardware import resolve_precision
from mcstn.tracking.heads import peaks_with_heads
from mcstn.tracking.state import StepInputs, crop_settings
from mcstn.tracking.views import (
    agreeing,
    configured_views,
    mean_of_agreeing,
    turned_back,
    viewed_inputs,
)


def eager_network(model: torch.nn.Module) -> torch.nn.Module:
    """The eager MCSTN behind a compiled wrapper (``bev_features`` and ``head`` live there)."""
    return getattr(model, "network", model)


def predict_boxes(
    model: torch.nn.Module,
    model_cfg,
    inputs: list[StepInputs],
    device: torch.device,
    precision: str = "fp32",
    generator=None,
    heads: list | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One batched forward pass: new boxes (B, 7) and scores (B,) for B step inputs.
    ``precision="bf16"`` runs the network under bfloat16 autocast (decoding stays float32)
    where the hardware computes bf16 natively, float32 elsewhere (:mod:`mcstn.hardware`);
    ``"bf16-force"`` runs bf16 anyway. ``generator`` (CPU; one, or a list of one per input)
    draws the noise of ``legacy_clamp``. ``heads`` (B,): each input's own V2B head
    (first-frame adaptation) or None for the shared one; the BEV canvases are computed
    batched either way."""
    from mcstn.model import decode_peak, decode_predictions

    device = torch.device(device)
    bf16 = resolve_precision(precision, device) == "bf16"
    template = torch.from_numpy(np.stack([s.template for s in inputs])).to(device)
    search = torch.from_numpy(np.stack([s.search for s in inputs])).to(device)
    autocast = torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16)
    forward_peak = getattr(model, "forward_peak", None)  # MCSTN; other networks: full maps
    own_heads = heads is not None and any(head is not None for head in heads)
    with torch.inference_mode():
        with autocast:
            if own_heads:
                predictions = peaks_with_heads(eager_network(model), template, search, heads)
            elif forward_peak:
                predictions = forward_peak(template, search)
            else:
                predictions = model(template, search)[-1]
        head = {k: v.float() if v.is_floating_point() else v for k, v in predictions.items()}
        decode = decode_peak if forward_peak else decode_predictions
        references = np.stack([s.reference_box for s in inputs])
        scales = np.array([s.size_scales for s in inputs])  # (B, 3) size normalisation, §1.1
        sizes = torch.from_numpy(references[:, 3:6] * scales[:, [1, 0, 2]])  # (B, 3) w, l, h m
        offsets, scores = decode(head, model_cfg, generator, sizes)
    offsets = offsets.double().cpu().numpy()  # (B, 4) dx, dy, dz (m), dyaw (rad), search frame
    offsets[:, :3] /= scales  # metres as the network saw them -> the scan's
    return apply_offset(references, offsets), scores.float().cpu().numpy()


class NetworkRunner:
    """A trained network with what its steps need: the config, the crop numbers, the device,
    the arithmetic and the symmetric views (design §3.10)."""

    def __init__(
        self, model: torch.nn.Module, cfg: ExperimentConfig, tracker: TrackerConfig, device
    ) -> None:
        self.model, self.cfg, self.tracker = model, cfg, tracker
        self.device = torch.device(device)
        self.settings = crop_settings(tracker, cfg.model)
        self.views = configured_views(tracker)

    def predict(
        self, inputs: list[StepInputs], heads: list, generators
    ) -> tuple[np.ndarray, np.ndarray]:
        """Boxes (B, 7) and scores (B,) of B inputs, each with its object's head (None: the
        shared one); ``generators``: the clamp noise's, one per input or one for all. With
        more than one view, one forward pass over every view of every input (design §3.10)."""
        boxes, scores, _ = self.predict_views(inputs, heads, generators)
        return boxes, scores

    def predict_views(
        self, inputs: list[StepInputs], heads: list, generators
    ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray] | None]:
        """:meth:`predict`, and each input's boxes (K_b, 7) of its views that agree with its
        own (the own view's first; design §3.10), or None with one view or without
        ``tracker.views.refine_each``."""
        views = self.views
        batch = inputs
        if len(views) > 1:  # view k of input b is row k * B + b
            batch, heads = viewed_inputs(inputs, views), list(heads) * len(views)
            if isinstance(generators, list | tuple):
                generators = list(generators) * len(views)
        boxes, scores = predict_boxes(
            self.model,
            self.cfg.model,
            batch,
            self.device,
            self.tracker.precision,
            generators,
            heads,
        )
        if len(views) == 1:
            return boxes, scores, None
        references = np.stack([s.reference_box for s in batch])
        offsets = box_offset(boxes, references)  # (K*B, 4), each in its view's frame
        back = turned_back(offsets, views)  # (K, B, 4), the steps' frames
        near = agreeing(back, self.tracker.views.agree_m)  # (K, B)
        own = references[: len(inputs)]
        each = None
        if self.tracker.views.refine_each:  # only refinement from each view reads them
            each = [apply_offset(own[b], back[near[:, b], b]) for b in range(len(inputs))]
        return apply_offset(own, mean_of_agreeing(back, near)), scores[: len(inputs)], each
