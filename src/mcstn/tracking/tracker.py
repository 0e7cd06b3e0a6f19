"""The MCSTN tracker: one object followed frame by frame through the test-time pipeline
(:mod:`mcstn.tracking.pipeline`, a batch of one). Boxes are (x, y, z, w, l, h, yaw) in the
sensor frame."""

from __future__ import annotations

import numpy as np
import torch

from mcstn.config import ExperimentConfig, TrackerConfig
from mcstn.errors import TrackerInputError
from mcstn.model.compiled import compile_network
from mcstn.tracking.network import predict_boxes
from mcstn.tracking.pipeline import Pipeline, restart_from
from mcstn.tracking.result import TrackResult
from mcstn.tracking.state import TrackState

__all__ = ["Tracker", "TrackResult", "predict_boxes"]


class Tracker:
    """Single-object tracker around a trained MCSTN network.

    >>> tracker = Tracker.from_pretrained("synthetic-car")
    >>> tracker.init(points, box)        # points (N, >=3) sensor frame; box (7,)
    >>> result = tracker.track(points)   # result.box, result.score, result.search_points
    """

    def __init__(
        self,
        model: torch.nn.Module,
        config: ExperimentConfig,
        device: str | torch.device = "cpu",
        tracker_config: TrackerConfig | None = None,
    ) -> None:
        self.device = torch.device(device)
        self.config = config
        self.tracker_config = tracker_config or config.tracker
        self.model = model.to(self.device).eval()
        if self.tracker_config.compile:
            self.model = compile_network(self.model)
        self.pipeline = Pipeline(self.model, config, self.device, self.tracker_config)
        self.settings = self.pipeline.settings
        self.state: TrackState | None = None

    @classmethod
    def from_checkpoint(
        cls, source, device="cpu", tracker_config: TrackerConfig | None = None, overrides=()
    ) -> Tracker:
        """From a training checkpoint, an exported weights file, or a shipped model name.
        ``overrides`` (``"tracker.network_only=true"``, ``"model.search_points=2048"``) set
        test-time fields; one that would change the trained network (``"model.num_heads=4"``)
        raises ConfigError (:func:`mcstn.model.checkpoints.network_config_for_run`).
        ``tracker_config`` then replaces the whole tracker section."""
        from dataclasses import replace

        from mcstn.model.checkpoints import load_network

        model, cfg = load_network(source, device, overrides)
        if tracker_config is not None:
            cfg = replace(cfg, tracker=tracker_config)
        return cls(model, cfg, device)

    @classmethod
    def from_pretrained(cls, name: str, device="cpu", tracker_config=None) -> Tracker:
        """A model shipped inside the package, e.g. ``"synthetic-car"``."""
        from mcstn.model.checkpoints import pretrained_path

        return cls.from_checkpoint(pretrained_path(name), device, tracker_config)

    def init(
        self, points: np.ndarray, box: np.ndarray, seed=None, timestamp=None, pose=None
    ) -> None:
        """Start tracking ``box`` (7,) in the first scan ``points`` (N, >=3). ``seed`` (an int,
        a ``numpy.random.Generator`` or anything ``default_rng`` takes) is the object's seed:
        the network's point sampling and every stage's stream derive from it; ``timestamp``
        (seconds), given here and to every ``track``, turns on the motion prior for long
        gaps between scans (design §3.4); ``pose`` (4, 4), the scan's sensor pose in any fixed
        frame, given here and to every ``track``, turns on the stages that use the sensor's ego
        motion (design §3.11)."""
        seed = self.tracker_config.seed if seed is None else seed
        self.state = self.pipeline.start([points], [box], [seed], [timestamp], [pose])[0]

    def track(self, points: np.ndarray, timestamp: float | None = None, pose=None) -> TrackResult:
        """Predict the object's box in the next scan (``timestamp``: its time, seconds;
        ``pose``: its sensor pose (4, 4), in the frame of ``init``'s)."""
        if self.state is None:
            raise TrackerInputError("call init(points, box) before track(points)")
        return self.pipeline.step([self.state], [points], [timestamp], poses=[pose])[0]

    def restart_from(self, box: np.ndarray) -> None:
        """Take ``box`` (7,) as the last box, the stages' too (a displaced start)."""
        if self.state is None:
            raise TrackerInputError("call init(points, box) before restart_from(box)")
        restart_from(self.state, box)
