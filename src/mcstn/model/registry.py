"""Named model configurations (timm-style): ``create_model(name_or_config)``, ``list_models()``."""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

from mcstn.config.schema import LossConfig, ModelConfig
from mcstn.errors import ConfigError
from mcstn.model.network import MCSTN

_REGISTRY: dict[str, Callable[[], ModelConfig]] = {}


def register_model(name: str, doc: str = ""):
    """Decorator: register a zero-argument function returning a ModelConfig under ``name``."""

    def deco(fn: Callable[[], ModelConfig]) -> Callable[[], ModelConfig]:
        if name in _REGISTRY:
            raise ValueError(f"model {name!r} is already registered")
        fn.__doc__ = fn.__doc__ or doc
        _REGISTRY[name] = fn
        return fn

    return deco


def list_models() -> list[str]:
    return sorted(_REGISTRY)


def model_config(name: str) -> ModelConfig:
    """The ModelConfig registered as ``name``."""
    if name not in _REGISTRY:
        raise ConfigError(f"unknown model {name!r} (known: {', '.join(list_models())})")
    cfg = _REGISTRY[name]()
    cfg.name = name
    return cfg


def _apply(cfg: ModelConfig, overrides: dict[str, Any]) -> ModelConfig:
    loss = overrides.pop("loss", None)
    try:
        cfg = dataclasses.replace(cfg, **overrides)
        if isinstance(loss, dict):
            cfg.loss = dataclasses.replace(cfg.loss, **loss)
        elif isinstance(loss, LossConfig):
            cfg.loss = loss
    except TypeError as exc:
        raise ConfigError(f"bad model override: {exc}") from None
    return cfg


def create_model(name_or_config: str | ModelConfig = "mcstn", **overrides: Any) -> MCSTN:
    """Build an MCSTN from a registered name or a ModelConfig (+ field overrides)."""
    if isinstance(name_or_config, ModelConfig):
        cfg = copy.deepcopy(name_or_config)
    else:
        cfg = model_config(name_or_config)
    if overrides:
        cfg = _apply(cfg, dict(overrides))
    return MCSTN(cfg)


@register_model("mcstn")
def _mcstn() -> ModelConfig:
    """The release: 2 stages, multi-correlation, one-way fusion, dense stages + localization."""
    return ModelConfig()


for _n in (1, 3, 4):
    register_model(f"mcstn_s{_n}", f"release with {_n} stage(s)")(
        lambda n=_n: ModelConfig(num_stages=n)
    )


@register_model("mcstn_single")
def _single() -> ModelConfig:
    """Single correlation (cross-attention after the last stage only, no deep supervision)."""
    return ModelConfig(correlation="single", loss=LossConfig(deep_supervision_weight=0.0))


@register_model("mcstn_two_way")
def _two_way() -> ModelConfig:
    """Two-way fusion: an extra search → template cross-attention in every stage."""
    return ModelConfig(fusion="two_way")


@register_model("mcstn_no_dense")
def _no_dense() -> ModelConfig:
    """No dense connection in the stages nor the BEV convs."""
    return ModelConfig(dense="none")


@register_model("mcstn_dense_stages")
def _dense_stages() -> ModelConfig:
    """Dense connection in the stages only (plain BEV conv chain)."""
    return ModelConfig(dense="stages")


@register_model("mcstn_template_updated")
def _updated() -> ModelConfig:
    """Each stage reads the previous stage's template output instead of T0."""
    return ModelConfig(template_update="updated")


@register_model("mcstn_tiny")
def _tiny() -> ModelConfig:
    """Small widths for tests and debugging (not a paper model)."""
    return ModelConfig(point_channels=(16, 32), num_heads=4, head_channels=16)
