"""Build the tracking dataset a config names (one entry point for train, eval and demo).

* ``kitti``: :class:`~mcstn.data.kitti.KittiTracking`; ``split`` is train / val / test / all
  or scene numbers (``0``, ``19-20``, ``0,3``).
* ``nuscenes``: :class:`~mcstn.data.nuscenes.NuScenesTracking` with ``data.root``,
  ``data.version``, ``data.split_file``, ``data.key_frames_only``, ``data.nuscenes_view``;
  ``split`` is a nuScenes split name (train_track, val, ...), ``"all"`` or scene names.
* ``waymo``: :class:`~mcstn.data.waymo_sot.WaymoSOT` with ``data.root``; ``split`` is the
  difficulty: easy / medium / hard, or all (also validation / val / test).
"""

from __future__ import annotations

from mcstn.config import DataConfig
from mcstn.errors import ConfigError


def build_dataset(data_cfg: DataConfig, split: str, category: str | None = None):
    """The dataset of ``data_cfg`` restricted to ``split`` and a category."""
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
    elif data_cfg.dataset == "nuscenes":
        from mcstn.data.nuscenes import NuScenesTracking

        dataset = NuScenesTracking(
            data_cfg.root,
            version=getattr(data_cfg, "version", None),
            split=split,
            category=category,
            key_frames_only=data_cfg.key_frames_only,
            split_file=data_cfg.split_file,
            scan_cache_size=data_cfg.scan_cache_size,
            view=getattr(data_cfg, "nuscenes_view", "360"),
        )
    elif data_cfg.dataset == "waymo":
        from mcstn.data.waymo_sot import WaymoSOT

        dataset = WaymoSOT(data_cfg.root, category=category, difficulty=split)
    else:
        raise ConfigError(f"dataset {data_cfg.dataset!r} has no reader")
    if data_cfg.max_tracklets is not None:
        dataset.tracklets = dataset.tracklets[: data_cfg.max_tracklets]
    return dataset
