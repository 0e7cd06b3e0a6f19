"""Readers of the non-KITTI datasets for :func:`mcstn.data.registry.build_dataset`.

* ``nuscenes``: :class:`~mcstn.data.nuscenes.NuScenesTracking` with ``data.root``,
  ``data.version``, ``data.split_file``, ``data.key_frames_only``, ``data.nuscenes_view``;
  ``split`` is a nuScenes split name (train_track, val, ...), ``"all"`` or scene names.
* ``waymo``: :class:`~mcstn.data.waymo_sot.WaymoSOT` with ``data.root``; ``split`` is the
  difficulty: easy / medium / hard, or all (also validation / val / test).
"""

from __future__ import annotations

from mcstn.errors import ConfigError


def build(data_cfg, split: str, category: str | None = None):
    """The dataset of ``data_cfg`` (nuscenes or waymo) for ``split`` and ``category``."""
    category = category or data_cfg.category
    if data_cfg.dataset == "nuscenes":
        from mcstn.data.nuscenes import NuScenesTracking

        return NuScenesTracking(
            data_cfg.root,
            version=getattr(data_cfg, "version", None),
            split=split,
            category=category,
            key_frames_only=data_cfg.key_frames_only,
            split_file=data_cfg.split_file,
            scan_cache_size=data_cfg.scan_cache_size,
            view=getattr(data_cfg, "nuscenes_view", "360"),
        )
    if data_cfg.dataset == "waymo":
        from mcstn.data.waymo_sot import WaymoSOT

        return WaymoSOT(data_cfg.root, category=category, difficulty=split)
    raise ConfigError(f"dataset {data_cfg.dataset!r} has no reader")
