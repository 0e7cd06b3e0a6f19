"""``mcstn track --set``: test-time fields of the checkpoint's config are applied and written
next to the boxes (``<out>.config.yaml``); a field the trained network fixes is refused."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import yaml

from mcstn.cli.main import main
from mcstn.config import ExperimentConfig, ModelConfig
from mcstn.data.scans import write_bin
from mcstn.model import MCSTN
from mcstn.model.checkpoints import save_weights


@pytest.fixture
def scans_and_checkpoint(tmp_path, rng):
    cfg = ExperimentConfig()
    cfg.model = ModelConfig(
        point_channels=(16, 32), num_heads=4, search_points=64, template_points=32
    )
    torch.manual_seed(0)
    ckpt = save_weights(MCSTN(cfg.model), cfg, tmp_path / "model.pt")
    box = np.array([10.0, 0.0, -0.9, 1.7, 4.0, 1.5, 0.1])
    folder = tmp_path / "scans"
    for i in range(3):
        obj = box[:3] + [0.5 * i, 0, 0] + rng.uniform(-0.5, 0.5, (300, 3)) * [4.0, 1.7, 1.5]
        points = np.column_stack([obj, np.zeros(len(obj))]).astype(np.float32)
        write_bin(folder / f"{i:06d}.bin", points)
    argv = ["track", "--scans", str(folder), "--box", ",".join(map(str, box))]
    return [*argv, "--checkpoint", str(ckpt)]


def test_track_refuses_a_field_the_network_fixes(scans_and_checkpoint, tmp_path, capsys):
    out = tmp_path / "boxes.json"
    argv = [*scans_and_checkpoint, "--out", str(out), "--set", "model.num_heads=8"]
    assert main(argv) == 1
    assert "model.num_heads: the network has 4, the run asks for 8" in capsys.readouterr().err
    assert not out.exists()


def test_track_applies_and_records_test_time_fields(scans_and_checkpoint, tmp_path):
    out = tmp_path / "boxes.json"
    sets = ["--set", "model.search_points=48", "--set", "tracker.search_margin_xy=1.5"]
    assert main([*scans_and_checkpoint, "--out", str(out), *sets, "--on-no-points", "keep"]) == 0
    saved = yaml.safe_load((tmp_path / "boxes.config.yaml").read_text())
    assert saved["model"]["search_points"] == 48 and saved["model"]["num_heads"] == 4
    assert saved["tracker"]["search_margin_xy"] == 1.5
    assert saved["tracker"]["empty_search"] == {"enabled": True, "fallback": "keep"}
