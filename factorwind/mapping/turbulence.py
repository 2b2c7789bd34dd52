"""The error that consecutive estimates share: a first-order Gauss–Markov process per flight.

A map is of the mean wind, but the vehicle feels the mean wind plus
turbulence, and eddies larger than a survey line pass it as a slowly
varying offset common to many consecutive estimates (the estimator's own
slow biases behave the same way).  Treating those estimates as independent
would make the map over-confident by the number of estimates per eddy.  So
each flight gets its own process ``e(t)`` (3-vector, NED m/s) on knots every
``step`` s, linearly interpolated in between:

    e(t_0) ~ N(0, σ²),   e(t_{k+1}) = φ e(t_k) + w_k,   w_k ~ N(0, σ² (1 − φ²)),   φ = e^{−step/τ}

per axis (σ, τ horizontal for N and E, vertical for D), and every estimate
reads ``wind(position) + e(t)``.  The map then explains with ``e`` what
changes along the track but not across neighbouring lines.

Defaults follow the MIL-F-8785C low-altitude (Dryden) turbulence model at
the data's median height h, and τ = L / V with V the median speed of the
vehicle through the air: σ_w = 0.1 W₂₀, σ_u = σ_w / (0.177 + 0.000823 h_ft)^0.4,
L_u = h / (0.177 + 0.000823 h_ft)^1.2, L_w = h.  W₂₀, the wind at 6.1 m, is
the mean horizontal wind of the lowest :data:`LOW_FRACTION` of the estimates
(by height) scaled to 6.1 m from their median height by a logarithmic
profile (roughness length :data:`ROUGHNESS`): the shortest extrapolation
the data allow.  Scaling the mean wind of all the data from the median
height instead assumes the log profile holds across the flown heights; on
the simulated survey, whose shear layer (2 → 5 m/s between 10 and 20 m) it
does not, that gave σ_u 0.52 m/s for the simulator's 0.37 and a map σ about
1.4× too large (``docs/mapping.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from factorwind.sim.wind import dryden_low_altitude

ROUGHNESS = 0.05
"""m: surface roughness length of the log wind profile (short grass, open field)."""
LOW_FRACTION = 0.1
"""The share of the estimates, lowest first, whose mean wind sets W₂₀."""
MIN_AIRSPEED = 0.5
"""m/s: the slowest speed at which turbulence is taken to pass the vehicle."""


@dataclass(frozen=True)
class Turbulence:
    """σ (m/s) and τ (s) of the shared error, horizontal (N, E) and vertical (D); ``step`` s."""

    sigma_horizontal: float
    sigma_vertical: float
    time_horizontal: float
    time_vertical: float

    @property
    def sigma(self) -> np.ndarray:
        """(3,) m/s, N E D."""
        return np.array([self.sigma_horizontal, self.sigma_horizontal, self.sigma_vertical])

    @property
    def time(self) -> np.ndarray:
        """(3,) s, N E D."""
        return np.array([self.time_horizontal, self.time_horizontal, self.time_vertical])

    @property
    def enabled(self) -> bool:
        return self.sigma_horizontal > 0 or self.sigma_vertical > 0

    @property
    def step(self) -> float:
        """Knot spacing, s: half the shortest correlation time, within 0.5–5 s."""
        return float(np.clip(0.5 * min(self.time_horizontal, self.time_vertical), 0.5, 5.0))


def dryden_defaults(position_ned: np.ndarray, wind_ned: np.ndarray, velocity_ned: np.ndarray) -> Turbulence:
    """Default :class:`Turbulence` of samples (N, 3): position m, wind and velocity m/s, NED."""
    heights = -position_ned[:, 2]
    height = max(float(np.median(heights)), 1.0)
    low = heights <= np.quantile(heights, LOW_FRACTION)
    low_height = max(float(np.median(heights[low])), 2 * ROUGHNESS)
    low_wind = float(np.hypot(*np.mean(wind_ned[low, :2], axis=0)))
    w20 = low_wind * math.log(6.1 / ROUGHNESS) / math.log(low_height / ROUGHNESS)
    sigma, length = dryden_low_altitude(height, w20)
    airspeed = max(float(np.median(np.linalg.norm(velocity_ned - wind_ned, axis=1))), MIN_AIRSPEED)
    return Turbulence(float(sigma[0]), float(sigma[2]), float(length[0] / airspeed), float(length[2] / airspeed))
