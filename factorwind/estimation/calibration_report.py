"""The calibration states at the end of a run, with σ, prior σ and whether the data determined them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.graph import Chains
from factorwind.estimation.symbols import DRAG_PARAMETERS, FORCE_BIAS, POWER_GAIN

if TYPE_CHECKING:
    from factorwind.vehicle import Vehicle


@dataclass
class CalibrationState:
    """One calibration state: value, σ and prior σ per component, ``determined`` (σ < half the prior σ)."""

    value: list[float]
    sigma: list[float]
    prior_sigma: list[float]
    determined: list[bool]
    unit: str


def prior_sigmas(chains: Chains, cfg: EstimatorConfig, vehicle: Vehicle) -> dict[str, np.ndarray]:
    """Prior σ of each calibration chain's first variable, by report name."""
    c, out = cfg.calibration, {}
    if chains.force_bias:
        out["force_bias"] = np.array([1.0, 1.0, 0.0]) * vehicle.mass * c.accel_bias_sigma
    if chains.drag_parameters:
        out["drag_scale"] = np.full(3, c.drag_scale_sigma)
        out["drag_quadratic"] = np.full(3, c.drag_quadratic_sigma)
    if chains.power_gain:
        out["power_gain"] = np.full(vehicle.n_rotors, c.power_gain_sigma)
    return out


def calibration_states(chains: Chains, cfg: EstimatorConfig, vehicle: Vehicle, values_at: Callable, cov_at: Callable,
                       j: int) -> dict[str, CalibrationState]:
    """The calibration states of epoch j from ``values_at(key)`` and ``cov_at(key)``.

    The power gains' σ includes ``calibration.power_gain_floor`` in quadrature.  A parameter the
    data do not determine keeps (about) its prior σ: e.g. the drag scale in a hover flight, where it
    trades with the wind speed.
    """
    entries = {}
    if chains.force_bias:
        entries["force_bias"] = (values_at(FORCE_BIAS.key(j)), cov_at(FORCE_BIAS.key(j)), "N, body FRD")
    if chains.drag_parameters:
        value, cov = values_at(DRAG_PARAMETERS.key(j)), cov_at(DRAG_PARAMETERS.key(j))
        entries["drag_scale"] = (value[:3], cov[:3, :3], "1 per body axis: true / file linear drag")
        entries["drag_quadratic"] = (value[3:], cov[3:, 3:], "N s^2/m^2 per body axis (1/2 rho C_D S)")
    if chains.power_gain:
        entries["power_gain"] = (values_at(POWER_GAIN.key(j)), cov_at(POWER_GAIN.key(j)),
                                 "1 per rotor: measured / modelled power (FM_file / FM_true)")
    priors, out = prior_sigmas(chains, cfg, vehicle), {}
    for name, (value, cov, unit) in entries.items():
        sigma = np.sqrt(np.diag(cov))
        if name == "power_gain":  # the power model's systematic error, which no sample count averages away
            sigma = np.hypot(sigma, cfg.calibration.power_gain_floor)
        prior = priors[name]
        determined = [bool(p > 0 and s < 0.5 * p) for s, p in zip(sigma, prior, strict=True)]
        out[name] = CalibrationState(np.asarray(value).tolist(), sigma.tolist(), prior.tolist(), determined, unit)
    return out
