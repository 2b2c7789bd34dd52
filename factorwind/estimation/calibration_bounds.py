"""Self-calibration never hides what it could not determine.

* An **undetermined** calibration state of a smoothed flight (σ at least half
  its prior σ, see :mod:`.calibration_report`) traded with the wind: its value is whatever the
  wind's prior and the walk left it at.  It keeps its prior uncertainty in the
  wind covariance as a consider parameter, one error for the whole flight: the
  smoother's marginal already holds its posterior σ, so what is added is the rest,
  prior σ² − posterior σ² (adding the whole prior on top would count the part
  the marginal holds twice and make the σ too wide);
  the force bias through the drag residual (Δw = −J_W⁻¹ ΔF), the drag scale and
  quadratic coefficient through ∂r/∂θ (Δw = −J_W⁻¹ J_θ Δθ, at the estimated θ).
  Online, each estimate's marginal already holds the states' uncertainty at
  its time, and the last epoch's verdict does not apply to earlier ones.
* A drag scale the data **did not separate from the wind** (both horizontal components undetermined:
  at one airspeed a k× larger scale fits a k× smaller wind, and the walk's cost pulls the scale up) is
  refused in the same way, with a note that says so.
* A drag-parameter estimate **outside physical bounds** (a scale or quadratic
  coefficient below zero by more than ``NEGATIVE_SIGMAS`` of its σ, or beyond ``BOUND_SIGMAS`` prior σ from the prior
  mean) is not believed: the run is made again with the drag parameters held
  at their prior (the vehicle file's); their prior σ, widened to reach the
  refused value, is considered, and ``summary.notes`` says which value was
  refused and why.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.estimation.calibration_report import CalibrationState
from factorwind.estimation.consider import force_covariance
from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.model_uncertainty import drag_parameter_covariance

if TYPE_CHECKING:
    from factorwind.vehicle import Vehicle

BOUND_SIGMAS = 3.0
"""A drag parameter further than this many prior σ from its prior mean is refused."""
NEGATIVE_SIGMAS = 2.0
"""A drag parameter more than this many of its own σ below zero is refused as negative."""
MIN_SCALE = 0.1
"""The least drag scale a consider is linearised at."""
AXES = ("x", "y", "z")


def inseparable_drag(states: dict[str, CalibrationState]) -> list[str]:
    """Why the estimated drag scale is the priors' rather than the data's (empty: the data determined it).

    The drag force goes as s D Σϖ (v − w): where the vehicle's velocity v hardly changes (a hover, turned
    by its yaw alone) a scale k× the truth with a wind 1/k× the truth fits the forces as well, and the
    estimate is wherever the scale's prior and the wind walk's cost settle (a smaller wind is a cheaper
    walk: the scale drifts up and the wind down).  Both horizontal components undetermined (σ above half
    the prior σ) say so."""
    c = states.get("drag_scale")
    if c is None or c.determined[0] or c.determined[1] or not (c.prior_sigma[0] > 0 and c.prior_sigma[1] > 0):
        return []
    return [f"drag_scale x {c.value[0]:.3g}±{c.sigma[0]:.2g}, y {c.value[1]:.3g}±{c.sigma[1]:.2g} not determined "
            f"(prior σ {c.prior_sigma[0]:.2g}): the flight did not separate the drag scale from the wind (at one "
            "airspeed a k× larger scale fits a k× smaller wind); fly at changing speeds to calibrate the drag"]


def refused_drag(states: dict[str, CalibrationState], vehicle: Vehicle) -> list[str]:
    """Why the estimated drag parameters cannot be believed (empty: they can): out of bounds, or the scale
    not separable from the wind (:func:`inseparable_drag`)."""
    out = inseparable_drag(states)
    means = {"drag_scale": np.ones(3), "drag_quadratic": vehicle.quadratic_drag_coefficient}
    for name, mean in means.items():
        c = states.get(name)
        if c is None:
            continue
        for i, (v, e, p) in enumerate(zip(c.value, c.sigma, c.prior_sigma, strict=True)):
            if v + NEGATIVE_SIGMAS * e < 0:  # within its own σ of zero it is noise, not a negative drag
                out.append(f"{name} {AXES[i]} {v:.3g}±{e:.2g} is negative")
            elif p > 0 and abs(v - mean[i]) > BOUND_SIGMAS * p:
                out.append(f"{name} {AXES[i]} {v:.3g} is {abs(v - mean[i]) / p:.1f} prior σ from {mean[i]:.3g} "
                           f"(bound {BOUND_SIGMAS:g})")
    return out


def hold_note(reasons: list[str]) -> str:
    """The summary note of a run whose drag parameters were held at the prior."""
    return ("self-calibration: drag parameters refused and held at the vehicle file's values, their uncertainty "
            "(prior σ, or as far as the refused value) included in the wind's: " + "; ".join(reasons))


def held_drag_covariance(wind: np.ndarray, inputs: GraphInputs, vehicle: Vehicle,
                         refused: dict[str, CalibrationState]) -> np.ndarray:
    """(K,3,3) (m/s)² for a run that held the drag parameters at the prior after refusing the estimates
    ``refused``: per component the prior σ, or the distance from the prior mean to the refused value when
    that is larger (the data pointed there; the value is not believed, but it is not excluded either)."""
    means = {"drag_scale": np.ones(3), "drag_quadratic": vehicle.quadratic_drag_coefficient}
    sig = np.concatenate([np.maximum(np.asarray(refused[n].prior_sigma), np.abs(np.asarray(refused[n].value) - m))
                          for n, m in means.items()])
    # the airspeed goes as 1/s: a scale δ below the file's moves the wind by δ/(1 − δ) of the airspeed, more
    # than the tangent's δ; that side is the one taken, so that a large refused δ is still covered
    sig[:3] = sig[:3] / (1.0 - np.minimum(sig[:3], 1.0 - MIN_SCALE))
    return drag_parameter_covariance(wind, inputs, vehicle, np.diag(sig**2))


def _missing_variance(state: CalibrationState) -> tuple[np.ndarray, np.ndarray]:
    """Per component: prior σ² − posterior σ² where undetermined (at least 0), else 0; and which components are
    undetermined (a component with no prior σ is pinned, not undetermined)."""
    prior, post = np.asarray(state.prior_sigma, dtype=float), np.asarray(state.sigma, dtype=float)
    undetermined = ~np.asarray(state.determined, dtype=bool) & (prior > 0)
    return np.where(undetermined, np.maximum(prior**2 - post**2, 0.0), 0.0), undetermined


def undetermined_covariance(wind: np.ndarray, inputs: GraphInputs, vehicle: Vehicle,
                            states: dict[str, CalibrationState]) -> tuple[np.ndarray, list[str]]:
    """(K,3,3) (m/s)²: what the marginal lacks of the prior σ of every undetermined force-bias and
    drag-parameter component (prior σ² − its posterior σ², per component), and their names (e.g.
    ``drag_scale x``)."""
    out, names = np.zeros((len(wind), 3, 3)), []
    bias = states.get("force_bias")
    if bias is not None:
        var, undetermined = _missing_variance(bias)
        names += [f"force_bias {AXES[i]}" for i in np.flatnonzero(undetermined)]
        if var.any():
            out += force_covariance(wind, inputs, vehicle, np.diag(var))
    scale, quad = states.get("drag_scale"), states.get("drag_quadratic")
    if scale is not None and quad is not None:
        parts = (scale, quad)
        both = [_missing_variance(c) for c in parts]
        var, undetermined = np.concatenate([b[0] for b in both]), np.concatenate([b[1] for b in both])
        names += [f"{n} {AXES[i % 3]}" for i, n in ((i, ("drag_scale", "drag_quadratic")[i // 3])
                                                     for i in np.flatnonzero(undetermined))]
        if var.any():
            # at the estimate, but within physical bounds: a negative coefficient (noise around zero) would
            # cancel the drag and make the wind look far less determined than it is
            out += drag_parameter_covariance(wind, inputs, vehicle, np.diag(var),
                                             np.maximum(scale.value, MIN_SCALE), np.maximum(quad.value, 0.0))
    return out, names
