"""``Tracker.from_checkpoint(..., overrides=..., tracker_config=...)``: test-time fields are
applied and recorded in ``tracker.config``; a field the trained network fixes is refused."""

from __future__ import annotations

import pytest
import torch

from mcstn.config import ExperimentConfig, ModelConfig, TrackerConfig, save_config
from mcstn.config.schema import EmptySearchConfig
from mcstn.errors import ConfigError
from mcstn.model import MCSTN
from mcstn.model.checkpoints import save_weights
from mcstn.tracking import Tracker


@pytest.fixture
def checkpoint(tmp_path):
    cfg = ExperimentConfig(model=ModelConfig(point_channels=(16, 32), num_heads=4))
    torch.manual_seed(0)
    return save_weights(MCSTN(cfg.model), cfg, tmp_path / "model.pt")


def test_from_checkpoint_refuses_a_field_the_network_fixes(checkpoint):
    with pytest.raises(ConfigError, match=r"model\.num_heads: the network has 4"):
        Tracker.from_checkpoint(checkpoint, overrides=["model.num_heads=8"])


def test_from_checkpoint_applies_and_records_test_time_fields(checkpoint, tmp_path):
    tracker = Tracker.from_checkpoint(
        checkpoint,
        tracker_config=TrackerConfig(empty_search=EmptySearchConfig(enabled=True)),
        overrides=["model.search_points=48", "model.legacy_clamp=true"],
    )
    assert tracker.config.model.search_points == 48 and tracker.config.model.legacy_clamp
    assert tracker.config.model.num_heads == 4
    assert tracker.tracker_config is tracker.config.tracker
    assert tracker.tracker_config.empty_search.enabled
    assert [stage.name for stage in tracker.pipeline.stage_types] == ["empty_search"]
    save_config(tracker.config, tmp_path / "config.yaml")
    assert "search_points: 48" in (tmp_path / "config.yaml").read_text()
