"""From a flight log to the per-interval inputs of the wind graph (vectorised).

The flight is cut into wind-state intervals of 1/state_rate seconds.  For
interval k this prepares

* a :class:`~factors.power_factor.PowerBlock` with every valid rotor-power
  measurement of the ESC samples inside it (eq. 14 against eqs. 5–9;
  :mod:`.power_inputs`), and
* a linear drag residual (A_k, b_k, σ_k): the mean over its IMU samples of
  the observer input M a − f (the finite-window form of the observer of
  eq. 4, whose noise is then independent between intervals and known),
  against the mean of the drag model D_l Σϖ Rᵀ(ṙ − W) (:mod:`.drag_inputs`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.errors import EstimationError
from factorwind.estimation.drag_inputs import build_drag
from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.power_inputs import build_power, power_filter_delay
from factorwind.signals.interpolation import pose_track

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.estimation.config import EstimatorConfig
    from factorwind.flightlog.flight import Flight
    from factorwind.vehicle import Vehicle

__all__ = ["build_inputs", "power_filter_delay"]


def _check_topics(flight: Flight, vehicle: Vehicle, want_power: bool, want_drag: bool) -> None:
    if flight.pose is None or len(flight.pose.t) < 2:
        raise EstimationError(f"{flight.path}: topic /pose: needs at least two samples (pose and velocity)")
    if want_power and (flight.esc is None or len(flight.esc.t) < 2):
        raise EstimationError(
            f"{flight.path}: topic /esc is missing: power-based estimation needs rotor speed and current "
            "(use --sources drag)"
        )
    if want_drag and flight.imu is None and getattr(flight, "external_wrench", None) is None:
        raise EstimationError(f"{flight.path}: topic /imu is missing: drag-based estimation needs the accelerometer")
    if want_drag and flight.esc is None and getattr(flight, "collective_thrust", None) is None:
        raise EstimationError(
            f"{flight.path}: topics /esc and /collective_thrust are missing: the drag model needs the thrust "
            "and Σϖ from one of them"
        )
    if flight.esc is not None and flight.esc.rotor_speed.shape[1] != vehicle.n_rotors:
        raise EstimationError(
            f"{flight.path}: topic /esc: {flight.esc.rotor_speed.shape[1]} rotors per message, "
            f"but vehicle {vehicle.source} has {vehicle.n_rotors}"
        )


def build_inputs(flight: Flight, vehicle: Vehicle, config: EstimatorConfig, *, causal: bool,
                 calibration: Calibration | None = None,
                 grid: tuple[float, int] | None = None,
                 block: tuple[float, int, int, bool] | None = None,
                 drag_from: GraphInputs | None = None) -> GraphInputs:
    """Prepare the graph inputs for ``flight`` (a :class:`factorwind.flightlog.Flight`).

    ``grid`` (first interval's start, s; number of intervals) overrides the
    intervals the flight's spans imply: a streaming estimator builds one
    interval at a time from a window of recent samples.  ``block`` (time of
    the whole flight's state 0, s; first state; number of states; whether it
    ends the flight) makes the inputs a block of the whole flight's grid,
    equal to its intervals there (a flight read in windows).  ``drag_from``:
    inputs of the same flight and grid built with the same vehicle,
    calibration, noise and drag settings, whose drag inputs (which neither
    the ESC low-pass nor ``causal`` changes) are taken as they are.

    ``vehicle`` carries the coefficients to use (a calibration already applied
    to it); ``calibration`` adds what a vehicle file cannot hold: the force
    bias (subtracted from the observed force), the coaxial power form
    P_a = P_0 + β P_m and the RBF inverse drag model.
    """
    want_power = "power" in config.sources
    want_drag = "drag" in config.sources
    _check_topics(flight, vehicle, want_power, want_drag)
    assert flight.pose is not None
    spans = [flight.pose.t[[0, -1]]]
    if flight.esc is not None:
        spans.append(flight.esc.t[[0, -1]])
    elif flight.collective_thrust is not None:
        spans.append(flight.collective_thrust.t[[0, -1]])
    t0 = max(s[0] for s in spans)
    t1 = min(s[-1] for s in spans)
    dt = 1.0 / config.state_rate
    n_states = int(np.floor((t1 - t0) / dt))
    if grid is not None:
        t0, n_states = float(grid[0]), int(grid[1])
    k0 = 0
    if block is not None:
        t0, k0, n_states = float(block[0]), int(block[1]), int(block[2])
    if n_states < 1:
        raise EstimationError(f"{flight.path}: the flight is shorter than one wind-state interval ({dt:g} s)")
    inputs = GraphInputs(t_start=t0 + dt * np.arange(k0, k0 + n_states), dt=dt,
                         origin=None if block is None else (t0, k0, bool(block[3])))
    inputs.power = [None] * n_states
    track = pose_track(flight.pose)  # the three pose interpolations below share the pose's relative rotations
    if want_power:
        build_power(inputs, flight, vehicle, config, causal, calibration, track=track)
    if want_drag and drag_from is not None and drag_from.drag is not None:
        if not np.array_equal(drag_from.t_start, inputs.t_start):
            raise EstimationError(f"{flight.path}: drag_from: inputs of another grid")
        inputs.drag = drag_from.drag
        c, d = inputs.counts, drag_from.counts
        c.drag_samples, c.drag_intervals, c.thrust_source = d.drag_samples, d.drag_intervals, d.thrust_source
    elif want_drag:
        build_drag(inputs, flight, vehicle, config, calibration, track=track)
    return inputs
