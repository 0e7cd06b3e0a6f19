"""Build the tracking dataset a config names (one entry point for train, eval and demo)."""

from __future__ import annotations

from mcstn.config import DataConfig
from mcstn.errors import ConfigError


def build_dataset(data_cfg: DataConfig, split: str, category: str | None = None):
    """The dataset of ``data_cfg`` restricted to ``split`` (train/val/test/all) and a category."""
    category = category or data_cfg.category
    if data_cfg.dataset == "kitti":
        from mcstn.data.kitti import KittiTracking

        dataset = KittiTracking(
            data_cfg.root,
            split=split,
            category=category,
            legacy_calibration=data_cfg.legacy_calibration,
            scan_cache_size=data_cfg.scan_cache_size,
        )
    else:
        try:
            from mcstn.data import registry_ext  # nuScenes / Waymo readers, when installed
        except ImportError:
            raise ConfigError(
                f"dataset {data_cfg.dataset!r} has no reader in this version"
            ) from None
        dataset = registry_ext.build(data_cfg, split, category)
    if data_cfg.max_tracklets is not None:
        dataset.tracklets = dataset.tracklets[: data_cfg.max_tracklets]
    return dataset
