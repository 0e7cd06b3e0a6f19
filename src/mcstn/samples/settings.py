"""The numbers sample generation and the tracker's crops are built from (design §1, §4).

:func:`crop_settings` is the one place the crop numbers are read from the configs; the trainer's
samples (:class:`SampleSettings`) and the tracker (``mcstn.tracking.state``) both use it.
"""

from __future__ import annotations

from dataclasses import dataclass

from mcstn.config.schema import ExperimentConfig, ModelConfig, SampleConfig, TrackerConfig
from mcstn.geometry.crops import CropSettings
from mcstn.geometry.occlusion import SeenShape


def crop_settings(tracker_cfg: TrackerConfig, model_cfg: ModelConfig) -> CropSettings:
    """The crop numbers of design §1 as configured (metres): scale and search margins from
    ``tracker_cfg``, the input cube's half-extents from ``model_cfg``."""
    return CropSettings(
        scale=tracker_cfg.crop_scale,
        search_margin_xy=tracker_cfg.search_margin_xy,
        search_margin_z=tracker_cfg.search_margin_z,
        cube=tuple(model_cfg.cube),
        reference_length=model_cfg.reference_length,
        scale_height=model_cfg.scale_height,
        reference_height=model_cfg.reference_height,
        max_height=model_cfg.max_height,
    )


@dataclass(frozen=True)
class SampleSettings:
    """Everything sample generation needs (metres, degrees for the config's yaw numbers)."""

    samples: SampleConfig
    crop: CropSettings
    search_points: int = 1024
    template_points: int = 512
    passer_shapes: tuple[SeenShape, ...] = ()  # cars to drive past (samples.passers, §4.9)

    @classmethod
    def from_config(cls, cfg: ExperimentConfig) -> SampleSettings:
        crop = crop_settings(cfg.tracker, cfg.model)
        return cls(cfg.samples, crop, cfg.model.search_points, cfg.model.template_points)
