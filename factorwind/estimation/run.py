"""Estimators over one graph: online and fixed-lag (iSAM2 fixed-lag smoother), offline smoothing.

* ``online``: an ``IncrementalFixedLagSmoother`` (iSAM2 inside) gets one
  update per wind-state interval, as soon as the interval's data are in; the
  current wind and its 3×3 marginal covariance are read after every update.
  Per-update cost and memory are bounded by the window (``config.lag``).
* ``fixed-lag``: the same run, reporting each state once it is ``lag``
  seconds old (smoothed by the data of the following ``lag`` seconds).
* ``smooth``: the whole flight in one graph, solved by Gauss–Newton written
  around ``graph.linearize`` (linear cost in the flight's length; GTSAM's own
  optimisers would copy all values into Python on every factor call), with
  the marginal covariance of every wind state.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field

import gtsam
import numpy as np
from gtsam.symbol_shorthand import B, G, S, W

from factors.drag_factor import drag_force_factor, drag_residual, linear_factor, px4_drag_factor
from factors.momentum import NORMAL
from factors.power_factor import freeze_states, operating_states, power_factor, power_model
from factors.wind_process import gauss_markov_factor, random_walk_factor, robust_random_walk_factors, wind_prior
from factorwind.errors import EstimationError
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.measurements import GraphInputs, build_inputs

METHODS = ("online", "fixed-lag", "smooth")

# the chains' symbols, for messages that name what GTSAM calls g0 or s12
CHAIN_NAMES = {"w": "wind", "b": "force bias", "g": "drag scale / quadratic drag", "s": "power gains"}


def graph_error(exc: RuntimeError) -> EstimationError:
    """One-line :class:`EstimationError` for a RuntimeError GTSAM raised while solving.

    GTSAM's IndeterminateLinearSystemException names the key where elimination broke down
    (``Symbol: g0``), which is near the cause, not necessarily at it: a power-gain walk 1e-9
    against a prior σ of 0.2 broke down at a drag-scale variable.  The message says so and
    names the settings that cause it.
    """
    text = str(exc)
    m = re.search(r"Symbol: ([a-zA-Z])(\d+)", text)
    if "Indeterminate" in text:
        where = ""
        if m:
            chain = m.group(1).lower()
            where = f" near the {CHAIN_NAMES.get(chain, 'variable ' + chain)} (state {int(m.group(2))})"
        return EstimationError(
            f"the graph is indeterminate{where}: a state the data and priors do not determine, or a random walk "
            "so small against its prior (a σ ratio of ~1e4 or more) that the system cannot be factored; check the "
            "walks and priors (q_*, accel_bias_*, drag_scale_*, drag_quadratic_*, power_gain_*) and self_calibration")
    first = next((line.strip() for line in text.splitlines() if line.strip()), type(exc).__name__)
    return EstimationError(f"the factor graph could not be solved: {first}")


TOPIC = {"online": "/wind/estimate", "fixed-lag": "/wind/smoothed", "smooth": "/wind/smoothed"}


@dataclass
class WindSeries:
    """Wind estimates: t (K,) s since the flight's t0; wind (K,3) NED m/s; covariance (K,3,3) (m/s)²."""

    method: str
    t: np.ndarray
    wind: np.ndarray
    covariance: np.ndarray
    summary: dict = field(default_factory=dict)
    update_seconds: np.ndarray | None = None

    @property
    def topic(self) -> str:
        return TOPIC[self.method]

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(np.einsum("kii->ki", self.covariance))


class _Builder:
    """Turns the graph inputs into factors and initial values, one wind state at a time.

    Variables: W(k) wind (NED m/s) per interval; with self-calibration B(j)
    force bias (body FRD, N) and S(j) power gains (one per rotor) per
    calibration epoch j, each chain linked by a random walk.
    """

    def __init__(self, inputs: GraphInputs, cfg: EstimatorConfig, vehicle, *, k0: int = 0, t0: float | None = None,
                 chains: tuple[bool, bool, bool] | None = None):
        """``k0``: the global index of the inputs' first state and ``t0`` the time of global state 0 (a
        streaming estimator builds one interval at a time); ``chains``: (force bias, power gain, drag)
        chains on or off regardless of which data this stretch holds."""
        self.inputs, self.cfg, self.vehicle = inputs, cfg, vehicle
        self.k0 = k0
        if chains is None:
            chains = ("force_bias" in cfg.self_calibration and inputs.drag is not None and cfg.drag_model == "linear",
                      "power_gain" in cfg.self_calibration and any(b is not None for b in inputs.power),
                      "drag" in cfg.self_calibration and inputs.drag is not None and cfg.drag_model == "linear")
        self.bias, self.gain, self.drag_params = chains
        self.quad = vehicle.quadratic_drag_coefficient
        # The gains' common mode trades with the vertical wind, so letting it walk lets the
        # vertical estimate drift with it; it keeps its prior (S(0)) but walks only by
        # power_gain_common_walk, while the rotors' differences walk freely.
        n = vehicle.n_rotors
        mean = np.full((n, n), 1.0 / n)
        step = np.sqrt(cfg.calibration_interval)
        cov = (cfg.power_gain_walk * step) ** 2 * (np.eye(n) - mean)
        cov += (cfg.power_gain_common_walk * step) ** 2 * n * mean
        self.gain_walk_noise = gtsam.noiseModel.Gaussian.Covariance(cov)
        t0 = inputs.t_start[0] if t0 is None else t0
        rel = (np.r_[inputs.t_start[0] - inputs.dt, inputs.t_start] - t0) / cfg.calibration_interval
        epoch = np.floor(rel + 1e-9).astype(int)
        self.epoch, self._epoch_before = epoch[1:], int(epoch[0])
        self.n = vehicle.n_rotors

    def key(self, k: int) -> int:
        """The wind variable of local state k."""
        return W(self.k0 + k)

    def epoch_start(self, k: int) -> bool:
        if self.k0 + k == 0:
            return True
        return self.epoch[k] != (self.epoch[k - 1] if k > 0 else self._epoch_before)

    def calibration_variables(self, k: int):
        """Factors, values and keys for the calibration epoch starting at state k."""
        cfg, j, dt = self.cfg, int(self.epoch[k]), self.cfg.calibration_interval
        factors, values = [], []
        if self.bias:
            sig_b = self.vehicle.mass * cfg.accel_bias_sigma
            walk_b = self.vehicle.mass * cfg.accel_bias_walk * np.sqrt(dt)
            # Only the horizontal bias is estimated: the vertical one trades with the vertical wind
            # (and with a thrust-coefficient error), and left free it becomes a knob the solver turns
            # to explain other misfits through the airspeed's magnitude in the quadratic drag.
            # The vertical force error is in the drag residual's σ instead (thrust_sigma_rel).
            pinned = 1e-6
            if j == 0:
                factors.append(wind_prior(B(0), np.zeros(3), np.array([sig_b, sig_b, pinned])))
            else:
                factors.append(gtsam.BetweenFactorVector(B(j - 1), B(j), np.zeros(3),
                                                         gtsam.noiseModel.Diagonal.Sigmas(
                                                             np.array([walk_b, walk_b, pinned]))))
            values.append(B(j))
        if self.drag_params:
            if j == 0:
                mean = np.concatenate([np.ones(3), self.quad])
                sig = np.concatenate([np.full(3, cfg.drag_scale_sigma), np.full(3, cfg.drag_quadratic_sigma)])
                factors.append(wind_prior(G(0), mean, sig))
            else:
                walk = np.concatenate([np.full(3, cfg.drag_scale_walk), np.full(3, cfg.drag_quadratic_walk)])
                factors.append(gtsam.BetweenFactorVector(G(j - 1), G(j), np.zeros(6),
                                                         gtsam.noiseModel.Diagonal.Sigmas(walk * np.sqrt(dt))))
            values.append(G(j))
        if self.gain:
            if j == 0:
                factors.append(wind_prior(S(0), np.ones(self.n), np.full(self.n, cfg.power_gain_sigma)))
            else:
                factors.append(gtsam.BetweenFactorVector(S(j - 1), S(j), np.zeros(self.n), self.gain_walk_noise))
            values.append(S(j))
        return factors, values

    def initial(self, key, previous=None):
        if previous is not None:
            return previous
        chain = gtsam.Symbol(key).chr()
        if chain == ord("g"):
            return np.concatenate([np.ones(3), self.quad])
        return np.ones(self.n) if chain == ord("s") else np.zeros(3)

    def state_factors(self, k: int, reference_wind=None) -> list:
        cfg, inputs, vehicle = self.cfg, self.inputs, self.vehicle
        j = int(self.epoch[k])
        out = []
        block = inputs.power[k]
        if block is not None:
            freeze_states(block, np.zeros(3) if reference_wind is None else reference_wind)
            if self.gain:
                out.append(power_factor(self.key(k), block, gain_key=S(j), n_rotors=self.n))
            else:
                out.append(power_factor(self.key(k), block))
        d = inputs.drag
        if d is not None and d.ok[k]:
            quad = self.quad
            if cfg.drag_model == "linear" and (np.any(quad > 0) or self.drag_params):
                out.append(drag_force_factor(self.key(k), d.A[k], d.b[k], d.R_bn[k], d.velocity[k], quad, d.sigma[k],
                                             bias_key=B(j) if self.bias else None,
                                             params_key=G(j) if self.drag_params else None, force_obs=d.force[k]))
            elif cfg.drag_model == "rbf":
                out.append(linear_factor(self.key(k), -d.R_bn[k].T, d.rbf_airspeed[k] - d.R_bn[k].T @ d.velocity[k],
                                         d.rbf_sigma))
            elif cfg.drag_model == "linear" and self.bias:
                noise = gtsam.noiseModel.Diagonal.Sigmas(d.sigma[k])
                jf = gtsam.JacobianFactor(self.key(k), d.A[k], B(j), np.eye(3), d.b[k], noise)
                zero = gtsam.Values()
                zero.insert(self.key(k), np.zeros(3))
                zero.insert(B(j), np.zeros(3))
                out.append(gtsam.LinearContainerFactor(jf, zero))
            elif cfg.drag_model == "linear":
                out.append(linear_factor(self.key(k), d.A[k], d.b[k], d.sigma[k]))
            elif cfg.drag_model == "px4":
                out.append(px4_drag_factor(self.key(k), d.R_bn[k], d.velocity[k], d.accel_xy[k], vehicle.drag.px4_bcoef,
                                           vehicle.drag.px4_mcoef, vehicle.air_density, d.accel_sigma[k]))
        return out

    def process_factors(self, k: int) -> list:
        cfg, dt = self.cfg, self.inputs.dt
        if cfg.gauss_markov_tau is not None:
            return [gauss_markov_factor(self.key(k - 1), self.key(k), dt, cfg.gauss_markov_tau, cfg.wind_sigma,
                                        cfg.wind_sigma)]
        if cfg.process_huber_k is not None:
            return robust_random_walk_factors(self.key(k - 1), self.key(k), dt, cfg.q_horizontal, cfg.q_vertical,
                                              cfg.process_huber_k)
        return [random_walk_factor(self.key(k - 1), self.key(k), dt, cfg.q_horizontal, cfg.q_vertical)]

    def prior(self):
        return wind_prior(W(0), np.zeros(3), np.full(3, self.cfg.wind_prior_sigma))

    def graph_for(self, k: int, reference_wind=None):
        """(factors, new keys) that state k brings: process/prior, calibration epoch, measurements.

        ``reference_wind`` is where the power samples' operating states are judged.
        """
        factors = [self.prior()] if self.k0 + k == 0 else self.process_factors(k)
        keys = [self.key(k)]
        if self.epoch_start(k):
            cf, ck = self.calibration_variables(k)
            factors += cf
            keys += ck
        factors += self.state_factors(k, reference_wind)
        return factors, keys

    def prior_sigmas(self) -> dict:
        """Prior σ of each calibration chain's first variable, for the observability report."""
        cfg, out = self.cfg, {}
        if self.bias:
            out["force_bias"] = np.array([1.0, 1.0, 0.0]) * self.vehicle.mass * cfg.accel_bias_sigma
        if self.drag_params:
            out["drag_scale"] = np.full(3, cfg.drag_scale_sigma)
            out["drag_quadratic"] = np.full(3, cfg.drag_quadratic_sigma)
        if self.gain:
            out["power_gain"] = np.full(self.n, cfg.power_gain_sigma)
        return out

    def calibration_summary(self, values_at, cov_at, j: int) -> dict:
        """Calibration states at epoch j with σ, prior σ and ``determined`` (σ < half the prior σ).

        The power gains' σ includes ``power_gain_floor`` in quadrature.

        A parameter the data do not determine keeps (about) its prior σ:
        e.g. the drag scale in a hover flight, where it trades with the wind speed.
        """
        entries = {}
        if self.bias:
            entries["force_bias"] = (values_at(B(j)), cov_at(B(j)), "N, body FRD")
        if self.drag_params:
            value, cov = values_at(G(j)), cov_at(G(j))
            entries["drag_scale"] = (value[:3], cov[:3, :3], "1 per body axis: true / file linear drag")
            entries["drag_quadratic"] = (value[3:], cov[3:, 3:], "N s^2/m^2 per body axis (1/2 rho C_D S)")
        if self.gain:
            entries["power_gain"] = (values_at(S(j)), cov_at(S(j)),
                                     "1 per rotor: measured / modelled power (FM_file / FM_true)")
        priors, out = self.prior_sigmas(), {}
        for name, (value, cov, unit) in entries.items():
            sigma = np.sqrt(np.diag(cov))
            if name == "power_gain":  # the power model's systematic error, which no sample count averages away
                sigma = np.hypot(sigma, self.cfg.power_gain_floor)
            prior = priors[name]
            determined = [bool(p > 0 and s < 0.5 * p) for s, p in zip(sigma, prior, strict=True)]
            out[name] = {"value": np.asarray(value).tolist(), "sigma": sigma.tolist(), "prior_sigma": prior.tolist(),
                         "determined": determined, "unit": unit}
        return out


def heading_range_deg(pose) -> float:
    """Range (max − min) of the unwrapped heading ψ over the pose samples, degrees."""
    q = np.asarray(pose.orientation, dtype=float)
    if len(q) == 0:
        return 0.0
    psi = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    return float(np.degrees(np.ptp(np.unwrap(psi))))


def _count_states(inputs: GraphInputs, wind: np.ndarray) -> dict:
    """Power samples per operating state at the final estimate, and the callback failures."""
    used = vrs = windmill = failures = 0
    for k, block in enumerate(inputs.power):
        if block is None:
            continue
        st = operating_states(block, wind[k])
        used += int(np.sum(st == NORMAL))
        vrs += int(np.sum(st == 1))
        windmill += int(np.sum(st == 2))
        failures += block.failures
    return {"power_used": used, "power_vortex_ring": vrs, "power_windmill": windmill,
            "factor_failures": failures}


def new_fixed_lag_smoother(cfg: EstimatorConfig):
    """The online estimators' ``IncrementalFixedLagSmoother`` (iSAM2 inside) with ``cfg``'s settings."""
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(cfg.relinearize_threshold)
    params.relinearizeSkip = cfg.relinearize_skip
    return gtsam.IncrementalFixedLagSmoother(cfg.lag, params)


def online_step(smoother, builder: _Builder, k: int, latest: dict):
    """Add local state k of ``builder`` to ``smoother``; returns the estimate (gtsam.Values) and the new keys.

    ``latest`` maps each chain (its symbol character) to its newest estimate: it starts the new
    variables and judges the power samples' operating states, and is updated here.
    """
    factors, keys = builder.graph_for(k, latest.get(ord("w")))
    graph = gtsam.NonlinearFactorGraph()
    for f in factors:
        graph.add(f)
    values = gtsam.Values()
    stamps = {}
    for key in keys:
        values.insert(key, builder.initial(key, latest.get(gtsam.Symbol(key).chr())))
        stamps[key] = float(builder.inputs.t_start[k])
    smoother.update(graph, values, stamps)
    est = smoother.calculateEstimate()
    for key in keys:
        latest[gtsam.Symbol(key).chr()] = est.atVector(key)
    return est, keys


def _online(builder: _Builder, progress=None, want=("now", "lagged")):
    inputs, cfg = builder.inputs, builder.cfg
    smoother = new_fixed_lag_smoother(cfg)
    K = inputs.n_states
    lag_steps = int(round(cfg.lag * cfg.state_rate)) - 1
    now = np.zeros((K, 3))
    now_cov = np.zeros((K, 3, 3))
    lagged = np.full((K, 3), np.nan)
    lagged_cov = np.full((K, 3, 3), np.nan)
    timings = np.zeros(K)
    latest: dict[int, np.ndarray] = {}
    calib_track: dict[int, np.ndarray] = {}  # last estimate of every calibration variable
    for k in range(K):
        tic = time.perf_counter()
        est, _ = online_step(smoother, builder, k, latest)
        j_cal = int(builder.epoch[k])
        for key in [c(j) for c in (B, G, S) for j in (j_cal - 1, j_cal) if j >= 0]:
            if est.exists(key):
                calib_track[key] = est.atVector(key)
        now[k] = latest[ord("w")]
        if "now" in want:
            now_cov[k] = smoother.marginalCovariance(W(k))
        j = k - lag_steps
        if "lagged" in want and j >= 0 and est.exists(W(j)):
            lagged[j] = est.atVector(W(j))
            lagged_cov[j] = smoother.marginalCovariance(W(j))
        timings[k] = time.perf_counter() - tic
        if progress is not None:
            progress.update(1)
    # the last window's states are smoothed by what data there is
    est = smoother.calculateEstimate()
    for j in range(max(0, K - lag_steps) if "lagged" in want else K, K):
        if est.exists(W(j)):
            lagged[j] = est.atVector(W(j))
            lagged_cov[j] = smoother.marginalCovariance(W(j))
    calib = builder.calibration_summary(est.atVector, smoother.marginalCovariance, int(builder.epoch[-1]))
    return now, now_cov, lagged, lagged_cov, timings, calib, calib_track


def _gauss_newton(graph, values, K, max_iterations, tol, progress):
    error = graph.error(values)
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        delta = graph.linearize(values).optimize()
        step = 1.0
        while True:
            trial = values.retract(delta if step == 1.0 else delta.scale(step))
            trial_error = graph.error(trial)
            if trial_error <= error * (1 + 1e-12) or step < 1e-3:
                break
            step *= 0.5
        values, error = trial, trial_error
        max_step = max(np.max(np.abs(delta.at(W(k)))) for k in range(0, K, max(1, K // 200)))
        if progress is not None:
            progress.update(1)
        if step * max_step < tol:
            break
    return values, iterations


def _smooth(builder: _Builder, progress=None, max_iterations=30, tol=1e-4, max_rounds=5, held=None, start=None,
            pin_gains=False):
    """Gauss–Newton around ``graph.linearize`` over the whole flight, then every marginal.

    The operating-state masks (and, for vertical-only power factors, the
    horizontal wind they use) are judged at the start (zero wind) and again at
    each solution, until they no longer change (at most ``max_rounds`` rounds).
    ``held`` maps calibration keys to the fixed-lag smoother's estimates, which
    start the solve; with ``pin_gains`` the power gains are held there while
    solving (``EstimatorConfig.hold_power_gains``); the marginals still let them vary
    within their prior, so the covariance includes their uncertainty.  A
    whole-flight solve with free gains drifts along the nearly flat
    gain–vertical-wind direction, where a little unmodelled noise decides.
    ``start`` (K, 3): winds to start from and to judge the first masks at (the
    online pass's estimates), which saves most Gauss–Newton rounds.
    """
    inputs = builder.inputs
    K = inputs.n_states
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    for k in range(K):
        factors, keys = builder.graph_for(k, None if start is None else start[k])
        for f in factors:
            graph.add(f)
        for key in keys:
            value = None if held is None else held.get(key)
            if key == W(k) and start is not None:
                value = start[k]
            values.insert(key, builder.initial(key, value))
    solve_graph = graph
    if held and pin_gains:
        solve_graph = gtsam.NonlinearFactorGraph(graph)
        for key, value in held.items():
            if gtsam.Symbol(key).chr() == ord("s") and values.exists(key):
                solve_graph.add(gtsam.PriorFactorVector(key, value, gtsam.noiseModel.Isotropic.Sigma(len(value), 1e-6)))
    iterations = 0
    for _ in range(max_rounds):
        values, n = _gauss_newton(solve_graph, values, K, max_iterations, tol, progress)
        iterations += n
        changed, moved = 0, 0.0
        for k, block in enumerate(inputs.power):
            if block is not None:
                before, ref = block.active.copy(), block.horizontal_ref
                freeze_states(block, values.atVector(W(k)))
                changed += int(np.sum(before != block.active))
                if ref is not None:
                    moved = max(moved, float(np.max(np.abs(block.horizontal_ref - ref))))
        if changed == 0 and moved < 0.01:
            break
    wind = np.array([values.atVector(W(k)) for k in range(K)])
    marginals = gtsam.Marginals(graph.linearize(values), values)
    cov = np.array([marginals.marginalCovariance(W(k)) for k in range(K)])
    calib = builder.calibration_summary(values.atVector, marginals.marginalCovariance, int(builder.epoch[-1]))
    track = {key: values.atVector(key) for key in values.keys() if gtsam.Symbol(key).chr() != ord("w")}
    return wind, cov, iterations, calib, track


def _add_force_consider(series: WindSeries, inputs: GraphInputs, vehicle, cov_force: np.ndarray) -> None:
    """Add a body-frame force error of covariance ``cov_force`` (3×3, N²), one for the whole flight, to the
    wind covariance of every drag interval: through the drag residual it moves the wind by Δw = −J⁻¹ ΔF
    (J = ∂r/∂W at the estimate), alike for every interval, so it does not average out."""
    d = inputs.drag
    quad = vehicle.quadratic_drag_coefficient
    for k in np.flatnonzero(d.ok):
        if not np.all(np.isfinite(series.wind[k])):
            continue
        _, J = drag_residual(series.wind[k], np.zeros(3), d.A[k], d.b[k], d.R_bn[k], d.velocity[k], quad)
        try:
            M = np.linalg.solve(J, np.eye(3))
        except np.linalg.LinAlgError:
            continue
        series.covariance[k] += M @ cov_force @ M.T


def _consider_force_bias(series: WindSeries, inputs: GraphInputs, cfg: EstimatorConfig, vehicle) -> None:
    """Add an unestimated horizontal force bias to the covariance (a consider parameter).

    The bias the ``force_bias`` state would carry (prior σ = M ``accel_bias_sigma``
    per horizontal body axis) is still there when it is not estimated, alike for
    every interval flown at one heading.
    """
    if inputs.drag is None or cfg.drag_model != "linear" or cfg.accel_bias_sigma <= 0:
        return
    sigma_b = vehicle.mass * cfg.accel_bias_sigma
    _add_force_consider(series, inputs, vehicle, np.diag([sigma_b**2, sigma_b**2, 0.0]))
    series.summary["consider_force_bias_sigma"] = sigma_b


def _consider_thrust(series: WindSeries, inputs: GraphInputs, cfg: EstimatorConfig, vehicle) -> None:
    """Drag alone: add the vertical force model's error to the covariance (a consider parameter).

    The drag factors carry ``thrust_sigma_rel`` × weight on their body-z force
    as if it were independent per interval, but a thrust-coefficient error is
    one error for the whole flight, and through the weak vertical drag it moves
    the wind by metres per second.  With power as a source the vertical comes
    from the power factors and this is not added.
    """
    if inputs.drag is None or cfg.drag_model != "linear" or cfg.thrust_sigma_rel <= 0:
        return
    sigma_f = cfg.thrust_sigma_rel * vehicle.weight
    _add_force_consider(series, inputs, vehicle, np.diag([0.0, 0.0, sigma_f**2]))
    series.summary["consider_thrust_sigma"] = sigma_f


def _consider_vertical(series: WindSeries, inputs: GraphInputs, cfg: EstimatorConfig, vehicle) -> None:
    """Add to the vertical variance what the power factors take as known (consider parameters).

    * An unestimated common power gain (σ_g = power_gain_sigma / √n for
      independent rotors) moves the vertical wind by Δw_z = −ΣP / Σ∂P/∂w_z · Δg,
      alike for every sample of an interval, so it does not average out.
    * Vertical-only power factors take the horizontal wind as known; its
      uncertainty Σ_h moves the vertical by Δw_z = −(Σ∂P/∂w_h / Σ∂P/∂w_z) Δw_h.
    Both are added to the interval's vertical variance.
    """
    # estimated gains still carry the power model's systematic error in their common mode
    sigma_g = cfg.power_gain_sigma / np.sqrt(vehicle.n_rotors) if "power_gain" not in cfg.self_calibration \
        else cfg.power_gain_floor
    for k, block in enumerate(inputs.power):
        if block is None or not np.all(np.isfinite(series.wind[k])):
            continue
        vertical_only = not block.horizontal
        block.horizontal = True  # the full Jacobian, at the estimate
        try:
            p, J, state = power_model(block, series.wind[k])
        finally:
            block.horizontal = not vertical_only
        used = state == NORMAL
        slope = float(np.sum(J[used, 2]))
        if not used.any() or abs(slope) < 1e-9:
            continue
        extra = (float(np.sum(p[used])) / slope * sigma_g) ** 2
        if vertical_only:
            a = -np.sum(J[used, :2], axis=0) / slope
            extra += float(a @ series.covariance[k, :2, :2] @ a)
        series.covariance[k, 2, 2] += extra
    series.summary["consider_common_gain_sigma"] = sigma_g


def estimate(flight, *, method: str = "online", config: EstimatorConfig | None = None, vehicle=None,
             calibration=None, progress: bool = False) -> list[WindSeries]:
    """Estimate the wind of ``flight``; returns the series for ``method``.

    ``online`` also returns nothing else; ``fixed-lag`` returns the lagged
    series; ``smooth`` the smoothed one.  The flight's vehicle attachment is
    used unless ``vehicle`` is given.  Raises :class:`EstimationError` (one
    line naming the flight and topic) when the data cannot serve the sources.
    """
    if method not in METHODS:
        raise EstimationError(f"method: expected one of {list(METHODS)}, got {method!r}")
    cfg = config or EstimatorConfig()
    skipped = None
    if "force_bias" in cfg.self_calibration and cfg.force_bias_min_heading_range:
        spread = heading_range_deg(flight.pose)
        if spread < cfg.force_bias_min_heading_range:
            # a body-fixed force and a steady wind look alike unless the body turns; estimated anyway,
            # the bias is pushed around by model errors (0.4 against 0.14 m/s east on the simulated survey)
            cfg = cfg.with_(self_calibration=tuple(c for c in cfg.self_calibration if c != "force_bias"))
            skipped = (f"force bias not estimated: the heading spans only {spread:.0f} deg "
                       f"(< {cfg.force_bias_min_heading_range:.0f}); without turning, a body-fixed force "
                       "looks like the wind")
    vehicle = vehicle or flight.vehicle
    if vehicle is None:
        raise EstimationError(f"{flight.path}: no vehicle.toml attachment; pass a vehicle file (--vehicle)")
    if calibration is not None:
        vehicle = calibration.apply(vehicle)
    tic = time.perf_counter()
    inputs = build_inputs(flight, vehicle, cfg, causal=(method != "smooth"), calibration=calibration)
    prep = time.perf_counter() - tic
    bar = None
    if progress:
        from tqdm import tqdm

        total = inputs.n_states if method != "smooth" else None
        bar = tqdm(total=total, desc=f"estimate ({method})", unit=" states" if total else " iter",
                   leave=False, dynamic_ncols=True)
    try:
        tic = time.perf_counter()
        builder = _Builder(inputs, cfg, vehicle)
        if method == "smooth":
            # a causal pass first: its estimates start the smoother (and hold the power gains)
            online = _online(_Builder(build_inputs(flight, vehicle, cfg, causal=True, calibration=calibration),
                                      cfg, vehicle), want=())
            start = online[0] if np.all(np.isfinite(online[0])) else None
            held, gain_pass = online[-1], None
            pin = builder.gain and cfg.hold_power_gains
            if pin and cfg.gain_pass_cutoff is not None:
                # the gains from a whole-flight pass at a narrower ESC low-pass (free gains are biased by the
                # rotor-speed noise the filter passes); held there below, where the wind has the full bandwidth
                cfg1 = cfg.with_(esc_cutoff=cfg.gain_pass_cutoff, hold_power_gains=False)
                inputs1 = build_inputs(flight, vehicle, cfg1, causal=False, calibration=calibration)
                _, _, n1, calib1, track = _smooth(_Builder(inputs1, cfg1, vehicle), bar, held=held, start=start)
                held = {**held, **track}
                gain_pass = {"esc_cutoff": cfg1.esc_cutoff, "iterations": n1, "power_gain": calib1["power_gain"]}
            wind, cov, iterations, calib, _ = _smooth(builder, bar, held=held, start=start, pin_gains=pin)
            series = WindSeries(method, inputs.t_mid, wind, cov)
            series.summary["iterations"] = iterations
            if gain_pass is not None:
                calib["power_gain"] = gain_pass.pop("power_gain")  # the values held, with the σ of their pass
                series.summary["gain_pass"] = gain_pass
        else:
            want = ("now",) if method == "online" else ("lagged",)
            now, now_cov, lagged, lagged_cov, timings, calib, _ = _online(builder, bar, want)
            if method == "online":
                # stamped at the time the state stands for (its interval's middle, like PX4's
                # timestamp_sample); it exists `latency_seconds` later (summary)
                series = WindSeries(method, inputs.t_mid, now, now_cov, update_seconds=timings)
                series.summary["latency_seconds"] = 0.5 * inputs.dt + inputs.power_delay
            else:
                series = WindSeries(method, inputs.t_mid, lagged, lagged_cov, update_seconds=timings)
        solve = time.perf_counter() - tic
        series.summary["calibration"] = calib
        if "force_bias" not in cfg.self_calibration:
            _consider_force_bias(series, inputs, cfg, vehicle)
        if "power" in cfg.sources:
            _consider_vertical(series, inputs, cfg, vehicle)
        else:
            _consider_thrust(series, inputs, cfg, vehicle)
    except RuntimeError as exc:  # GTSAM's C++ exceptions arrive as RuntimeError; the considers are numpy only
        raise graph_error(exc) from None
    finally:
        if bar is not None:
            bar.close()
    duration = float(inputs.t_end[-1] - inputs.t_start[0])
    series.summary.update(inputs.counts)
    series.summary.update(_count_states(inputs, series.wind if method != "online" else now))
    if skipped:
        series.summary["notes"] = [skipped]
    series.summary.update({
        "method": method,
        "sources": list(cfg.sources),
        "states": inputs.n_states,
        "flight_seconds": duration,
        "prepare_seconds": prep,
        "solve_seconds": solve,
        "real_time_factor": duration / max(prep + solve, 1e-9),
    })
    if not np.all(np.isfinite(series.wind)):
        raise EstimationError("the estimate contains non-finite values; the data do not determine the wind")
    series.inputs = inputs
    return series
