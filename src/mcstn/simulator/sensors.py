"""Named LiDAR models and a randomised sensor, so that a simulated world is not tied to one
sensor at one height (real data comes from HDL-64E, HDL-32E, VLP-32C, Pandar64 and Ouster
sensors mounted 1.6-2.1 m above the ground).

Elevation tables are approximations of the makers' published beam layouts (degrees, top to
bottom); ranges, azimuth resolutions and noise levels are typical values, not calibrations.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mcstn.simulator.sensor import LidarSensor


def _degrees(values) -> tuple[float, ...]:
    return tuple(round(float(v), 3) for v in values)


def _pandar64() -> tuple[float, ...]:
    """Pandar64: +15 to -25 deg, 0.167 deg apart between about +2 and -6 deg."""
    top = [15.0, 11.0, 8.0, 5.0, 3.0, 2.0]
    fine = list(1.833 - 0.167 * np.arange(48))
    low = list(np.linspace(-7.0, -25.0, 10))
    return _degrees(top + fine + low)


def _vlp32c() -> tuple[float, ...]:
    """VLP-32C: +15 to -25 deg, densest (0.33 deg) around the horizon."""
    top = [15.0, 10.33, 7.0, 4.67, 3.33, 2.33]
    fine = list(1.67 - 0.333 * np.arange(18))
    low = list(np.linspace(-5.0, -25.0, 8))
    return _degrees(top + fine + low)


# name -> LidarSensor keyword arguments (height: typical mounting height above the ground, m)
SENSOR_PRESETS: dict[str, dict] = {
    "hdl64": dict(n_beams=64, n_azimuth=2000, elevation_top=2.0, elevation_bottom=-24.9),
    "pandar64": dict(n_beams=64, n_azimuth=1800, elevation_table=_pandar64(), height=1.9),
    "hdl32": dict(
        n_beams=32,
        n_azimuth=2170,
        elevation_table=_degrees(np.linspace(10.67, -30.67, 32)),
        height=1.8,
        max_range=100.0,
    ),
    "vlp32c": dict(
        n_beams=32, n_azimuth=1800, elevation_table=_vlp32c(), height=1.8, max_range=100.0
    ),
    "os1-64": dict(
        n_beams=64,
        n_azimuth=2048,
        elevation_table=_degrees(np.linspace(16.6, -16.6, 64)),
        height=1.9,
    ),
}


def sensor_preset(name: str, **overrides) -> LidarSensor:
    """The :class:`LidarSensor` of a named model (``SENSOR_PRESETS``), with overrides."""
    try:
        kwargs = dict(SENSOR_PRESETS[name])
    except KeyError:
        known = ", ".join(SENSOR_PRESETS)
        raise ValueError(f"unknown sensor {name!r}: use one of {known} or 'random'") from None
    kwargs.update(overrides)
    return LidarSensor(**kwargs)


@dataclass(frozen=True)
class RandomSensor:
    """Draws the sensor of each scene: a preset model, mounted 1.6-2.1 m high, with range
    noise 1-3 cm and a base dropout of 0-10 %. Azimuth resolutions are scaled by
    ``columns / 2000`` (fewer columns keep generation fast); ``max_range`` (m) replaces every
    model's range where given (the draws stay the same)."""

    columns: int = 2000
    max_range: float | None = None

    def draw(self, rng: np.random.Generator) -> LidarSensor:
        name = str(rng.choice(list(SENSOR_PRESETS), p=[0.3, 0.25, 0.15, 0.15, 0.15]))
        sensor = sensor_preset(name)
        return replace(
            sensor,
            n_azimuth=max(16, int(round(sensor.n_azimuth * self.columns / 2000))),
            height=float(rng.uniform(1.6, 2.1)),
            range_noise=float(rng.uniform(0.01, 0.03)),
            dropout=float(rng.uniform(0.0, 0.1)),
            max_range=sensor.max_range if self.max_range is None else float(self.max_range),
        )


def random_sensor(rng: np.random.Generator) -> LidarSensor:
    """One draw of :class:`RandomSensor` at full resolution."""
    return RandomSensor().draw(rng)
