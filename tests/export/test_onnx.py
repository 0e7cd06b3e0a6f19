"""ONNX export: the onnxruntime path gives the PyTorch network's maps and decoded boxes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from mcstn.config import ExperimentConfig  # noqa: E402
from mcstn.config.schema import ModelConfig  # noqa: E402
from mcstn.export.onnx import OnnxNetwork, export_onnx, max_abs_difference  # noqa: E402
from mcstn.model import MCSTN, decode_predictions  # noqa: E402
from mcstn.model.checkpoints import save_weights  # noqa: E402
from mcstn.tracking import Tracker  # noqa: E402
from mcstn.tracking.tracker import predict_boxes  # noqa: E402

TINY = dict(point_channels=(16, 32), num_heads=4, search_points=128, template_points=64)


def _points(batch: int, n: int, extent, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(batch, n, 3, generator=g) * 2 - 1) * torch.tensor(extent)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.manual_seed(0)
    cfg = ExperimentConfig(model=ModelConfig(**TINY))
    model = MCSTN(cfg.model).eval()
    # non-trivial BatchNorm statistics, so that eval-mode normalisation is exercised
    for m in model.modules():
        if isinstance(m, (torch.nn.BatchNorm1d, torch.nn.BatchNorm2d)):
            m.running_mean.uniform_(-0.1, 0.1)
            m.running_var.uniform_(0.5, 1.5)
    root = tmp_path_factory.mktemp("onnx")
    ckpt = root / "tiny.pt"
    save_weights(model, cfg, ckpt)  # float32 weights file, read by load_network
    return model, cfg, ckpt, root


def test_export_cli_and_maps_match_with_dynamic_point_counts(exported):
    from mcstn.cli.main import main

    model, cfg, ckpt, root = exported
    path = root / "tiny.onnx"
    assert main(["export", "--checkpoint", str(ckpt), "--onnx", str(path)]) == 0
    net = OnnxNetwork(path, cfg.model)
    # two different point counts and batch sizes: the graph's axes are dynamic
    for batch, nt, ns, seed in ((1, 64, 128, 0), (2, 150, 700, 1)):
        t = _points(batch, nt, [2.0, 1.0, 0.8], seed)
        s = _points(batch, ns, [4.0, 2.0, 1.6], seed + 10)
        with torch.no_grad():
            ref = model(t, s)[-1]
        out = net(t, s)[-1]
        assert out["heatmap"].shape == ref["heatmap"].shape
        assert max_abs_difference(ref, out) < 1e-4
        off_ref, score_ref = decode_predictions(ref, cfg.model)
        off, score = decode_predictions(out, cfg.model)
        assert torch.allclose(off, off_ref, atol=1e-4)
        assert torch.allclose(score, score_ref, atol=1e-4)


def test_onnx_tracker_gives_the_same_boxes(exported):
    from mcstn.tracking.state import StepInputs

    model, cfg, _, root = exported
    path = export_onnx(model, root / "direct.onnx")
    net = OnnxNetwork(path, cfg.model)
    rng = np.random.default_rng(0)
    inputs = [
        StepInputs(
            template=rng.uniform(-1, 1, (64, 3)).astype(np.float32),
            search=(rng.uniform(-1, 1, (128, 3)) * [3, 2, 1]).astype(np.float32),
            reference_box=np.array([10.0 + k, 2.0, -1.0, 1.6, 3.9, 1.5, 0.3 * k]),
            search_count=128,
            template_count=64,
            no_points=False,
        )
        for k in range(3)
    ]
    boxes_ref, scores_ref = predict_boxes(model, cfg.model, inputs, torch.device("cpu"))
    boxes, scores = predict_boxes(net, cfg.model, inputs, torch.device("cpu"))
    assert np.abs(boxes - boxes_ref).max() < 1e-4
    assert np.abs(scores - scores_ref).max() < 1e-4
    # and a whole tracker runs on it
    tracker = Tracker(net, cfg)
    scan = np.concatenate([rng.uniform(-20, 20, (3000, 3)), rng.normal([10, 2, -1], 0.5, (300, 3))])
    tracker.init(scan, inputs[0].reference_box)
    result = tracker.track(scan)
    assert result.box.shape == (7,) and np.isfinite(result.box).all()
