"""ONNX export of MCSTN and an onnxruntime inference path.

What the graph contains: everything after pillarization — the point decoration (9 features),
the shared point encoder with its per-pillar max pooling (``ScatterElements`` with
``reduction="max"``, opset 18), the Siamese transformer stages, the BEV scatter, the BEV convs
and the head. Outputs are the last stage's ``heatmap``, ``offset`` and ``z`` maps.

What it does not contain: the pillar *assignment* (:func:`mcstn.model.pillars.voxelize`), which
finds the non-empty cells of each sample and therefore has data-dependent output sizes (the
pillar count M). It runs before the graph, in torch (vectorised, ≈ 0.1 ms for 1536 points), in
:func:`pillar_inputs`. Every axis that depends on the data is dynamic in the graph: points per
branch (P), pillars per sample (M) and the batch (B).

>>> export_onnx(model, "model.onnx")
>>> net = OnnxNetwork("model.onnx", model.cfg)
>>> predictions = net(template, search)        # same list-of-dicts API as MCSTN (eval)
>>> boxes, scores = predict_boxes(net, cfg.model, inputs, "cpu")
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import torch
from torch import Tensor, nn

from mcstn.config.schema import ModelConfig
from mcstn.errors import MCSTNError
from mcstn.model.grid import cell_centres, point_cells
from mcstn.model.pillars import Pillars, PointAssignment, voxelize

OPSET = 18  # ScatterElements(reduction="max") needs opset >= 18
BRANCH_INPUTS = ("points", "slot", "mask", "cells")
OUTPUTS = ("heatmap", "offset", "z")


def onnx_available() -> bool:
    """Whether ``onnx`` and ``onnxruntime`` are importable (the optional extra ``onnx``)."""
    return all(importlib.util.find_spec(m) is not None for m in ("onnx", "onnxruntime"))


def _require_onnx() -> None:
    if not onnx_available():
        raise MCSTNError("ONNX support needs the optional extra: pip install 'mcstn[onnx]'")


def pillar_inputs(points: Tensor, cfg: ModelConfig, mask: Tensor | None = None) -> dict:
    """The pre-step of the graph for one branch: points (B, N, 3) → the graph's four inputs
    (``points`` (P, 3) float, ``slot`` (P,) int64, ``mask`` (B, M) bool, ``cells`` (B, M)
    int64) as torch tensors."""
    a, pmask, cells = voxelize(points.float(), mask, cfg)
    return {"points": a.points, "slot": a.slot, "mask": pmask, "cells": cells}


def _decorate(cfg: ModelConfig, a: PointAssignment) -> Tensor:
    """``PillarEncoder.decorate`` written with ``scatter_add`` (ScatterElements, reduction
    add): the exporter maps ``index_add_`` with repeated indices to an overwriting scatter,
    which would be wrong here. Same features up to float summation order."""
    pts, slot = a.points, a.slot
    sums = pts.new_zeros(a.num_slots, 3).scatter_add(0, slot[:, None].expand(-1, 3), pts)
    cnt = pts.new_zeros(a.num_slots).scatter_add(0, slot, torch.ones_like(pts[:, 0]))
    mean = sums / cnt.clamp_min(1.0)[:, None]
    centre = cell_centres(point_cells(pts[:, :2], cfg), cfg)
    return torch.cat([pts, pts - mean[slot], pts[:, :2] - centre, pts[:, 2:3]], dim=1)


def _pool_nonnegative(x: Tensor, slot: Tensor, num_slots: int) -> Tensor:
    """Per-pillar max of x ≥ 0 (after ReLU) into a zero canvas.

    Equals ``PillarEncoder._pool`` (``include_self=False``) because max(0, values) = values
    for non-negative values, and empty slots stay 0 in both; ONNX's ScatterElements always
    includes the existing data, so this form exports."""
    out = x.new_zeros(num_slots, x.shape[1])
    return out.scatter_reduce(0, slot[:, None].expand_as(x), x, "amax", include_self=True)


class PillarGraph(nn.Module):
    """The exported part of :class:`~mcstn.model.MCSTN`: pillar assignment given as inputs.

    forward(t_points, t_slot, t_mask, t_cells, s_points, s_slot, s_mask, s_cells) →
    (heatmap, offset, z) of the last stage (eval mode). Uses the model's own modules,
    so it computes exactly what ``model(template, search)`` computes.
    """

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def _encode(self, points, slot, mask, cells) -> Pillars:
        enc = self.model.encoder
        num_slots = mask.shape[0] * mask.shape[1]
        a = PointAssignment(points, slot, num_slots)
        x = _decorate(enc.cfg, a)
        h = torch.relu(enc.norm1(enc.linear1(x)))
        pooled = _pool_nonnegative(h, slot, num_slots)
        h = torch.cat([h, pooled[slot]], dim=1)
        h = torch.relu(enc.norm2(enc.linear2(h)))
        feats = _pool_nonnegative(h, slot, num_slots)
        feats = feats.view(mask.shape[0], mask.shape[1], h.shape[1])
        return Pillars(feats, mask, cells)

    def forward(self, *inputs: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        m = self.model
        n = len(BRANCH_INPUTS)
        t = self._encode(*inputs[:n])
        s = self._encode(*inputs[n:])
        feats = m.backbone(s, t, all_stages=False)
        out = m.head(m.bev(feats[-1], s.cells))
        return out["heatmap"], out["offset"], out["z"]


def _example_branches(cfg: ModelConfig, batch: int = 1) -> tuple[dict, dict]:
    from mcstn.model.flops import example_inputs

    template, search = example_inputs(cfg, batch)
    return pillar_inputs(template, cfg), pillar_inputs(search, cfg)


def export_onnx(
    model: nn.Module, path: str | Path, opset: int = OPSET, batch_size: int = 1
) -> Path:
    """Write ``model`` (an :class:`~mcstn.model.MCSTN`) as ONNX to ``path`` with dynamic
    point, pillar and batch axes. Returns the path."""
    _require_onnx()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    was_training = model.training
    device = next(model.parameters()).device
    model = model.float().cpu().eval()
    try:
        t, s = _example_branches(model.cfg, batch_size)
        args = tuple(t[k] for k in BRANCH_INPUTS) + tuple(s[k] for k in BRANCH_INPUTS)
        names = [f"template_{k}" for k in BRANCH_INPUTS] + [f"search_{k}" for k in BRANCH_INPUTS]
        dynamic: dict[str, dict[int, str]] = {}
        for prefix, tag in (("template", "t"), ("search", "s")):
            dynamic[f"{prefix}_points"] = {0: f"{tag}_points"}
            dynamic[f"{prefix}_slot"] = {0: f"{tag}_points"}
            for k in ("mask", "cells"):
                dynamic[f"{prefix}_{k}"] = {0: "batch", 1: f"{tag}_pillars"}
        for k in OUTPUTS:
            dynamic[k] = {0: "batch"}
        import warnings

        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                PillarGraph(model),
                args,
                str(path),
                input_names=names,
                output_names=list(OUTPUTS),
                dynamic_axes=dynamic,
                opset_version=opset,
                dynamo=False,
                do_constant_folding=True,
            )
    finally:
        model.to(device).train(was_training)
    return path


class OnnxNetwork:
    """An exported network run by onnxruntime, callable like ``MCSTN`` in eval mode:
    ``net(template (B, Nt, 3), search (B, Ns, 3))`` → ``[{"heatmap", "offset", "z"}]`` (torch
    tensors on the CPU), so :func:`mcstn.tracking.tracker.predict_boxes` and
    :class:`mcstn.tracking.Tracker` accept it in place of the PyTorch model."""

    training = False

    def __init__(self, path: str | Path, cfg: ModelConfig, threads: int | None = None):
        _require_onnx()
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.log_severity_level = 3  # dynamic-axis shape notes are not problems
        if threads:
            options.intra_op_num_threads = int(threads)
        self.cfg = cfg
        self.path = Path(path)
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        self.input_names = [i.name for i in self.session.get_inputs()]

    # the Tracker calls .to(device).eval() on its model
    def to(self, device) -> OnnxNetwork:
        if torch.device(device).type != "cpu":
            raise MCSTNError("OnnxNetwork runs on the CPU (onnxruntime CPUExecutionProvider)")
        return self

    def eval(self) -> OnnxNetwork:
        return self

    def feeds(self, template: Tensor, search: Tensor, template_mask=None, search_mask=None):
        """The session's input dict for one batch."""
        template = torch.as_tensor(template).float().cpu()
        search = torch.as_tensor(search).float().cpu()
        t = pillar_inputs(template, self.cfg, template_mask)
        s = pillar_inputs(search, self.cfg, search_mask)
        values = {f"template_{k}": v for k, v in t.items()}
        values.update({f"search_{k}": v for k, v in s.items()})
        # inputs the graph does not read (e.g. template_cells) were pruned at export
        return {n: values[n].numpy() for n in self.input_names}

    def __call__(self, template, search, template_mask=None, search_mask=None):
        heat, offset, z = self.session.run(
            list(OUTPUTS), self.feeds(template, search, template_mask, search_mask)
        )
        return [
            {
                "heatmap": torch.from_numpy(heat),
                "offset": torch.from_numpy(offset),
                "z": torch.from_numpy(z),
            }
        ]

    forward = __call__


def load_onnx_tracker(path: str | Path, config, tracker_config=None):
    """A :class:`mcstn.tracking.Tracker` whose network is the exported ONNX graph at ``path``
    (``config``: the ExperimentConfig of the exported checkpoint)."""
    from mcstn.tracking import Tracker

    return Tracker(OnnxNetwork(path, config.model), config, "cpu", tracker_config)


def max_abs_difference(a: dict, b: dict) -> float:
    """Largest absolute difference of two prediction dicts (heatmap, offset, z)."""
    return max(float((a[k].float() - b[k].float()).abs().max()) for k in OUTPUTS)


__all__ = [
    "OnnxNetwork",
    "PillarGraph",
    "export_onnx",
    "load_onnx_tracker",
    "max_abs_difference",
    "onnx_available",
    "pillar_inputs",
]
