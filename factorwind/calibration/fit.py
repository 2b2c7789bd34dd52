"""Fit the drag, thrust and power models from flights with known wind (or still air).

All fits are linear least squares on 0.1 s interval means (drag, thrust) or on
ESC samples (power), done with column scaling and an SVD, so that a parameter
the data cannot determine is found and named, with the value the calibration
file then holds (0, or the vehicle file's), instead of producing a
singular-matrix error; an unphysical fit (drag along the airspeed, a negative
ballistic coefficient, a figure of merit outside (0, 1]) is treated the same way:

* thrust: the C_T scale s from hover in near-still air (thrust carries the
  weight); a vertical force bias cannot be told from s, so β_z stays 0;
* force, per body axis:  M a − s f_thrust = D_l (Σϖ v_r,B) − ½ρ C_D S v|v| + β
  (β: horizontal force bias, separable from drag only when the vehicle turns);
* power, per rotor:  P_mom(v_r) = FM (τ_m − I_r ϖ̇) ϖ,  and the coaxial form
  P_mom = P_0 + β P_m (the paper's Fig. 10).
* PX4:  a_xy = −½ρ v|v| / BCOEF − MCOEF v,  and the RBF inverse model
  v_r,B = RBF(f_e / Σϖ) (eqs. 17–20).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from factors import momentum, motor
from factors.drag import RBFDragModel
from factors.drag_factor import quadratic_drag
from factors.kinematics import rotor_air_velocity, split_axial
from factorwind.calibration.model import Calibration
from factorwind.errors import CalibrationError
from factorwind.plausibility import figure_of_merit_problem
from factorwind.signals.interpolation import pose_at
from factorwind.signals.rotor_acceleration import lowpass, rotor_acceleration
from factorwind.signals.wrench import thrust_and_speed_sum

BIN = 0.1  # s, the interval of the force fits (finer than the estimator's 0.2 s wind-state interval)
COND_LIMIT = 1e6
MIN_BINS = 50


@dataclass
class Fit:
    """One least-squares fit: parameter names and values, R², residual σ, condition number.

    ``undetermined`` lists (parameter, why, what the calibration file then holds); ``flags`` lists
    warnings about a fit that ran but explains little (a low R²); ``r2_note`` / ``cond_note`` say
    why R² or the condition number is not a number."""

    name: str
    params: dict
    r2: float
    sigma: float
    cond: float
    samples: int
    undetermined: list = field(default_factory=list)  # (parameter, reason[, the file holds])
    flags: list = field(default_factory=list)
    r2_note: str = ""
    cond_note: str = ""

    def mark(self, param: str, why: str, held: str) -> None:
        """Record ``param`` as not determined because ``why``; ``held``: what the file holds instead."""
        self.params.pop(param, None)
        self.undetermined.append((param, why, held))


POOR_R2 = 0.5
"""A force fit explaining less than half the variance of its axis is flagged (the data or the wind truth
hardly constrain it)."""


@dataclass
class FitReport:
    fits: list = field(default_factory=list)

    def format(self) -> str:
        lines = []
        for f in self.fits:
            r2 = f"R² {f.r2:.4f}" if np.isfinite(f.r2) else f"R² n/a ({f.r2_note or 'not computed'})"
            cond = f"condition {f.cond:.3g}" if np.isfinite(f.cond) else f"condition n/a ({f.cond_note or 'none'})"
            sigma = f"residual σ {f.sigma:.4g}" if np.isfinite(f.sigma) else "residual σ n/a"
            lines.append(f"{f.name}: {r2}, {sigma}, {cond}, {f.samples} samples")
            for k, v in f.params.items():
                lines.append(f"    {k} = {v:.6g}")
            for entry in f.undetermined:
                p, why = entry[0], entry[1]
                held = entry[2] if len(entry) > 2 else "0"
                lines.append(f"    not determined: {p} ({why}); the file holds {held}")
            for flag in f.flags:
                lines.append(f"    poor fit: {flag}")
        return "\n".join(lines)

    @property
    def undetermined(self):
        return [(f.name, u[0], u[1]) for f in self.fits for u in f.undetermined]

    @property
    def flags(self):
        return [(f.name, flag) for f in self.fits for flag in f.flags]


def _lstsq(name, X, y, names, droppable, reasons):
    """Least squares with scaled columns; drops undetermined columns (in ``droppable`` order)."""
    keep = list(range(X.shape[1]))
    undetermined = []
    while True:
        A = X[:, keep]
        scale = np.sqrt(np.mean(A**2, axis=0))
        scale[scale == 0] = 1.0
        As = A / scale
        _, s, vt = np.linalg.svd(As, full_matrices=False)
        cond = s[0] / max(s[-1], 1e-300)
        if cond < COND_LIMIT or len(keep) == 1:
            break
        weak = np.abs(vt[-1])
        candidates = [c for c in droppable if c in [names[i] for i in keep]]
        if not candidates:
            break
        # drop the droppable column most involved in the weakest direction
        idx = {names[i]: j for j, i in enumerate(keep)}
        drop = max(candidates, key=lambda c: weak[idx[c]])
        partners = [names[keep[j]] for j in np.argsort(weak)[::-1] if names[keep[j]] != drop][:2]
        undetermined.append((drop, reasons.get(drop, f"collinear with {', '.join(partners)}")))
        keep.remove(names.index(drop))
    coef, *_ = np.linalg.lstsq(As, y, rcond=None)
    coef = coef / scale
    res = y - A @ coef
    ss_tot = np.sum((y - y.mean()) ** 2)
    r2 = 1.0 - np.sum(res**2) / ss_tot if ss_tot > 0 else float("nan")
    params = dict.fromkeys(names, 0.0)
    for j, i in enumerate(keep):
        params[names[i]] = float(coef[j])
    fit = Fit(name, {names[i]: params[names[i]] for i in keep}, float(r2), float(np.std(res)), float(cond),
              len(y), [(p, why, "0") for p, why in undetermined],
              r2_note="" if ss_tot > 0 else "the fitted quantity does not vary")
    return fit, params, res


def _bin_means(t, arrays, t0, n_bins):
    k = np.floor((t - t0) / BIN).astype(int)
    ok = (k >= 0) & (k < n_bins)
    counts = np.bincount(k[ok], minlength=n_bins).astype(float)
    out = []
    for a in arrays:
        m = np.zeros((n_bins,) + a.shape[1:])
        np.add.at(m, k[ok], a[ok])
        out.append(m / np.maximum(counts, 1).reshape((-1,) + (1,) * (a.ndim - 1)))
    return counts, out


def _flight_arrays(flight, vehicle, still_air, want_power=True):
    """Interval means for the force fits and ESC-rate arrays for the power fits of one flight.

    The force is the estimator's: ``/external_wrench`` where the flight has it, else mass × ``/imu``
    − thrust (hand a flight without /external_wrench to fit the latter; factorwind.sources)."""
    name = str(flight.path)
    wrench = getattr(flight, "external_wrench", None)
    force_topic = ("/external_wrench", wrench) if wrench is not None else ("/imu", flight.imu)
    for topic, series in (force_topic, ("/pose", flight.pose)):
        if series is None or len(series.t) < 10:
            raise CalibrationError(f"{name}: topic {topic} is missing or nearly empty: calibration needs "
                                   "the force (IMU or external wrench) and pose data")
    esc = flight.esc
    if esc is None and getattr(flight, "collective_thrust", None) is None:
        raise CalibrationError(f"{name}: neither /esc nor /collective_thrust: calibration needs the thrust")
    if esc is not None and esc.rotor_speed.shape[1] != vehicle.n_rotors:
        raise CalibrationError(f"{name}: /esc has {esc.rotor_speed.shape[1]} rotors, vehicle "
                               f"{vehicle.name} has {vehicle.n_rotors}")
    if not still_air and flight.wind_truth is None:
        raise CalibrationError(f"{name}: no /wind/truth topic: calibration needs the true wind, or "
                               "--still-air if the flight was in still air")

    def wind_at(t):
        if still_air:
            return np.zeros((len(t), 3))
        wt = flight.wind_truth
        return np.stack([np.interp(t, wt.t, wt.wind[:, j]) for j in range(3)], axis=1)

    thrust_t = esc.t if esc is not None else flight.collective_thrust.t
    force_t = wrench.t if wrench is not None else flight.imu.t
    t0 = max(force_t[0], thrust_t[0], flight.pose.t[0])
    t1 = min(force_t[-1], thrust_t[-1], flight.pose.t[-1])
    n_bins = int((t1 - t0) / BIN)
    # force: per force sample, then interval means
    f_thrust, osum_all, _ = thrust_and_speed_sum(vehicle, flight, force_t)
    if wrench is not None:  # already the external force: no thrust to subtract (nor to scale)
        ma_all, f_thrust = np.asarray(wrench.force, dtype=float), np.zeros_like(f_thrust)
    else:
        ma_all = vehicle.mass * flight.imu.accel
    pose = pose_at(flight.pose, force_t)
    v_body = np.einsum("nji,nj->ni", pose.R_bn, pose.velocity - wind_at(force_t))
    X = osum_all[:, None] * v_body
    Q = quadratic_drag(v_body, 0.5 * vehicle.air_density * np.ones(3))  # per unit C_D S
    ok = pose.valid & np.all(np.isfinite(ma_all), axis=1)
    counts, (ma, ft, Xm, Qm, vb, osum) = _bin_means(
        force_t[ok], [ma_all[ok], f_thrust[ok], X[ok], Q[ok], v_body[ok], osum_all[ok]], t0, n_bins)
    good = counts > 0
    force = dict(ma=ma[good], f=ft[good], X=Xm[good], Q=Qm[good], v=vb[good], osum=osum[good],
                 wrench=np.full(int(good.sum()), wrench is not None))
    if not want_power:
        return force, None
    if esc is None:
        return force, None
    # power: ESC samples (zero-phase filtered, as the offline estimator sees them)
    w = lowpass(esc.t, esc.rotor_speed, causal=False, cutoff_hz=8.0)
    cur = lowpass(esc.t, esc.current, causal=False, cutoff_hz=8.0)
    w_dot = rotor_acceleration(esc.t, esc.rotor_speed, causal=False)
    pe = pose_at(flight.pose, esc.t)
    v_rot = rotor_air_velocity(pe.R_bn, pe.velocity, wind_at(esc.t), pe.omega_body, vehicle.rotor_positions,
                               vehicle.body_to_rotor)
    v_xy, _, v_c = split_axial(v_rot)
    shaft = (motor.motor_torque(cur, vehicle.k_q0, vehicle.k_q1) - vehicle.rotor_inertia * w_dot) * w
    power = dict(w=w, shaft=shaft, v_xy=v_xy, v_c=v_c, valid=pe.valid[:, None] & (w > 50.0))
    return force, power


def _concat(dicts):
    return {k: np.concatenate([d[k] for d in dicts]) for k in dicts[0]}


def per_flight_errors(residual: np.ndarray, bins_per_flight: list[int], vehicle, fitted_bias: np.ndarray
                      ) -> tuple[float | None, float | None]:
    """What one flight's force model is off by, from the drag fit's residuals (N, 3) N body FRD: the spread
    of the per-flight horizontal force bias / mass (m/s²) and the vertical force error / weight; None
    with fewer than two flights (a per-flight error needs more than one flight to be seen).

    A flight's bias is its mean horizontal residual (the drag coefficients held at the fit's); where the
    common bias was fitted (``fitted_bias`` per horizontal axis) the flights' deviations from it have one
    degree of freedom fewer, and a new flight also carries the common bias's own error (× (1 + 1/n)).
    The vertical error is the RMS vertical residual (the fit has no vertical bias, so the flights'
    offsets are in it with the model's errors), the thrust-alone vertical error of ``estimate``."""
    n = len(bins_per_flight)
    if n < 2:
        return None, None
    owner = np.repeat(np.arange(n), bins_per_flight)
    counts = np.bincount(owner, minlength=n)
    means = np.stack([np.bincount(owner, weights=residual[:, a], minlength=n) / counts for a in range(2)], 1)
    fitted = np.asarray(fitted_bias, dtype=bool)
    var = np.sum(means**2, axis=0) / (n - fitted) * np.where(fitted, 1.0 + 1.0 / n, 1.0)
    return float(np.sqrt(np.mean(var))) / vehicle.mass, float(np.sqrt(np.mean(residual[:, 2] ** 2))) / vehicle.weight


def calibrate(flights, vehicle=None, *, still_air=False, rbf_centres=64, affine_power=None, fit_thrust=False,
              sources=("power", "drag")):
    """Fit a :class:`Calibration` to flights; returns (calibration, FitReport).

    ``vehicle`` defaults to the first flight's attachment.  ``still_air``:
    the wind is zero (airspeed = −ground velocity).  ``affine_power``: also
    fit P_a = P_0 + β P_m per rotor (default: when the vehicle has coaxial pairs).
    ``fit_thrust``: apply the C_T scale found from hover.  Off by default: in
    hover the thrust coefficient and a vertical accelerometer bias look alike,
    so the scale carries the training flight's bias into every other flight
    (0.7 % of the thrust, enough to spoil the vertical drag); it is reported
    either way.  ``sources`` without ``"power"``: drag only (the motor model and figure of merit are
    neither needed nor fitted).  Unphysical fits (a drag coefficient pushing along the airspeed, a
    negative ballistic coefficient, a figure of merit outside (0, 1]) are reported as not determined
    and the file holds the vehicle's value instead; the report says which.
    """
    if not flights:
        raise CalibrationError("calibration needs at least one flight")
    vehicle = vehicle or flights[0].vehicle
    if vehicle is None:
        raise CalibrationError(f"{flights[0].path}: no vehicle.toml attachment; pass --vehicle FILE")
    want_power = "power" in sources
    per = [_flight_arrays(f, vehicle, still_air, want_power) for f in flights]
    force = _concat([p[0] for p in per])
    n_bins = len(force["ma"])
    if n_bins < MIN_BINS:
        raise CalibrationError(f"calibration needs at least {MIN_BINS * BIN:g} s of force, pose and thrust data, "
                               f"got {n_bins * BIN:.1f} s")
    report = FitReport()
    cal = Calibration(vehicle=vehicle.name, n_rotors=vehicle.n_rotors)
    yaw_note = "the vehicle did not turn enough to tell a body-fixed bias from drag"
    D = np.zeros((3, 3))
    area = np.zeros(3)
    bias = np.zeros(3)
    axis_names = "xyz"
    # thrust coefficient from hover: with little airspeed along z, the thrust carries the weight
    calm = (np.abs(force["v"][:, 2]) < 0.3) & (np.linalg.norm(force["v"][:, :2], axis=1) < 1.0) & ~force["wrench"]
    ratio_note = "a ratio of force to thrust, not a regression"
    if calm.sum() >= MIN_BINS:
        s_hover = float(np.sum(force["ma"][calm, 2] * force["f"][calm, 2]) / np.sum(force["f"][calm, 2] ** 2))
        res = force["ma"][calm, 2] - s_hover * force["f"][calm, 2]
        fit = Fit("thrust scale from hover [N]", {"c_t_scale": s_hover}, float("nan"), float(np.std(res)), 1.0,
                  int(calm.sum()), r2_note=ratio_note)
        fit.undetermined.append(("bias_z", "a vertical force bias cannot be told from the thrust coefficient",
                                 "force_bias z = 0"))
        if not fit_thrust:
            fit.undetermined.append(("c_t_scale", f"found {s_hover:.4f} but not applied (use --fit-thrust)",
                                     "c_t_scale = 1.0"))
        elif not 0.2 < s_hover < 5.0:
            fit.undetermined.append(("c_t_scale", f"found {s_hover:.4g}, outside (0.2, 5): the thrust does not "
                                     "carry the weight (check the mass, c_t and the rotor speed's unit)",
                                     "c_t_scale = 1.0"))
        else:
            cal.c_t_scale = s_hover
    else:
        why = ("the force came from /external_wrench, which holds no thrust to scale" if force["wrench"].all()
               else f"fewer than {MIN_BINS * BIN:g} s of hover in near-still air")
        fit = Fit("thrust scale from hover [N]", {}, float("nan"), float("nan"), float("nan"), int(calm.sum()),
                  [("c_t_scale", why, "c_t_scale = 1.0")], r2_note="no fit", cond_note="no fit")
    report.fits.append(fit)
    nominal_d = np.asarray(vehicle.drag.linear, dtype=float)
    for i in range(3):
        a = axis_names[i]
        names = [f"D_{a}{axis_names[j]}" for j in range(3)] + [f"CdS_{a}"]
        cols = [force["X"][:, 0], force["X"][:, 1], force["X"][:, 2], force["Q"][:, i]]
        if i < 2:
            names.append(f"bias_{a}")
            cols.append(np.ones(n_bins))
        y0 = force["ma"][:, i] - cal.c_t_scale * force["f"][:, i]
        droppable = [f"bias_{a}", f"CdS_{a}"] + [n for n in names[:3] if n != f"D_{a}{a}"]
        reasons = {f"bias_{a}": yaw_note}
        cds, diag = f"CdS_{a}", f"D_{a}{a}"
        fixed: dict[str, tuple[float, str, str]] = {}  # parameter -> (value used, why, what the file holds)
        for _ in range(3):
            use = [k for k, n in enumerate(names) if n not in fixed]
            y = y0 - sum((fixed[n][0] * cols[names.index(n)] for n in fixed), np.zeros(n_bins))
            if not use:  # every parameter of the axis held: nothing left to fit
                fit, params = Fit(f"force {a} [N]", {}, float("nan"), float(np.std(y)), float("nan"), n_bins,
                                  r2_note="every parameter held", cond_note="no free parameter"), {}
                break
            fit, params, _ = _lstsq(f"force {a} [N]", np.stack([cols[k] for k in use], 1), y,
                                    [names[k] for k in use], [d for d in droppable if d not in fixed], reasons)
            if cds not in fixed and params.get(cds, 0.0) < 0:
                fixed[cds] = (0.0, f"fitted {params[cds]:.3g} m², negative: no airframe drag beyond the linear "
                                   "model", "0")
                continue
            if diag not in fixed and params.get(diag, 0.0) > 0:
                # drag along the airspeed is unphysical: the row goes back to the vehicle file's
                for j, n in enumerate(names[:3]):
                    why = (f"fitted {params[diag]:+.3g}, positive: drag would push along the airspeed (unphysical)"
                           if n == diag else f"row {a} of D_l held with {diag}")
                    fixed[n] = (float(nominal_d[i, j]), why, f"the vehicle's {nominal_d[i, j]:.4g}")
                continue
            break
        for n, (value, why, held) in fixed.items():
            fit.undetermined.append((n, why, held))
            params[n] = value
        if np.isfinite(fit.r2) and fit.r2 < POOR_R2:
            fit.flags.append(f"R² {fit.r2:.2f}: the model explains {100 * max(fit.r2, 0):.0f} % of the {a}-force "
                             f"variance (too little airspeed along {a}, or a wind truth that does not belong to "
                             "the flight)")
        report.fits.append(fit)
        D[i] = [params[n] for n in names[:3]]
        area[i] = params[cds]
        bias[i] = params.get(f"bias_{a}", 0.0)
    cal.drag_linear, cal.drag_quadratic_area, cal.force_bias = D, area, bias
    # residual σ of the interval-mean drag force with the final coefficients
    fe = force["ma"] - cal.c_t_scale * force["f"] - bias
    pred = force["X"] @ D.T + force["Q"] * cal.drag_quadratic_area
    cal.drag_sigma = np.maximum(np.std(fe - pred, axis=0), 1e-3)
    cal.force_bias_sigma, cal.thrust_sigma_rel = per_flight_errors(fe - pred, [len(p[0]["ma"]) for p in per],
                                                                   vehicle, fitted_bias=bias[:2] != 0)
    if cal.force_bias_sigma is not None:
        report.fits.append(Fit("per-flight force errors over the flights (estimate's priors)",
                               {"force_bias_sigma [m/s²]": cal.force_bias_sigma,
                                "thrust_sigma_rel [of the weight]": cal.thrust_sigma_rel}, float("nan"), float("nan"),
                               float("nan"), len(flights), r2_note="a spread over flights, not a regression",
                               cond_note="none"))

    # PX4 model on the horizontal specific force
    vx, vy = force["v"][:, 0], force["v"][:, 1]
    ax, ay = fe[:, 0] / vehicle.mass, fe[:, 1] / vehicle.mass
    rho = vehicle.air_density
    Xp = np.zeros((2 * n_bins, 3))
    Xp[:n_bins, 0] = -0.5 * rho * vx * np.abs(vx)
    Xp[n_bins:, 1] = -0.5 * rho * vy * np.abs(vy)
    Xp[:, 2] = -np.r_[vx, vy] * np.sqrt(rho / 1.225)
    fit, params, _ = _lstsq("PX4 drag (specific force xy) [m/s²]", Xp, np.r_[ax, ay],
                            ["inv_bcoef_x", "inv_bcoef_y", "mcoef"], ["inv_bcoef_x", "inv_bcoef_y"], {})
    bcoef = np.empty(2)
    dropped = {u[0]: k for k, u in enumerate(fit.undetermined)}
    # 1/BCOEF at or below 1e-3 m²/kg (BCOEF 1000 kg/m²: no airframe drag the data show) is written as 1000;
    # clearly below zero it is also unphysical (the quadratic drag would push along the airspeed)
    for j, a in enumerate("xy"):
        name, held = f"inv_bcoef_{a}", f"BCOEF_{a.upper()} = 1000 kg/m² (no airframe drag)"
        value = params[name]
        bcoef[j] = 1.0 / value if value > 1e-3 else 1000.0
        if name in dropped:
            fit.undetermined[dropped[name]] = (*fit.undetermined[dropped[name]][:2], held)
        elif value < -1e-3:
            fit.mark(name, f"fitted {value:.3g} m²/kg, negative: a negative ballistic coefficient is unphysical", held)
        elif value <= 1e-3:
            fit.mark(name, f"fitted {value:.3g} m²/kg: BCOEF above 1000 kg/m², no measurable airframe drag", held)
    cal.px4_bcoef = bcoef
    if params["mcoef"] < 0:
        fit.mark("mcoef", f"fitted {params['mcoef']:.3g} 1/s, negative: rotor drag would push along the airspeed",
                 f"MCOEF = the vehicle's {vehicle.drag.px4_mcoef:g} 1/s")
        cal.px4_mcoef = float(vehicle.drag.px4_mcoef)
    else:
        cal.px4_mcoef = float(params["mcoef"])
    report.fits.append(fit)

    # RBF inverse model: airspeed from the force per unit rotor speed
    k = min(rbf_centres, n_bins // 4)
    inputs = fe / force["osum"][:, None] * 1e3
    rbf = RBFDragModel.fit(inputs, force["v"], n_centres=k)
    res = rbf.predict(inputs) - force["v"]
    cal.rbf, cal.rbf_sigma = rbf, np.std(res, axis=0)
    report.fits.append(Fit("RBF inverse drag [m/s]", {"centres": k, "sigma": rbf.sigma}, float(
        1 - np.sum(res**2) / np.sum((force["v"] - force["v"].mean(0)) ** 2)), float(np.std(res)), float("nan"),
        n_bins, cond_note="a nonlinear model: no condition number"))

    where = " in still air" if still_air else " with /wind/truth"
    kept = "no [power] table: the vehicle file's figure of merit stays"
    # power, per rotor, with the thrust scale just found
    if not want_power or any(p[1] is None for p in per):
        why = ("a drag-only calibration (sources: drag)" if not want_power
               else "a flight has no /esc rotor speed and current")
        report.fits.append(Fit("power", {}, float("nan"), float("nan"), float("nan"), 0,
                               [("figure_of_merit", why, kept)], r2_note="not fitted", cond_note="not fitted"))
        cal.notes = [f"fitted by factorwind calibrate from {len(flights)} flight(s){where}; power model not "
                     f"fitted ({why})"]
        return cal, report
    power = _concat([p[1] for p in per])
    c_t = vehicle.c_t * cal.c_t_scale
    v_h = momentum.hover_induced_velocity(vehicle.diameters, c_t, power["w"])
    v_i = momentum.induced_velocity(v_h, power["v_xy"], power["v_c"])
    p_mom = momentum.aero_power(rho, vehicle.areas, v_h, power["v_xy"], power["v_c"], v_i)
    normal = (momentum.operating_state(v_h, power["v_xy"], power["v_c"], v_i) == momentum.NORMAL) & power["valid"]
    affine = any(r.coaxial_partner for r in vehicle.rotors) if affine_power is None else affine_power
    fm, sig, p0, beta = (np.zeros(vehicle.n_rotors) for _ in range(4))
    for j, r in enumerate(vehicle.rotors):
        m = normal[:, j]
        if m.sum() < MIN_BINS:
            raise CalibrationError(f"rotor {r.name}: only {m.sum()} ESC samples in the normal working state; "
                                   "calibration needs more flight outside the vortex ring state")
        shaft, target = power["shaft"][m, j], p_mom[m, j]
        fit, params, res = _lstsq(f"power rotor {r.name} [W]", shaft[:, None], target, ["figure_of_merit"], [], {})
        fm[j], sig[j] = params["figure_of_merit"], fit.sigma
        problem = figure_of_merit_problem(fm[j], r.name)
        if problem is not None:
            fm[j] = r.figure_of_merit
            fit.mark("figure_of_merit", problem.split(": ", 1)[1], f"the vehicle's {r.figure_of_merit:g}")
        report.fits.append(fit)
        if affine:
            fit2, params2, _ = _lstsq(f"power rotor {r.name}, P_a = P_0 + β P_m [W]",
                                      np.stack([np.ones(m.sum()), shaft], 1), target, ["p0", "beta"], ["p0"],
                                      {"p0": "the motor power hardly varied"})
            p0[j], beta[j] = params2.get("p0", 0.0), params2["beta"]
            if not 0 < beta[j] <= 1:  # β plays the figure of merit's part: outside (0, 1] it is unphysical
                fit2.mark("beta", f"fitted {beta[j]:.4g}, outside (0, 1]: the aerodynamic power would not grow "
                          "with the motor power as a rotor's can", f"beta = the figure of merit {fm[j]:.4g}")
                fit2.mark("p0", "held with beta", "p0 = 0 (P_a = FM P_m)")
                p0[j], beta[j] = 0.0, fm[j]
            report.fits.append(fit2)
    cal.figure_of_merit, cal.power_sigma = fm, sig
    if affine:
        cal.power_p0, cal.power_beta = p0, beta
    cal.notes = [f"fitted by factorwind calibrate from {len(flights)} flight(s){where}"]
    return cal, report
