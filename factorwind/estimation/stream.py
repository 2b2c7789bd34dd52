"""Online wind estimation from samples pushed as they arrive (iSAM2 fixed-lag smoother).

    est = OnlineEstimator(vehicle, EstimatorConfig(noise=...), calibration=cal)
    est.addas_pose(t, position, velocity, orientation)       # any order, any chunk size
    est.add_esc(t, rotor_speed, current)
    est.add_imu(t, accel, gyro)
    for e in est.update():                                 # every interval whose data are complete
        e.t, e.wind, e.covariance                          # s, NED m/s (3,), (m/s)² (3, 3)

The same graph, factors and settings as :func:`factorwind.estimation.estimate`
with ``method="online"``, added to one persistent ``IncrementalFixedLagSmoother``,
so per-update cost and memory stay bounded however long the flight.  Each ESC
sample passes the causal ESC filters once, their state carried from one update
to the next (:mod:`.stream_power`), as the whole flight's causal filter passes
it; the drag inputs (unfiltered) come from the interval's own samples and what
brackets them.  Every interval whose data are complete is built in one go and
then goes into the smoother one state at a time; only the newest wind's
marginal covariance is computed.  An estimate is stamped at the middle of its
interval and exists once the streams have passed the interval's end plus the
ESC filter's delay (``latency`` s).  Differences from the batch call: the
force-bias state follows the configuration (a recorded flight drops it when
the heading spans < 90°, which a stream cannot know in advance), and the ESC
filters' sample rate is fixed by the first samples.  Times are seconds on any
common clock.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from factorwind.errors import EstimationError
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.drag_inputs import build_drag
from factorwind.estimation.drag_models import DRAG_MODELS
from factorwind.estimation.graph import Chains, GraphBuilder
from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.model_uncertainty import all_considers
from factorwind.estimation.online import new_fixed_lag_smoother, online_step
from factorwind.estimation.power_inputs import power_filter_delay
from factorwind.estimation.solver_errors import graph_error
from factorwind.estimation.stream_buffer import Buffer, append, as_esc, as_imu, as_pose, bracketing, trim
from factorwind.estimation.stream_power import PowerStream
from factorwind.estimation.symbols import WIND, Chain
from factorwind.flightlog.flight import Flight

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from factorwind.calibration.model import Calibration
    from factorwind.vehicle import Vehicle


class Estimate(NamedTuple):
    """One online estimate: ``t`` (s, the interval's middle), ``wind`` (3,) NED m/s, ``covariance`` (3, 3)."""

    t: float
    wind: np.ndarray
    covariance: np.ndarray


class OnlineEstimator:
    """Push IMU, ESC and pose samples; pull the wind and its 3×3 covariance after every update.

    ``vehicle``: a :class:`~factorwind.vehicle.Vehicle`; ``config``: an
    :class:`EstimatorConfig` (its ``noise`` should be the sensors'); ``calibration``:
    a :class:`~factorwind.calibration.Calibration` (applied to the vehicle as
    ``estimate`` does); ``history`` (s): how long samples are held (at least 1 s: an interval waits for
    the ESC filter's delay and interpolates across its edges).
    """

    def __init__(self, vehicle: Vehicle, config: EstimatorConfig | None = None,
                 calibration: Calibration | None = None, *, history: float = 1.5) -> None:
        cfg = config or EstimatorConfig()
        if not DRAG_MODELS[cfg.drag.model].online:
            online = [name for name, m in DRAG_MODELS.items() if m.online]
            raise EstimationError(f"OnlineEstimator: drag model {cfg.drag.model!r} is not supported online; use "
                                  f"{' or '.join(online)}")
        if not history >= 1.0:
            raise EstimationError(f"OnlineEstimator: history: expected at least 1 s, got {history!r}")
        self.vehicle = calibration.apply(vehicle) if calibration is not None else vehicle
        self.cfg, self.calibration, self.history = cfg, calibration, float(history)
        self.dt = 1.0 / cfg.state_rate
        self.n_rotors = self.vehicle.n_rotors
        self._power, self._drag = "power" in cfg.sources, "drag" in cfg.sources
        self._chains = Chains.for_config(cfg, has_power=self._power, has_drag=self._drag)
        self._buf = Buffer()
        self._smoother = new_fixed_lag_smoother(cfg.solver)
        self._latest: dict[Chain, np.ndarray] = {}
        self._t0: float | None = None
        self._k = 0
        self._undelivered: list[Estimate] = []
        self._power_stream: PowerStream | None = None
        self._period: float | None = None  # the ESC period the power filters were designed for
        self._held: np.ndarray | None = None  # the considered covariance of the last interval estimated
        self.latest: Estimate | None = None

    # -- input -------------------------------------------------------------------------------------

    def add_imu(self, t: ArrayLike, accel: ArrayLike, gyro: ArrayLike) -> None:
        """IMU samples: ``t`` (N,) s, ``accel`` (N, 3) m/s² specific force and ``gyro`` (N, 3) rad/s, body FRD."""
        append(self._buf, "imu", t, self.n_rotors, accel=accel, gyro=gyro)

    def add_esc(self, t: ArrayLike, rotor_speed: ArrayLike, current: ArrayLike) -> None:
        """ESC samples: ``t`` (N,) s, ``rotor_speed`` (N, n) rad/s, ``current`` (N, n) A, the vehicle's rotor order."""
        append(self._buf, "esc", t, self.n_rotors, rotor_speed=rotor_speed, current=current)

    def add_pose(self, t: ArrayLike, position: ArrayLike, velocity: ArrayLike, orientation: ArrayLike,
                 angular_velocity: ArrayLike | None = None) -> None:
        """Pose samples: ``t`` (N,) s, ``position`` and ``velocity`` (N, 3) NED m, m/s, ``orientation`` (N, 4)
        quaternion [w, x, y, z] body → NED, optionally ``angular_velocity`` (N, 3) body rad/s (else the
        gyro's is used); give it always or never."""
        extra = {} if angular_velocity is None else {"angular_velocity": angular_velocity}
        append(self._buf, "pose", t, self.n_rotors, position=position, velocity=velocity, orientation=orientation,
               **extra)

    # -- estimation --------------------------------------------------------------------------------

    def _esc_period(self) -> float:
        if self._period is not None:
            return self._period
        if self._buf.count.get("esc", 0) <= 2:
            return 0.0
        return float(np.median(np.diff(self._buf["esc"]["t"])))

    def _power_delay(self, period: float) -> float:
        fs = 1.0 / period if period > 0 else np.inf
        return power_filter_delay(self.cfg.power.esc_cutoff, fs) if self._power else 0.0

    @property
    def latency(self) -> float:
        """s from an estimate's stamp to the data it needs: half an interval plus the ESC filter's delay."""
        return 0.5 * self.dt + self._power_delay(self._esc_period())

    def waiting_for(self) -> dict[str, float]:
        """Stream → the time (s) its newest sample must pass before the next interval can be estimated (the
        samples can wait with the caller until then); empty before the first pose and ESC samples."""
        if self._t0 is None:
            return {}
        period = self._esc_period()
        delay = self._power_delay(period)
        end = self._t0 + (self._k + 1) * self.dt
        need = {"pose": end + delay, "esc": end + delay + period}
        if self._drag:
            need["imu"] = np.nextafter(end, -np.inf)  # the IMU to the end itself
        return need

    def _needed(self) -> tuple[str, ...]:
        return ("pose", "esc") + (("imu",) if self._drag else ())

    def update(self) -> list[Estimate]:
        """Estimate every interval whose data are complete; returns their estimates in time order.

        If an interval cannot be estimated (:class:`EstimationError`: the graph cannot be solved, naming
        the chain, or the data cannot serve the sources), the estimates completed before the failure are
        returned by the next call, and the next call tries the failed interval again.
        """
        need = self._needed()
        out, self._undelivered = self._undelivered, []
        if any(self._buf.count.get(s, 0) < 2 for s in need):
            return out
        if self._t0 is None:
            self._t0 = max(self._buf.first["pose"], self._buf.first["esc"])
        m = self._ready()
        if m == 0:
            return out
        done: list[Estimate] = []
        try:
            self._steps(m, done)
        except RuntimeError as exc:  # GTSAM's C++ exceptions arrive as RuntimeError
            self._undelivered = out + done
            raise graph_error(exc) from None
        except EstimationError:
            self._undelivered = out + done
            raise
        return out + done

    def _ready(self) -> int:
        """How many intervals from the next one on have all their data: the first pose and ESC samples past
        an interval's end plus the ESC filter's delay (and one ESC period), the IMU to its end."""
        period = self._esc_period()
        delay = self._power_delay(period)
        assert self._t0 is not None
        b = self._buf
        m = 0
        while True:
            end = self._t0 + (self._k + m + 1) * self.dt
            if (b.last["pose"] <= end + delay or b.last["esc"] <= end + delay + period
                    or (self._drag and b.last["imu"] < end)):
                return m
            m += 1

    def _steps(self, m: int, done: list[Estimate]) -> None:
        """Intervals k … k+m−1 (k the next one): their inputs built at once, then one iSAM2 update each;
        the estimates finished are appended to ``done`` even when a later one fails."""
        cfg, k = self.cfg, self._k
        inputs = self._inputs(m)
        builder = GraphBuilder(inputs, cfg, self.vehicle, k0=k, t0=self._t0, chains=self._chains)
        wind, cov = np.zeros((m, 3)), np.zeros((m, 3, 3))
        j = 0
        try:
            for j in range(m):
                online_step(self._smoother, builder, j, self._latest)
                wind[j] = self._latest[WIND]
                # the newest wind's marginal only: the one an estimate reports
                cov[j] = self._smoother.marginalCovariance(WIND.key(k + j))
            j = m
        finally:
            if j > 0:
                part = inputs if j == m else first_intervals(inputs, j)
                full, _, _ = all_considers(wind[:j], cov[:j], part, cfg, self.vehicle,
                                           calibrated=self.calibration is not None,
                                           force_bias_estimated=self._chains.force_bias, held=self._held)
                self._held = full[j - 1] - cov[j - 1]
                done += [Estimate(float(part.t_mid[i]), wind[i].copy(), full[i]) for i in range(j)]
                self.latest = done[-1]
                self._k += j
                self._forget()

    def _inputs(self, m: int) -> GraphInputs:
        """The graph inputs of the next ``m`` intervals, binned as the whole stream's grid bins them."""
        assert self._t0 is not None
        if self._period is None:  # the power filters are designed for it: fixed from the first interval on
            self._period = self._esc_period()
        t0, dt, k = self._t0, self.dt, self._k
        start, end = t0 + k * dt, t0 + (k + m) * dt
        inputs = GraphInputs(t_start=t0 + dt * np.arange(k, k + m), dt=dt, origin=(t0, k, False))
        inputs.power = [None] * m
        if self._power:
            stream = self._filter_esc(end)
            inputs.power_delay = stream.delay
            inputs.power, inputs.counts.power_samples, inputs.counts.power_invalid = stream.blocks(t0, dt, k, m)
        if self._drag:
            # unfiltered: the interval's own IMU samples and what brackets them give the whole stream's values
            window = Flight(path=Path("online stream"))
            window.pose = as_pose(bracketing(self._buf["pose"], start, end))
            window.esc = as_esc(bracketing(self._buf["esc"], start, end))
            imu = bracketing(self._buf["imu"], start, end)
            window.imu = as_imu(imu)
            build_drag(inputs, window, self.vehicle, self.cfg, self.calibration)
        return inputs

    def _filter_esc(self, end: float) -> PowerStream:
        """Run the ESC samples the intervals up to ``end`` (s) need through the carried filters."""
        if self._power_stream is None:
            period = self._esc_period()
            self._power_stream = PowerStream(self.vehicle, self.cfg, self.calibration, period,
                                             self._power_delay(period))
        ps, esc = self._power_stream, self._buf["esc"]
        t = esc["t"]
        a = int(np.searchsorted(t, ps.last, side="right"))
        b = int(np.searchsorted(t, end + ps.delay, side="left"))  # filtered samples at t − delay < end
        if b > a:
            pose = as_pose(bracketing(self._buf["pose"], t[a], t[b - 1]))
            gyro = pose.angular_velocity is None and "imu" in self._buf  # the body rate from the gyro
            imu = bracketing(self._buf["imu"], t[a], t[b - 1]) if gyro else None
            ps.add(t[a:b], esc["rotor_speed"][a:b], esc["current"][a:b], pose, None if imu is None else as_imu(imu))
        return ps

    def _forget(self) -> None:
        """Drop what the intervals estimated no longer need: samples older than ``history`` s before the next
        interval (two of each stream kept), and the filtered ESC samples of those intervals."""
        assert self._t0 is not None
        since = self._t0 + self._k * self.dt - self.history
        trim(self._buf, since)
        if self._power_stream is not None:
            self._power_stream.drop(self._t0, self.dt, self._k)


def first_intervals(inputs: GraphInputs, j: int) -> GraphInputs:
    """The first ``j`` intervals of ``inputs``."""
    d = inputs.drag
    if d is not None:
        m = inputs.n_states
        d = dataclasses.replace(d, **{f.name: v[:j] for f in dataclasses.fields(d)
                                      if f.name != "rbf_sigma" and isinstance(v := getattr(d, f.name), np.ndarray)
                                      and v.shape[:1] == (m,)})
    return dataclasses.replace(inputs, t_start=inputs.t_start[:j], power=inputs.power[:j], drag=d)
