"""The estimator on a foreign simulator: RotorPy's Hummingbird, drag only, beside RotorPy's own WindUKF.

    python scripts/bench_foreign.py                          # 4 training + 4 test flights, 60 s each
    python scripts/bench_foreign.py --duration 120 --train-duration 120 --seed 1
    python scripts/bench_foreign.py --workdir /tmp/fw-foreign --reuse   # keep the flights, fly only what is missing
    python scripts/bench_foreign.py --flights test-steps --no-ukf

Needs the ``bench`` extra (``pip install factorwind[bench]``: rotorpy, filterpy).  Every flight is
flown by RotorPy (``scripts/foreign_rotorpy.py``: frames, sensors, vehicle file) and written as a
flight log v1 with the vehicle file converted from RotorPy's parameters:

* training (wind truth used): calm and steady winds, circles and Lissajous curves, with yaw;
* test (never used to fit anything): Dryden gusts on a circle, a gusty hover, a wind swinging at
  1 rad/s on a figure of eight, sharp random steps, and a gusty hover yawing 0.3 rad/s (the case
  of ``estimate --self-calibration force_bias,drag`` with the vehicle file alone).

The drag model (full D_l, airframe C_D S per axis, a force bias per training flight) is fitted on
the training flights by least squares of the observed external force M a − f on the linear +
quadratic drag model at the true airspeed, on 0.1 s interval means: the same model and residual σ
as ``factorwind calibrate``, which cannot run here because it also fits the power model from the
motor current RotorPy does not have.  The fit is written as a calibration file; a constant force
bias is per flight (the accelerometer's), so the file carries none and the estimator's own
force-bias state takes each test flight's (or, on a flight that does not turn, its prior σ is
considered).  Two priors of the estimate come from the same fit, never from the test flights: the
force bias's (``calibration.accel_bias_sigma``: the RMS of the training flights' per-flight x and y
biases over the mass) and the vertical force model's per-flight error (``drag.thrust_sigma_rel``:
the fit's vertical residual RMS over the weight, which holds the flights' own offsets since none is
fitted per flight); they are written in the calibration file's ``[uncertainty]`` table, which
``estimate`` reads as ``factorwind calibrate``'s; ``--nominal-priors`` leaves them out (the defaults
0.05 m/s², 10 % of the weight).
Each test flight is then estimated through the CLI
(``factorwind estimate FLIGHT --method online,smooth --sources drag --calibration CAL``) and
scored by ``factorwind evaluate --json`` (first 2 s left out), beside RotorPy's ``WindUKF`` as
shipped (its default noise, initial state and RotorPy's parasitic-drag coefficients) and with its
drag coefficients refit on the same training flights (quadratic drag on the accelerometer minus
the commanded thrust, as RotorPy's wind-filter example fits them), scored by the same metrics.
Prints one table (markdown): RMSE per axis and horizontal, per-axis 2σ coverage, horizontal NEES
(2 ideal) and 3-D NEES (3 ideal).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))

import foreign_rotorpy as fr  # noqa: E402

from factors.drag_factor import quadratic_drag  # noqa: E402
from factorwind.calibration import Calibration  # noqa: E402
from factorwind.evaluation import metrics  # noqa: E402
from factorwind.signals.interpolation import pose_at  # noqa: E402
from factorwind.signals.wrench import thrust_and_speed_sum  # noqa: E402

BIN = 0.1  # s, interval of the drag fit (factorwind calibrate's)
SKIP = 2.0  # s left out of every score (factorwind evaluate's default)


# --------------------------------------------------------------------------------------------- flights


def _flights():
    """name -> (role, make_trajectory, make_wind(dt), description); world ENU, heights 2 m."""
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.trajectories.lissajous_traj import TwoDLissajous
    from rotorpy.wind.default_winds import ConstantWind, LadderWind, NoWind, SinusoidWind

    def circle(radius, freq, yaw="forward", dz=0.5):
        return lambda: ThreeDCircularTraj(center=np.array([0.0, 0.0, 2.0]), radius=np.array([radius, radius, dz]),
                                          freq=np.array([freq, freq, 2 * freq]), yaw_traj=yaw)

    def lissajous(A, B, a, b, yaw):
        return lambda: TwoDLissajous(A=A, B=B, a=a, b=b, height=2.0, yaw_traj=yaw)

    rate = 1.0 / (2 * np.pi)  # Hz of a 1 rad/s swing
    return {
        "train-calm-circle": ("train", circle(3.0, 0.08), lambda dt: NoWind(),
                              "still air; circle r 3 m at 0.08 Hz, ±0.5 m vertical, nose forward"),
        "train-calm-lissajous": ("train", lissajous(3.0, 2.0, 0.5, 0.25, fr.SteadyYawRate(0.3)), lambda dt: NoWind(),
                                 "still air; Lissajous 3 × 2 m, yawing 0.3 rad/s"),
        "train-steady-circle": ("train", circle(2.5, 0.07), lambda dt: ConstantWind(2.5, -1.5, 0.4),
                                "steady wind E 2.5 N −1.5 up 0.4 m/s; circle r 2.5 m, nose forward"),
        "train-steady-lissajous": ("train", lissajous(2.5, 2.5, 0.4, 0.8, fr.SteadyYawRate(-0.25)),
                                   lambda dt: ConstantWind(-1.5, 3.0, -0.3),
                                   "steady wind E −1.5 N 3 up −0.3 m/s; Lissajous 1:2, yawing −0.25 rad/s"),
        "test-dryden": ("test", circle(2.5, 0.08), lambda dt: fr.dryden_gust(dt, [2.0, 1.5, 0.0], [30, 30, 15]),
                        "Dryden gusts on E 2 N 1.5 m/s (RotorPy σ 30/30/15); circle r 2.5 m, nose forward"),
        "test-gusty-hover": ("test", lambda: HoverTraj(x0=np.array([0.0, 0.0, 2.0])),
                             lambda dt: fr.dryden_gust(dt, [-3.0, 2.0, 0.0], [25, 25, 10]),
                             "hover, fixed heading, Dryden gusts on E −3 N 2 m/s (RotorPy σ 25/25/10)"),
        "test-swinging": ("test", lissajous(2.0, 1.5, 0.3, 0.6, "forward"),
                          lambda dt: fr.SumWind(ConstantWind(3.0, 0.0, 0.0),
                                                SinusoidWind(np.array([1.5, 0.0, 0.0]), np.array([rate, rate, rate]),
                                                             np.zeros(3))),
                          "wind E 3 ± 1.5 m/s at 1 rad/s; figure of eight, nose forward"),
        "test-steps": ("test", lissajous(2.5, 2.0, 0.4, 0.2, fr.SteadyYawRate(0.2)),
                       lambda dt: LadderWind(min=np.array([-3.0, -3.0, 0.0]), max=np.array([3.0, 3.0, 0.0]),
                                             duration=np.array([12.0, 10.0, 1e9]), Nstep=np.array([4, 5, 1]),
                                             random_flag=True),
                       "random wind steps, E every 12 s, N every 10 s, within ±3 m/s; Lissajous, yawing 0.2 rad/s"),
        # last, so that the other flights keep their seeds
        "test-yawing-hover": ("test", lambda: HoverTraj(x0=np.array([0.0, 0.0, 2.0]), yaw_traj=fr.SteadyYawRate(0.3)),
                              lambda dt: fr.dryden_gust(dt, [-2.5, 2.0, 0.0], [25, 25, 10]),
                              "hover yawing 0.3 rad/s, Dryden gusts on E −2.5 N 2 m/s (RotorPy σ 25/25/10)"),
    }


# ------------------------------------------------------------------------------------- cached flying


def _raw_path(workdir: Path, name: str) -> Path:
    return workdir / f"{name}.npz"


def _save_raw(flight: fr.RotorPyFlight, path: Path) -> None:
    arrays = {"t": flight.t, "specific_force": flight.specific_force}
    arrays |= {f"state.{k}": v for k, v in flight.state.items()}
    arrays |= {f"control.{k}": v for k, v in flight.control.items()}
    arrays |= {f"meas.{k}": v for k, v in flight.meas.items()}
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.npz")
    np.savez(tmp, **arrays, info=json.dumps({"name": flight.name, "role": flight.role, "rate": flight.rate,
                                             "seed": flight.seed, "description": flight.description}))
    os.replace(tmp, path)


def _load_raw(path: Path) -> fr.RotorPyFlight:
    from rotorpy.vehicles.hummingbird_params import quad_params

    with np.load(path) as z:
        info = json.loads(str(z["info"]))
        part = {p: {k.split(".", 1)[1]: z[k] for k in z.files if k.startswith(p + ".")}
                for p in ("state", "control", "meas")}
        return fr.RotorPyFlight(name=info["name"], role=info["role"], rate=info["rate"],
                                params=copy.deepcopy(quad_params), t=z["t"], state=part["state"],
                                specific_force=z["specific_force"], control=part["control"], meas=part["meas"],
                                seed=info["seed"], description=info["description"])


def fly_all(names, workdir: Path, args, vehicle_text: str) -> dict[str, fr.RotorPyFlight]:
    """Fly (or, with --reuse, load) every named flight; write its flight log; returns the flights."""
    specs, out = _flights(), {}
    for name in names:
        role, make_traj, make_wind, text = specs[name]
        raw, log = _raw_path(workdir, name), workdir / f"{name}.mcap"
        duration = args.train_duration if role == "train" else args.duration
        seed = args.seed * 100 + list(specs).index(name)  # a flight's draws do not depend on which others run
        if args.reuse and raw.exists() and log.exists():
            flight = _load_raw(raw)
            same = flight.rate == args.rate and flight.seed == seed
            # RotorPy's clock adds up float steps, so a flight may end one step late
            if same and abs(flight.t[-1] - duration) <= 2.0 / flight.rate:
                out[name] = flight
                continue
        tic = time.perf_counter()
        flight = fr.fly(name, role, make_traj, make_wind, duration=duration, rate=args.rate, seed=seed,
                        description=text)
        fr.write_log(flight, log, vehicle_text)
        _save_raw(flight, raw)
        print(f"flew {name}: {duration:g} s in {time.perf_counter() - tic:.0f} s", file=sys.stderr)
        out[name] = flight
    return out


# ---------------------------------------------------------------------------------------- drag fit


def _bins(t, arrays, n_bins):
    k = np.floor((t - t[0]) / BIN).astype(int)
    ok = k < n_bins
    counts = np.bincount(k[ok], minlength=n_bins).astype(float)
    means = []
    for a in arrays:
        m = np.zeros((n_bins,) + a.shape[1:])
        np.add.at(m, k[ok], a[ok])
        means.append(m / np.maximum(counts, 1).reshape((-1,) + (1,) * (a.ndim - 1)))
    return counts > 0, means


def fit_drag(flights, vehicle):
    """Drag calibration from flights with /wind/truth; returns (Calibration, report lines, priors).

    Per body axis i (FRD):  M a_i − f_i = Σ_j D_ij (Σϖ v_r,B)_j − ½ρ C_D S_i v_i‖v‖ + β_i,flight
    on 0.1 s means, with β per flight on x and y (a vertical bias cannot be told from the thrust
    coefficient, as in ``factorwind calibrate``).  A negative C_D S is refitted without it (0).
    The residual σ per axis is the calibration's drag σ.  ``priors``: the estimator settings the fit
    implies beyond the calibration file (see the module's docstring).
    """
    rows = []
    for f in flights:
        t = f.imu.t
        thrust, speed_sum, _ = thrust_and_speed_sum(vehicle, f, t)
        pose = pose_at(f.pose, t)
        wind = np.stack([np.interp(t, f.wind_truth.t, f.wind_truth.wind[:, j]) for j in range(3)], 1)
        v_body = np.einsum("nji,nj->ni", pose.R_bn, pose.velocity - wind)
        X = speed_sum[:, None] * v_body
        Q = quadratic_drag(v_body, 0.5 * vehicle.air_density * np.ones(3))
        y = vehicle.mass * f.imu.accel - thrust
        good, (Xm, Qm, ym) = _bins(t, [X[pose.valid], Q[pose.valid], y[pose.valid]], int((t[-1] - t[0]) / BIN))
        rows.append((Xm[good], Qm[good], ym[good]))
    n = [len(r[2]) for r in rows]
    X, Q, y = (np.concatenate([r[i] for r in rows]) for i in range(3))
    owner = np.repeat(np.arange(len(rows)), n)
    biases = (owner[:, None] == np.arange(len(rows))[None, :]).astype(float)
    D, area, sigma, lines, flight_bias = np.zeros((3, 3)), np.zeros(3), np.zeros(3), [], []
    for i, axis in enumerate("xyz"):
        cols = [X, Q[:, i:i + 1]] + ([biases] if i < 2 else [])
        A = np.hstack(cols)
        coef, cond = _lstsq(A, y[:, i])
        if coef[3] < 0:
            coef, cond = _lstsq(np.delete(A, 3, axis=1), y[:, i])
            coef = np.insert(coef, 3, 0.0)
        D[i], area[i] = coef[:3], coef[3]
        res = y[:, i] - A @ coef
        sigma[i] = max(float(np.std(res)), 1e-3)
        rms_z = float(np.sqrt(np.mean(res**2)))  # the last axis's: z (no bias fitted, the offsets are in it)
        if i < 2:
            flight_bias.append(coef[4:])
        bias_text = (", force bias per flight " + " ".join(f"{b:+.3f}" for b in coef[4:]) + " N") if i < 2 else ""
        lines.append(f"  force {axis}: D_{axis}· = [{coef[0]:.3e} {coef[1]:.3e} {coef[2]:.3e}] N/(m/s·rad/s), "
                     f"C_D S {coef[3]:.4f} m², residual σ {sigma[i]:.4f} N, condition {cond:.3g}{bias_text}")
    cal = Calibration(vehicle=vehicle.name, n_rotors=vehicle.n_rotors, drag_linear=D, drag_quadratic_area=area,
                      force_bias=np.zeros(3), drag_sigma=sigma,
                      notes=[f"drag fitted by scripts/bench_foreign.py from {len(flights)} RotorPy training flight(s) "
                             "with /wind/truth (no power model: RotorPy has no motor current)"])
    # the per-flight errors the file carries for estimate (as factorwind calibrate writes them; here the
    # biases are fitted per flight, with no common one: their RMS about zero)
    cal.force_bias_sigma = float(np.sqrt(np.mean(np.square(flight_bias)))) / vehicle.mass
    cal.thrust_sigma_rel = rms_z / vehicle.weight
    priors = {"calibration.accel_bias_sigma": cal.force_bias_sigma, "drag.thrust_sigma_rel": cal.thrust_sigma_rel}
    return cal, lines, priors


def _lstsq(A, y):
    scale = np.sqrt(np.mean(A**2, axis=0))
    scale[scale == 0] = 1.0
    s = np.linalg.svd(A / scale, compute_uv=False)
    coef, *_ = np.linalg.lstsq(A / scale, y, rcond=None)
    return coef / scale, float(s[0] / max(s[-1], 1e-300))


# ------------------------------------------------------------------------------------------ diagnosis


def _drag_model(cal: Calibration, vehicle):
    """The calibrated drag force (N, 3) body FRD at airspeeds ``v`` (N, 3) and rotor-speed sums ``ss``."""
    D, c = np.asarray(cal.drag_linear), 0.5 * vehicle.air_density * np.asarray(cal.drag_quadratic_area)
    return lambda v, ss: ss[:, None] * v @ D.T + quadratic_drag(v, c)


def implied_wind_error(model, v, ss, R_bn, residual):
    """(N, 3) NED m/s: the wind error that a force residual (N, 3) body FRD makes when the drag model alone explains
    the force, Δw = −R J⁻¹ r with J = ∂F/∂v at the airspeed ``v``."""
    J = np.zeros((len(v), 3, 3))
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = 1e-4
        J[:, :, j] = (model(v + dv, ss) - model(v - dv, ss)) / 2e-4
    return -np.einsum("nij,nj->ni", R_bn, np.linalg.solve(J, residual[..., None])[..., 0])


def diagnose(log, raw: fr.RotorPyFlight, cal: Calibration, vehicle) -> str:
    """One test flight's model errors at its true airspeed, on 0.1 s means: RotorPy's noise-free force against the
    calibrated drag model (the horizontal residual and the vertical one, whose translational lift the model lacks),
    the horizontal wind error each implies (std N / E m/s, lag-1 at 0.1 s), the drag scale this flight alone would
    fit per horizontal axis, and its accelerometer's true bias (the per-flight constant the estimate must find)."""
    model, t = _drag_model(cal, vehicle), log.imu.t
    pose = pose_at(log.pose, t)
    wind = np.stack([np.interp(t, log.wind_truth.t, log.wind_truth.wind[:, j]) for j in range(3)], 1)
    v = np.einsum("nji,nj->ni", pose.R_bn, pose.velocity - wind)
    flu = np.array([1.0, -1.0, -1.0])
    speeds = raw.state["rotor_speeds"]
    thrust = (vehicle.air_density * vehicle.diameters**4 * vehicle.c_t * speeds**2) @ vehicle.rotor_axes
    force = vehicle.mass * raw.specific_force * flu - thrust
    good, (vm, sm, fm, Rm) = _bins(t, [v, speeds.sum(1), force, pose.R_bn], int((t[-1] - t[0]) / BIN))
    vm, sm, fm, Rm = vm[good], sm[good], fm[good], Rm[good]
    pred = model(vm, sm)
    res = fm - pred
    parts = []
    for label, keep in (("horizontal", [1, 1, 0]), ("vertical", [0, 0, 1])):
        dw = implied_wind_error(model, vm, sm, Rm, res * np.array(keep, dtype=float))
        rho = [np.corrcoef(dw[1:, i], dw[:-1, i])[0, 1] for i in range(2)]
        parts.append(f"{label} residual {np.std(res[:, 2 if label == 'vertical' else 0]):.4f} N → wind "
                     f"{dw[:, 0].std():.3f} / {dw[:, 1].std():.3f} (lag-1 {rho[0]:.2f} / {rho[1]:.2f})")
    scale = [np.polyfit(pred[:, i], fm[:, i], 1)[0] for i in range(2)]
    bias = np.mean(raw.meas["accel"] - raw.specific_force, axis=0) * flu
    return (f"{raw.name}: " + "; ".join(parts) + f"; drag scale alone {scale[0]:.4f} / {scale[1]:.4f}; "
            f"accelerometer bias {bias[0]:+.4f} / {bias[1]:+.4f} m/s² (x / y)")


# -------------------------------------------------------------------------------------------- WindUKF


def refit_ukf_drag(flights: list[fr.RotorPyFlight]) -> np.ndarray:
    """RotorPy WindUKF's drag coefficients c_D (3,) N/(m/s)² refit on training flights.

    The filter's model: accelerometer − (commanded thrust / M) e_z = −(c_D / M) ⊙ v_a ‖v_a‖ in
    body FLU, v_a the body airspeed (here at the true wind); least squares through zero per axis.
    """
    num, den = np.zeros(3), np.zeros(3)
    for f in flights:
        m = f.params["mass"]
        R = Rotation.from_quat(f.meas["q"]).as_matrix()
        v_a = np.einsum("nji,nj->ni", R, f.meas["v"] - f.state["wind"])
        q = v_a * np.linalg.norm(v_a, axis=1, keepdims=True)
        a = f.meas["accel"].copy()
        a[:, 2] -= f.control["cmd_thrust"] / m
        num += -m * np.sum(a * q, axis=0)
        den += np.sum(q * q, axis=0)
    return num / den


def run_wind_ukf(flight: fr.RotorPyFlight, c_d=None):
    """RotorPy's WindUKF over a flight's noisy samples; returns (t, wind (N, 3) NED, covariance (N, 3, 3) NED).

    As RotorPy's simulator calls it, per step: the true body rates and the commanded thrust (its
    inputs), the pose's attitude and velocity and the accelerometer (its measurements), at the
    flight's rate.  Its wind state is in the body frame FLU: turned into NED with the pose's
    attitude, W_NED = P R W_FLU and Σ_NED = (P R) Σ (P R)ᵀ.  ``c_d``: its drag coefficients
    (default: RotorPy's c_Dx, c_Dy, c_Dz); everything else as shipped.
    """
    from rotorpy.estimators.wind_ukf import WindUKF

    params = copy.deepcopy(flight.params)
    if c_d is not None:
        params["c_Dx"], params["c_Dy"], params["c_Dz"] = (float(c) for c in c_d)
    ukf = WindUKF(params, dt=1.0 / flight.rate)
    s, m, c = flight.state, flight.meas, flight.control
    n = len(flight.t)
    wind_b, cov_b = np.empty((n, 3)), np.empty((n, 3, 3))
    for k in range(n):
        out = ukf.step({"w": s["w"][k]}, {"cmd_thrust": c["cmd_thrust"][k]}, {"accel": m["accel"][k]},
                       {"q": m["q"][k], "v": m["v"][k]})
        wind_b[k], cov_b[k] = out["filter_state"][6:9], out["covariance"][6:9, 6:9]
    T = fr.P_NED_ENU @ Rotation.from_quat(m["q"]).as_matrix()
    wind = np.einsum("nij,nj->ni", T, wind_b)
    cov = np.einsum("nij,njk,nlk->nil", T, cov_b, T)
    return flight.t, wind, cov


# ---------------------------------------------------------------------------------------- the project


def _cli(*argv) -> str:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    run = subprocess.run([sys.executable, "-m", "factorwind", *map(str, argv)], capture_output=True, text=True,
                         env=env, cwd=ROOT)
    if run.returncode != 0:
        raise SystemExit(f"factorwind {' '.join(map(str, argv))} failed ({run.returncode}): {run.stderr.strip()}")
    return run.stdout


def estimate_and_score(log: Path, calibration: Path | None, workdir: Path, suffix: str = "",
                       settings: dict | None = None) -> dict:
    """factorwind estimate (online and smoothed, drag only, ``settings`` as --set) and evaluate --json;
    {label: metrics}.

    ``calibration`` None: the vehicle file alone (its nominal drag: RotorPy's own coefficients).
    """
    est = workdir / f"{log.stem}.estimate{'-file' if calibration is None else ''}.mcap"
    cal = () if calibration is None else ("--calibration", calibration)
    sets = [a for k, v in (settings or {}).items() for a in ("--set", f"{k}={v if isinstance(v, str) else repr(v)}")]
    _cli("estimate", log, "-o", est, "--method", "online,smooth", "--sources", "drag", *cal, *sets, "--quiet")
    scores = json.loads(_cli("evaluate", est, "--truth", log, "--json", "--skip", SKIP))
    return {f"factorwind online{suffix}": scores["/wind/estimate"],
            f"factorwind smoothed{suffix}": scores["/wind/smoothed"]}


# -------------------------------------------------------------------------------------------- table


def _row(flight: str, label: str, m: dict) -> str:
    rmse = " ".join(f"{x:.2f}" for x in m["rmse"])
    cover = " ".join(f"{x:.2f}" for x in m["coverage_2sigma"]) if "coverage_2sigma" in m else "—"
    nh = f"{m['nees_horizontal']:.2f}" if "nees_horizontal" in m else "—"
    n3 = f"{m['nees']:.2f}" if "nees" in m else "—"
    return f"| {flight} | {label} | {rmse} | {m['rmse_horizontal']:.2f} | {cover} | {nh} | {n3} |"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="examples:\n" + __doc__.split("\n\n")[1],
                                formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--duration", type=float, default=60.0, help="seconds of each test flight (default 60)")
    p.add_argument("--train-duration", type=float, default=60.0, help="seconds of each training flight (default 60)")
    p.add_argument("--rate", type=float, default=100.0,
                   help="RotorPy step and sensor rate, Hz (default 100: its examples' and WindUKF's)")
    p.add_argument("--seed", type=int, default=0, help="seed of RotorPy's draws and the sensor noise (default 0)")
    p.add_argument("--flights", nargs="+", help="test flights to run (default: all)")
    p.add_argument("--workdir", help="folder for flights, calibration and estimates (default: a temporary one)")
    p.add_argument("--reuse", action="store_true", help="reuse flights already in --workdir with the same settings")
    p.add_argument("--no-ukf", action="store_true", help="leave RotorPy's WindUKF out")
    p.add_argument("--file-only", action="store_true",
                   help="also estimate without the calibration: the vehicle file's nominal drag (RotorPy's own "
                        "coefficients, no translational lift)")
    p.add_argument("--nominal-priors", action="store_true",
                   help="the estimator's default force-bias and vertical-force priors instead of the training fit's")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                   help="an estimator setting passed to factorwind estimate (repeatable), after the priors")
    p.add_argument("--diagnose", action="store_true",
                   help="also print each test flight's model errors at its true airspeed (noise-free, from RotorPy's "
                        "states): drag residuals and the wind error they imply, its drag scale, its accelerometer bias")
    args = p.parse_args(argv)
    try:
        import rotorpy  # noqa: F401
    except ImportError:
        p.error("needs RotorPy: pip install 'factorwind[bench]' (rotorpy, filterpy)")
    from rotorpy.vehicles.hummingbird_params import quad_params

    from factorwind.vehicle import vehicle_from_toml

    specs = _flights()
    known = [n for n, s in specs.items() if s[0] == "test"]
    tests = args.flights or known
    unknown = [n for n in tests if n not in known]
    if unknown:
        p.error(f"--flights: unknown test flight(s) {unknown}; known: {known}")
    trains = [n for n, s in specs.items() if s[0] == "train"]
    with tempfile.TemporaryDirectory(prefix="bench-foreign-") as tmp:
        workdir = Path(args.workdir or tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        vehicle_text = fr.vehicle_toml(quad_params)
        (workdir / "rotorpy-hummingbird.toml").write_text(vehicle_text)
        vehicle = vehicle_from_toml(vehicle_text, "rotorpy-hummingbird.toml")
        flights = fly_all(trains + tests, workdir, args, vehicle_text)

        from factorwind.flightlog import read_flight

        train_logs = [read_flight(workdir / f"{n}.mcap") for n in trains]
        cal, fit_lines, priors = fit_drag(train_logs, vehicle)
        if args.nominal_priors:
            cal.force_bias_sigma = cal.thrust_sigma_rel = None
        cal_path = workdir / "calibration.toml"
        cal.write(cal_path)
        print(f"drag fit on {len(trains)} training flights ({args.train_duration:g} s each); RotorPy's own: "
              f"D_l = −diag({quad_params['k_d']:.3e}, {quad_params['k_d']:.3e}, {quad_params['k_z']:.3e}), "
              f"C_D S = {', '.join(f'{2 * quad_params[k] / fr.AIR_DENSITY:.4f}' for k in ('c_Dx', 'c_Dy', 'c_Dz'))} m²,"
              f" plus translational lift k_h = {quad_params['k_h']:g} (not in the model)")
        print("\n".join(fit_lines))
        if args.nominal_priors:
            print("priors: the estimator's defaults (--nominal-priors: the file carries no [uncertainty])")
        else:
            print("the file's [uncertainty], read by estimate: "
                  + ", ".join(f"{k} = {v:.4g}" for k, v in priors.items()))
        priors = {}
        for item in args.settings:
            name, eq, value = item.partition("=")
            if not eq:
                p.error(f"--set: expected NAME=VALUE, got {item!r}")
            priors[name] = value
        c_d = refit_ukf_drag([flights[n] for n in trains])
        if not args.no_ukf:
            print(f"WindUKF drag refit: c_D = {', '.join(f'{c:.4f}' for c in c_d)} N/(m/s)² "
                  f"(shipped {quad_params['c_Dx']}, {quad_params['c_Dy']}, {quad_params['c_Dz']})")
        print()
        print("| test flight | estimator | RMSE N E D m/s | horiz. | 2σ cover N E D | NEES h (2) | NEES 3-D (3) |")
        print("|---|---|---|---|---|---|---|")
        for name in tests:
            f = flights[name]
            scores = estimate_and_score(workdir / f"{name}.mcap", cal_path, workdir, settings=priors)
            if args.file_only:
                scores |= estimate_and_score(workdir / f"{name}.mcap", None, workdir, " (file only)")
            if not args.no_ukf:
                truth = f.wind_ned()
                for label, cd in (("WindUKF as shipped", None), ("WindUKF, drag refit", c_d)):
                    t, wind, cov = run_wind_ukf(f, cd)
                    scores[label] = metrics(t, wind, cov, f.t, truth, skip=SKIP)
            for label, m in scores.items():
                print(_row(name, label, m), flush=True)
        if args.diagnose:
            print("\nmodel errors at the true airspeed (noise-free force, 0.1 s means; wind errors N / E m/s):")
            for name in tests:
                print("  " + diagnose(read_flight(workdir / f"{name}.mcap"), flights[name], cal, cal.apply(vehicle)))
        print("\ncommand: python scripts/bench_foreign.py " + " ".join(sys.argv[1:] if argv is None else argv))
        print(f"(seed {args.seed}, {args.rate:g} Hz, test flights {args.duration:g} s; first {SKIP:g} s of each "
              "left out; flights described in scripts/bench_foreign.py)")
        for name in tests:
            print(f"  {name}: {specs[name][3]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
