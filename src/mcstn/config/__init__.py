"""One configuration system: typed dataclasses loaded strictly from YAML, plus overrides."""

from mcstn.config.base import (
    from_dict,
    load_config,
    merge_overrides,
    override_keys,
    parse_override,
    read_yaml,
    save_config,
    to_dict,
)
from mcstn.config.schema import (
    DataConfig,
    EvalConfig,
    ExperimentConfig,
    LossConfig,
    ModelConfig,
    SampleConfig,
    TrackerConfig,
    TrainConfig,
)
from mcstn.config.shipped import SHIPPED_CONFIG_DIR, resolve_config, shipped_configs


def load_experiment(path=None, overrides=()) -> ExperimentConfig:
    """Load an :class:`ExperimentConfig` from a YAML file, or a shipped config by name (e.g.
    ``kitti_car``, :func:`resolve_config`), or defaults (``path=None``), plus overrides."""
    source = resolve_config(path) if path is not None else None
    return load_config(ExperimentConfig, source, list(overrides))


__all__ = [
    "DataConfig",
    "EvalConfig",
    "ExperimentConfig",
    "LossConfig",
    "ModelConfig",
    "SHIPPED_CONFIG_DIR",
    "SampleConfig",
    "TrackerConfig",
    "TrainConfig",
    "from_dict",
    "load_config",
    "load_experiment",
    "merge_overrides",
    "override_keys",
    "parse_override",
    "read_yaml",
    "resolve_config",
    "save_config",
    "shipped_configs",
    "to_dict",
]
