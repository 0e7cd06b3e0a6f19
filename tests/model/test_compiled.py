"""The optional torch.compile path: same results, eager fallback, config plumbing.

TorchInductor itself needs a C++ toolchain and about a minute per graph on 2 cores, so these
tests trace with dynamo's ``eager`` backend (the same graph capture, no code generation);
``benchmarks/run.py --compile`` exercises the inductor build.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from mcstn.config import ExperimentConfig
from mcstn.model import MCSTN, model_config
from mcstn.model.compiled import CompiledNetwork, compile_network
from mcstn.tracking import Tracker

from .conftest import make_pair


@pytest.fixture
def tiny():
    return MCSTN(model_config("mcstn_tiny")).eval()


def test_compiled_capture_matches_eager(tiny):
    compiled = compile_network(tiny, backend="eager")
    template, search = make_pair(batch=2, nt=64, ns=128)
    with torch.inference_mode():
        got = compiled.forward_peak(template, search)
        ref = tiny.forward_peak(template, search)
        full = compiled(template, search)[-1]
        ref_full = tiny(template, search)[-1]
    assert compiled.failed is None
    assert torch.equal(got["index"], ref["index"])
    for key in ("heatmap", "offset", "z"):
        torch.testing.assert_close(got[key], ref[key], atol=1e-5, rtol=1e-4)
        torch.testing.assert_close(full[key], ref_full[key], atol=1e-5, rtol=1e-4)
    assert compile_network(compiled) is compiled


def test_compile_failure_falls_back_to_eager(tiny, monkeypatch):
    def broken(fn, **kwargs):
        def run(*args):
            raise RuntimeError("no C++ compiler found")

        return run

    monkeypatch.setattr(torch, "compile", broken)
    compiled = compile_network(tiny)
    template, search = make_pair(nt=64, ns=128)
    with torch.inference_mode(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = compiled.forward_peak(template, search)
        again = compiled.forward_peak(template, search)  # no second warning, no retry
        ref = tiny.forward_peak(template, search)
    assert "no C++ compiler" in compiled.failed
    assert sum("running the network eagerly" in str(w.message) for w in caught) == 1
    assert torch.equal(got["heatmap"], ref["heatmap"]) and torch.equal(again["z"], ref["z"])


def test_tracker_compile_option_wraps_network(tiny):
    cfg = ExperimentConfig()
    cfg.model = tiny.cfg
    cfg.tracker.compile = True
    tracker = Tracker(tiny, cfg)
    assert isinstance(tracker.model, CompiledNetwork)
    cfg.tracker.compile = False
    assert Tracker(tiny, cfg).model is tiny


def test_compiled_tracker_follows_eager_tracker(tiny, monkeypatch):
    """A whole tracking run through the wrapper (eager backend) gives the eager boxes."""
    import mcstn.model.compiled as compiled_module

    original = compiled_module.CompiledNetwork.__init__

    def eager_backend(self, network, mode=None, backend="inductor"):
        original(self, network, mode, "eager")

    monkeypatch.setattr(compiled_module.CompiledNetwork, "__init__", eager_backend)
    rng = np.random.default_rng(0)
    box = np.array([10.0, 1.0, -0.9, 1.6, 3.9, 1.5, 0.2])
    scans = []
    for i in range(3):
        car = rng.uniform(-0.5, 0.5, (300, 3)) * box[[4, 3, 5]] + box[:3] + [0.3 * i, 0, 0]
        clutter = rng.uniform([-5, -15, -2], [40, 15, 1], (4000, 3))
        scans.append(np.column_stack([np.vstack([car, clutter]), rng.uniform(0, 1, 4300)]))
    cfg = ExperimentConfig()
    cfg.model = tiny.cfg
    results = {}
    for flag in (False, True):
        cfg.tracker.compile = flag
        tracker = Tracker(tiny, cfg)
        tracker.init(scans[0], box)
        results[flag] = [tracker.track(s).box for s in scans[1:]]
    np.testing.assert_allclose(results[True], results[False], atol=1e-4)
