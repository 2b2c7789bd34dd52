"""The per-interval inputs of the wind graph: what :func:`~factorwind.estimation.measurements.build_inputs` makes.

Interval k (wind state k) holds a :class:`~factors.power_factor.PowerBlock`
of rotor-power measurements (or None) and row k of the :class:`DragInputs`.
The inputs are not changed once built: several graphs may share them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class DragInputs:
    """Linear drag residuals per interval: A (K,3,3), b (K,3), sigma (K,3) N; ``ok`` (K,) where present.

    Also the interval-midpoint pose and mean body-frame specific drag
    (for the nonlinear PX4 model): R_bn (K,3,3), velocity (K,3) NED m/s,
    accel_xy (K,2) m/s², accel_sigma (K,2) m/s².
    """

    A: np.ndarray
    b: np.ndarray
    sigma: np.ndarray
    ok: np.ndarray
    R_bn: np.ndarray
    velocity: np.ndarray
    accel_xy: np.ndarray
    accel_sigma: np.ndarray
    force: np.ndarray | None = None  # (K,3) N, the interval's mean observed external force M a − f
    rbf_airspeed: np.ndarray | None = None
    rbf_sigma: np.ndarray | None = None


@dataclass
class InputCounts:
    """What the inputs hold: power samples used / invalid, drag samples and intervals, the thrust's source."""

    power_samples: int | None = None
    power_invalid: int | None = None
    drag_samples: int | None = None
    drag_intervals: int | None = None
    thrust_source: str | None = None


@dataclass
class GraphInputs:
    """Everything the estimators need, per wind-state interval k = 0..K-1 (times in s)."""

    t_start: np.ndarray
    dt: float
    power: list = field(default_factory=list)  # PowerBlock | None per interval
    drag: DragInputs | None = None
    counts: InputCounts = field(default_factory=InputCounts)
    esc_t: np.ndarray | None = None
    p_meas: np.ndarray | None = None  # (N, n) measured aerodynamic power, W, for plots
    power_delay: float = 0.0  # s, the causal ESC low-pass's group delay the power samples were binned back by
    # a block of a longer flight's grid: (s, the time of global state 0; the block's first global state;
    # whether the block ends the flight); samples are then binned as the whole flight's grid bins them
    origin: tuple[float, int, bool] | None = None

    @property
    def n_states(self) -> int:
        return len(self.t_start)

    @property
    def t_mid(self) -> np.ndarray:
        return self.t_start + 0.5 * self.dt

    @property
    def t_end(self) -> np.ndarray:
        return self.t_start + self.dt

    def interval_of(self, t: np.ndarray) -> np.ndarray:
        """Index of the interval each time in ``t`` (s) falls in, clipped to 0..n_states−1 (as in the whole
        flight's grid when the inputs are a block of it)."""
        if self.origin is None:
            return state_index(t, self.t_start[0], self.dt, self.n_states)
        t0, k0, _ = self.origin
        return np.clip(np.floor((t - t0) / self.dt).astype(int) - k0, 0, self.n_states - 1)

    def inside(self, t: np.ndarray) -> np.ndarray:
        """Whether each time in ``t`` (s) falls in one of the intervals (boundaries as the whole flight's)."""
        if self.origin is None:
            return (t >= self.t_start[0]) & (t < self.t_end[-1])
        t0, k0, last = self.origin
        raw = np.floor((t - t0) / self.dt) - k0
        return ((t >= self.t_start[0]) if k0 == 0 else (raw >= 0)) & ((t < self.t_end[-1]) if last
                                                                      else (raw < self.n_states))

    @property
    def has_power(self) -> bool:
        return any(b is not None for b in self.power)


def state_index(t: np.ndarray, t0: float, dt: float, n_states: int) -> np.ndarray:
    """Index of the interval each time in ``t`` (s) falls in, clipped to 0..n_states−1."""
    k = np.floor((t - t0) / dt).astype(int)
    return np.clip(k, 0, n_states - 1)
