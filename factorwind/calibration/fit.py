"""Fit the drag, thrust and power models from flights with known wind (or still air).

All fits are linear least squares on 0.1 s interval means (drag, thrust) or on
ESC samples (power), done with column scaling and an SVD, so that a parameter
the data cannot determine is found, named and left at its nominal value
instead of producing a singular-matrix error:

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
from factorwind.signals.interpolation import pose_at
from factorwind.signals.rotor_acceleration import lowpass, rotor_acceleration
from factorwind.signals.wrench import thrust_and_speed_sum

BIN = 0.1  # s, the interval of the force fits (finer than the estimator's 0.2 s wind-state interval)
COND_LIMIT = 1e6
MIN_BINS = 50


@dataclass
class Fit:
    """One least-squares fit: parameter names and values, R², residual σ, condition number."""

    name: str
    params: dict
    r2: float
    sigma: float
    cond: float
    samples: int
    undetermined: list = field(default_factory=list)  # (parameter, reason)


@dataclass
class FitReport:
    fits: list = field(default_factory=list)

    def format(self) -> str:
        lines = []
        for f in self.fits:
            lines.append(f"{f.name}: R² {f.r2:.4f}, residual σ {f.sigma:.4g}, condition {f.cond:.3g}, "
                         f"{f.samples} samples")
            for k, v in f.params.items():
                lines.append(f"    {k} = {v:.6g}")
            for p, why in f.undetermined:
                lines.append(f"    not determined: {p} ({why}); left at its nominal value")
        return "\n".join(lines)

    @property
    def undetermined(self):
        return [(f.name, p, why) for f in self.fits for p, why in f.undetermined]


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
    return Fit(name, {names[i]: params[names[i]] for i in keep}, float(r2), float(np.std(res)), float(cond),
               len(y), undetermined), params, res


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


def _flight_arrays(flight, vehicle, still_air):
    """Interval means for the force fits and ESC-rate arrays for the power fits of one flight."""
    name = str(flight.path)
    for topic, series in (("/imu", flight.imu), ("/pose", flight.pose)):
        if series is None or len(series.t) < 10:
            raise CalibrationError(f"{name}: topic {topic} is missing or nearly empty: calibration needs "
                                   "IMU and pose data")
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

    imu = flight.imu
    thrust_t = esc.t if esc is not None else flight.collective_thrust.t
    t0 = max(imu.t[0], thrust_t[0], flight.pose.t[0])
    t1 = min(imu.t[-1], thrust_t[-1], flight.pose.t[-1])
    n_bins = int((t1 - t0) / BIN)
    # force: per IMU sample, then interval means
    f_thrust, osum_imu, _ = thrust_and_speed_sum(vehicle, flight, imu.t)
    pose = pose_at(flight.pose, imu.t)
    v_body = np.einsum("nji,nj->ni", pose.R_bn, pose.velocity - wind_at(imu.t))
    X = osum_imu[:, None] * v_body
    Q = quadratic_drag(v_body, 0.5 * vehicle.air_density * np.ones(3))  # per unit C_D S
    counts, (ma, ft, Xm, Qm, vb, osum) = _bin_means(
        imu.t[pose.valid], [vehicle.mass * imu.accel[pose.valid], f_thrust[pose.valid], X[pose.valid],
                            Q[pose.valid], v_body[pose.valid], osum_imu[pose.valid]], t0, n_bins)
    good = counts > 0
    force = dict(ma=ma[good], f=ft[good], X=Xm[good], Q=Qm[good], v=vb[good], osum=osum[good])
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


def calibrate(flights, vehicle=None, *, still_air=False, rbf_centres=64, affine_power=None, fit_thrust=False):
    """Fit a :class:`Calibration` to flights; returns (calibration, FitReport).

    ``vehicle`` defaults to the first flight's attachment.  ``still_air``:
    the wind is zero (airspeed = −ground velocity).  ``affine_power``: also
    fit P_a = P_0 + β P_m per rotor (default: when the vehicle has coaxial pairs).
    ``fit_thrust``: apply the C_T scale found from hover.  Off by default: in
    hover the thrust coefficient and a vertical accelerometer bias look alike,
    so the scale carries the training flight's bias into every other flight
    (0.7 % of the thrust, enough to spoil the vertical drag); it is reported
    either way.
    """
    if not flights:
        raise CalibrationError("calibration needs at least one flight")
    vehicle = vehicle or flights[0].vehicle
    if vehicle is None:
        raise CalibrationError(f"{flights[0].path}: no vehicle.toml attachment; pass --vehicle FILE")
    per = [_flight_arrays(f, vehicle, still_air) for f in flights]
    force = _concat([p[0] for p in per])
    n_bins = len(force["ma"])
    if n_bins < MIN_BINS:
        raise CalibrationError(f"calibration needs at least {MIN_BINS * BIN:g} s of IMU, pose and ESC data, "
                               f"got {n_bins * BIN:.1f} s")
    report = FitReport()
    cal = Calibration(vehicle=vehicle.name, n_rotors=vehicle.n_rotors)
    yaw_note = "the vehicle did not turn enough to tell a body-fixed bias from drag"
    D = np.zeros((3, 3))
    area = np.zeros(3)
    bias = np.zeros(3)
    axis_names = "xyz"
    # thrust coefficient from hover: with little airspeed along z, the thrust carries the weight
    calm = (np.abs(force["v"][:, 2]) < 0.3) & (np.linalg.norm(force["v"][:, :2], axis=1) < 1.0)
    if calm.sum() >= MIN_BINS:
        s_hover = float(np.sum(force["ma"][calm, 2] * force["f"][calm, 2]) / np.sum(force["f"][calm, 2] ** 2))
        res = force["ma"][calm, 2] - s_hover * force["f"][calm, 2]
        report.fits.append(Fit("thrust scale from hover [N]", {"c_t_scale": s_hover}, float("nan"),
                               float(np.std(res)), 1.0, int(calm.sum()),
                               [("bias_z", "a vertical force bias cannot be told from the thrust coefficient")]
                               + ([] if fit_thrust else [("c_t_scale", f"found {s_hover:.4f} but not applied "
                                                                       "(use --fit-thrust)")])))
        if fit_thrust:
            cal.c_t_scale = s_hover
    else:
        report.fits.append(Fit("thrust scale from hover [N]", {}, float("nan"), float("nan"), float("nan"),
                               int(calm.sum()), [("c_t_scale", f"fewer than {MIN_BINS * BIN:g} s of hover "
                                                               "in near-still air")]))
    for i in range(3):
        names = [f"D_{axis_names[i]}{axis_names[j]}" for j in range(3)] + [f"CdS_{axis_names[i]}"]
        cols = [force["X"][:, 0], force["X"][:, 1], force["X"][:, 2], force["Q"][:, i]]
        if i < 2:
            names.append(f"bias_{axis_names[i]}")
            cols.append(np.ones(n_bins))
        y = force["ma"][:, i] - cal.c_t_scale * force["f"][:, i]
        droppable = [f"bias_{axis_names[i]}", f"CdS_{axis_names[i]}"] + [
            n for n in names[:3] if n != f"D_{axis_names[i]}{axis_names[i]}"]
        reasons = {f"bias_{axis_names[i]}": yaw_note}
        fit, params, _ = _lstsq(f"force {axis_names[i]} [N]", np.stack(cols, 1), y, names, droppable, reasons)
        cds = f"CdS_{axis_names[i]}"
        if params[cds] < 0:
            # a negative drag area is not physical: the data show no airframe drag beyond the linear model
            k = names.index(cds)
            fit, params, _ = _lstsq(f"force {axis_names[i]} [N]", np.stack(cols[:k] + cols[k + 1:], 1), y,
                                    names[:k] + names[k + 1:], [d for d in droppable if d != cds], reasons)
            params[cds] = 0.0
            fit.undetermined.append((cds, "fitted negative (no airframe drag beyond the linear model)"))
        report.fits.append(fit)
        D[i] = [params[n] for n in names[:3]]
        area[i] = params[f"CdS_{axis_names[i]}"]
        bias[i] = params.get(f"bias_{axis_names[i]}", 0.0)
    cal.drag_linear, cal.drag_quadratic_area, cal.force_bias = D, area, bias
    # residual σ of the interval-mean drag force with the final coefficients
    fe = force["ma"] - cal.c_t_scale * force["f"] - bias
    pred = force["X"] @ D.T + force["Q"] * cal.drag_quadratic_area
    cal.drag_sigma = np.maximum(np.std(fe - pred, axis=0), 1e-3)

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
    report.fits.append(fit)
    inv_b = np.array([params["inv_bcoef_x"], params["inv_bcoef_y"]])
    cal.px4_bcoef = np.where(inv_b > 1e-3, 1.0 / np.maximum(inv_b, 1e-3), 1000.0)
    cal.px4_mcoef = max(params["mcoef"], 0.0)

    # RBF inverse model: airspeed from the force per unit rotor speed
    k = min(rbf_centres, n_bins // 4)
    inputs = fe / force["osum"][:, None] * 1e3
    rbf = RBFDragModel.fit(inputs, force["v"], n_centres=k)
    res = rbf.predict(inputs) - force["v"]
    cal.rbf, cal.rbf_sigma = rbf, np.std(res, axis=0)
    report.fits.append(Fit("RBF inverse drag [m/s]", {"centres": k, "sigma": rbf.sigma}, float(
        1 - np.sum(res**2) / np.sum((force["v"] - force["v"].mean(0)) ** 2)), float(np.std(res)), float("nan"),
        n_bins))

    # power, per rotor, with the thrust scale just found
    if any(p[1] is None for p in per):
        report.fits.append(Fit("power", {}, float("nan"), float("nan"), float("nan"), 0,
                               [("figure_of_merit", "a flight has no /esc rotor speed and current")]))
        cal.notes = [f"fitted by factorwind calibrate from {len(flights)} flight(s)" +
                     (" in still air" if still_air else " with /wind/truth") + "; power model not fitted (no ESC)"]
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
        report.fits.append(fit)
        fm[j], sig[j] = params["figure_of_merit"], fit.sigma
        if affine:
            fit2, params2, _ = _lstsq(f"power rotor {r.name}, P_a = P_0 + β P_m [W]",
                                      np.stack([np.ones(m.sum()), shaft], 1), target, ["p0", "beta"], ["p0"],
                                      {"p0": "the motor power hardly varied"})
            report.fits.append(fit2)
            p0[j], beta[j] = params2["p0"], params2["beta"]
    cal.figure_of_merit, cal.power_sigma = fm, sig
    if affine:
        cal.power_p0, cal.power_beta = p0, beta
    cal.notes = [f"fitted by factorwind calibrate from {len(flights)} flight(s)" +
                 (" in still air" if still_air else " with /wind/truth")]
    return cal, report
