"""The white noise of the logged signals, per sample: what the estimator's noise models start from."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from factorwind.estimation.settings import Check, setting, validate

_NONNEG = Check("nonnegative")


@dataclass(frozen=True)
class SensorNoise:
    """White-noise standard deviations per sample of the logged signals.

    Defaults are typical of a MEMS IMU at 500 Hz, an ESC with telemetry at
    ~80 Hz and motion capture; a flight log made by ``factorwind simulate``
    carries its own figures in its metadata and those are used instead.
    """

    accel: float = setting(0.08, unit="m/s^2", meaning="accelerometer noise per IMU sample", check=_NONNEG)
    current: float = setting(0.1, unit="A", meaning="motor-current noise per ESC sample and rotor", check=_NONNEG)
    rotor_speed: float = setting(2.0, unit="rad/s", meaning="rotor-speed noise per ESC sample and rotor",
                                 check=_NONNEG)
    velocity: float = setting(0.02, unit="m/s", meaning="velocity noise per pose sample", check=_NONNEG)

    def __post_init__(self) -> None:
        validate(self, "noise.")

    @classmethod
    def from_metadata(cls, meta: Any) -> SensorNoise:
        """Take the figures a simulated flight records (metadata ``sensor_noise``: a dict or JSON text)."""
        if isinstance(meta, str):
            try:
                meta = json.loads(meta)
            except ValueError:
                return cls()
        if not isinstance(meta, dict):
            return cls()
        meta = dict(meta)
        # the simulator records the accelerometer as a density: per-sample σ = density √rate
        rate = (meta.get("rates_hz") or {}).get("imu") if isinstance(meta.get("rates_hz"), dict) else None
        if isinstance(meta.get("accel_noise_density"), int | float) and rate:
            meta.setdefault("accel_sigma", meta["accel_noise_density"] * math.sqrt(rate))
        aliases = {
            "accel": ("accel", "accel_sigma", "imu_accel"),
            "current": ("current", "current_sigma", "esc_current"),
            "rotor_speed": ("rotor_speed", "rotor_speed_sigma", "esc_speed", "speed"),
            "velocity": ("velocity", "velocity_sigma", "pose_velocity"),
        }
        values = {}
        for name, names in aliases.items():
            for alias in names:
                if isinstance(meta.get(alias), int | float):
                    values[name] = float(meta[alias])
                    break
        return cls(**values)
