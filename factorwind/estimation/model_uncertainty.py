"""Uncalibrated means uncertain: the vehicle file's model errors as consider parameters of the wind.

Without a calibration file the drag model and the figure of merit are the
vehicle file's nominal figures, which no flight has checked.  Their errors are
one per flight (a drag scale that is 20 % off stays 20 % off), so they do not
average out over samples; each becomes a consider parameter whose covariance
is added to every wind sample's:

* the linear-drag scale s per body axis (σ ``calibration.model_drag_scale_sigma``),
  and the airframe's quadratic drag c = ½ρ C_D S per body axis, which a vehicle
  file usually leaves out (σ of C_D S ``calibration.model_drag_area_sigma`` m²):
  through the drag residual, Δw = −J_W⁻¹ J_θ Δθ at the estimate (J_θ = ∂r/∂[s, c],
  body FRD N per parameter; J_W = ∂r/∂W);
* the figure of merit's error common to all rotors (σ ``calibration.model_fm_sigma``),
  which replaces the per-rotor-average σ in the vertical's consider term
  (:func:`factorwind.estimation.consider.vertical`).

States the graph estimates (``calibration.states`` ``drag`` or ``power_gain``)
carry their own uncertainty and are not considered again.

A vehicle file may state its own σ (its ``[uncertainty]`` table, e.g. from a wind-tunnel
test): each replaces the setting it names while that setting is at its default, so a
``--set`` still wins (:func:`vehicle_settings`); the horizontal force bias's
(``force_bias_sigma``) replaces ``calibration.accel_bias_sigma`` in the force-bias consider.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from factors.drag_factor import drag_jacobians
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.consider import ConsiderSigmas, add_considers, over_gaps
from factorwind.estimation.drag_models import DRAG_MODELS
from factorwind.estimation.innovation_widening import widening
from factorwind.estimation.inputs import GraphInputs

if TYPE_CHECKING:
    from factorwind.vehicle import Vehicle

NOTE = "uncalibrated: σ includes model uncertainty"

# the vehicle file's [uncertainty] field → the calibration setting it replaces in an uncalibrated run
FILE_SETTINGS = {"drag_scale_sigma": "model_drag_scale_sigma", "drag_area_sigma": "model_drag_area_sigma",
                 "figure_of_merit_sigma": "model_fm_sigma", "force_bias_sigma": "accel_bias_sigma"}


@dataclass
class ModelSigmas:
    """The vehicle-file σ considered in an uncalibrated run (None: not considered): linear-drag scale (1),
    quadratic drag area C_D S (m²), common figure of merit (relative, 1)."""

    drag_scale: float | None = None
    drag_area: float | None = None
    figure_of_merit: float | None = None
    from_file: tuple[str, ...] = field(default=())  # [uncertainty] fields of the vehicle file that were used

    def describe(self) -> str:
        """One line: which model errors the σ includes."""
        parts = []
        if self.drag_scale is not None:
            parts.append(f"linear drag ±{100 * self.drag_scale:.0f} %")
        if self.drag_area is not None:
            parts.append(f"quadratic drag C_D S ±{self.drag_area:.3g} m²")
        if self.figure_of_merit is not None:
            parts.append(f"figure of merit ±{100 * self.figure_of_merit:.0f} % common to all rotors")
        if self.from_file:
            parts.append("σ stated by the vehicle file: " + ", ".join(self.from_file))
        return NOTE + (" (" + ", ".join(parts) + ", one error per flight)" if parts else "")


def vehicle_settings(cfg: EstimatorConfig, vehicle: Vehicle) -> tuple[EstimatorConfig, tuple[str, ...]]:
    """``cfg`` with each σ the vehicle file states in place of its setting's default (a setting changed from
    its default is the user's and wins), and the file fields used; for uncalibrated runs only."""
    c, default = cfg.calibration, type(cfg.calibration)()
    stated = vehicle.uncertainty
    changes: dict[str, Any] = {}
    for name, setting_name in FILE_SETTINGS.items():
        value = getattr(stated, name)
        if value is not None and getattr(c, setting_name) == getattr(default, setting_name):
            changes[setting_name] = float(value)
    if not changes:
        return cfg, ()
    used = tuple(n for n, s in FILE_SETTINGS.items() if s in changes)
    return replace(cfg, calibration=replace(c, **changes)), used


def drag_parameter_covariance(wind: np.ndarray, inputs: GraphInputs, vehicle: Vehicle, cov_theta: np.ndarray,
                              scale: np.ndarray | None = None, quad: np.ndarray | None = None) -> np.ndarray:
    """(K,3,3) (m/s)²: errors of the drag parameters θ = [linear-drag scale per body axis (1), quadratic
    coefficient per body axis (N s²/m²)] of covariance ``cov_theta`` (6×6), one for the whole flight, through
    each drag interval's residual at the estimate ``wind`` (K,3) NED m/s and the parameters ``scale`` (default
    1) and ``quad`` (default the vehicle file's)."""
    d, K = inputs.drag, len(wind)
    out = np.zeros((K, 3, 3))
    if d is None:
        return out
    scale = np.ones(3) if scale is None else np.asarray(scale, dtype=float)
    quad = vehicle.quadratic_drag_coefficient if quad is None else np.asarray(quad, dtype=float)
    force = d.force if d.force is not None else np.zeros((K, 3))
    ks = np.flatnonzero(d.ok & np.all(np.isfinite(wind), axis=1))
    J, Jp = drag_jacobians(wind[ks], scale, quad, d.A[ks], d.b[ks], force[ks], d.R_bn[ks], d.velocity[ks])
    try:  # one stacked solve: LAPACK's gesv per interval, as a per-interval np.linalg.solve runs it
        M = np.linalg.solve(J, Jp)
    except np.linalg.LinAlgError:  # a singular interval fails the whole stack: solve one by one, skip those
        return _one_by_one(out, ks, J, Jp, cov_theta)
    out[ks] = M @ cov_theta @ M.transpose(0, 2, 1)
    return out


def _one_by_one(out: np.ndarray, ks: np.ndarray, J: np.ndarray, Jp: np.ndarray, cov_theta: np.ndarray) -> np.ndarray:
    """``out`` with M Σ Mᵀ (M = J⁻¹ Jp) at the intervals ``ks`` whose J is regular (zero at the others)."""
    for i, k in enumerate(ks):
        try:
            M = np.linalg.solve(J[i], Jp[i])
        except np.linalg.LinAlgError:
            continue
        out[k] = M @ cov_theta @ M.T
    return out


def drag_prior_covariance(sigma_scale: float, sigma_coef: float) -> np.ndarray:
    """6×6 covariance of independent scale (σ ``sigma_scale``) and quadratic-coefficient (σ ``sigma_coef``
    N s²/m²) errors per body axis."""
    return np.diag([sigma_scale**2] * 3 + [sigma_coef**2] * 3)


def applies(cfg: EstimatorConfig, calibrated: bool) -> bool:
    """Whether the run considers the vehicle file's model errors: no calibration file, and some σ above zero."""
    c = cfg.calibration
    return not calibrated and (c.model_drag_scale_sigma > 0 or c.model_drag_area_sigma > 0 or c.model_fm_sigma > 0)


def model_covariance(wind: np.ndarray, inputs: GraphInputs, cfg: EstimatorConfig, vehicle: Vehicle
                     ) -> tuple[np.ndarray, ModelSigmas]:
    """The drag model's share (K,3,3) (m/s)² and the σ considered; the figure of merit's share is the
    vertical consider's, with ``ModelSigmas.figure_of_merit`` as its common σ."""
    c, sigmas = cfg.calibration, ModelSigmas()
    out = np.zeros((len(wind), 3, 3))
    drag_free = inputs.drag is not None and DRAG_MODELS[cfg.drag.model].force_model and "drag" not in c.states
    if drag_free and (c.model_drag_scale_sigma > 0 or c.model_drag_area_sigma > 0):
        sigma_coef = 0.5 * vehicle.air_density * c.model_drag_area_sigma
        out = drag_parameter_covariance(wind, inputs, vehicle, drag_prior_covariance(c.model_drag_scale_sigma,
                                                                                     sigma_coef))
        sigmas.drag_scale = c.model_drag_scale_sigma or None
        sigmas.drag_area = c.model_drag_area_sigma or None
    if "power" in cfg.sources and "power_gain" not in c.states and c.model_fm_sigma > 0:
        sigmas.figure_of_merit = c.model_fm_sigma
    return out, sigmas


def all_considers(wind: np.ndarray, cov: np.ndarray, inputs: GraphInputs, cfg: EstimatorConfig, vehicle: Vehicle, *,
                  calibrated: bool, force_bias_estimated: bool, causal: bool = True, held: np.ndarray | None = None
                  ) -> tuple[np.ndarray, ConsiderSigmas, ModelSigmas | None]:
    """The wind covariance with the vehicle file's model errors (uncalibrated runs only) and then every
    consider parameter of :mod:`.consider` added, carried over intervals without data (:func:`.over_gaps`:
    ``causal`` for online estimates, ``held`` the term of the interval before these); their σ, and the
    model σ (None: calibrated)."""
    solved, model, common_gain = cov, None, None
    if not calibrated:
        cfg, from_file = vehicle_settings(cfg, vehicle)
    if applies(cfg, calibrated):
        extra, model = model_covariance(wind, inputs, cfg, vehicle)
        cov, common_gain = cov + extra, model.figure_of_merit
        model.from_file = from_file
    cov, sigmas = add_considers(wind, cov, inputs, cfg, vehicle, force_bias_estimated=force_bias_estimated,
                                common_gain_sigma=common_gain)
    full = solved + over_gaps(cov - solved, causal=causal, held=held)
    if causal and cfg.wind.widen_window is not None and inputs.drag is not None:
        extra, widened = widening(inputs, vehicle, wind, full, cfg.wind.q_horizontal, cfg.wind.widen_window)
        full, sigmas.widened = full + extra, float(np.mean(widened))
    return full, sigmas, model
