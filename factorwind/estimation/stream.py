"""Online wind estimation from samples pushed as they arrive (iSAM2 fixed-lag smoother).

    est = OnlineEstimator(vehicle, EstimatorConfig(noise=...), calibration=cal)
    est.add_pose(t, position, velocity, orientation)       # any order, any chunk size
    est.add_esc(t, rotor_speed, current)
    est.add_imu(t, accel, gyro)
    for e in est.update():                                 # every interval whose data are complete
        e.t, e.wind, e.covariance                          # s, NED m/s (3,), (m/s)² (3, 3)

The same graph, factors and settings as :func:`factorwind.estimation.estimate`
with ``method="online"``: each wind-state interval is built from a window of
the last ``history`` seconds of samples (enough for the causal ESC filter to
forget where the window starts) and added to one persistent
``IncrementalFixedLagSmoother``, so per-update cost and memory stay bounded
however long the flight.  An estimate is stamped at the middle of its
interval and exists once the streams have passed the interval's end plus the
ESC filter's delay (``latency`` s).  Differences from the batch call: the
force-bias state follows the configuration (a recorded flight drops it when
the heading spans < 90°, which a stream cannot know in advance), and gaps are
seen only within the window.  Times are seconds on any common clock.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from factorwind.errors import EstimationError
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.drag_models import DRAG_MODELS
from factorwind.estimation.graph import Chains, GraphBuilder
from factorwind.estimation.measurements import build_inputs, power_filter_delay
from factorwind.estimation.model_uncertainty import all_considers
from factorwind.estimation.online import new_fixed_lag_smoother, online_step
from factorwind.estimation.solver_errors import graph_error
from factorwind.estimation.symbols import WIND, Chain
from factorwind.flightlog.flight import Esc, Flight, Imu, Pose

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from factorwind.calibration.model import Calibration
    from factorwind.vehicle import Vehicle


class Estimate(NamedTuple):
    """One online estimate: ``t`` (s, the interval's middle), ``wind`` (3,) NED m/s, ``covariance`` (3, 3)."""

    t: float
    wind: np.ndarray
    covariance: np.ndarray


_FIELDS = {
    "imu": (("accel", 3), ("gyro", 3)),
    "esc": (("rotor_speed", None), ("current", None)),
    "pose": (("position", 3), ("velocity", 3), ("orientation", 4)),
}


class OnlineEstimator:
    """Push IMU, ESC and pose samples; pull the wind and its 3×3 covariance after every update.

    ``vehicle``: a :class:`~factorwind.vehicle.Vehicle`; ``config``: an
    :class:`EstimatorConfig` (its ``noise`` should be the sensors'); ``calibration``:
    a :class:`~factorwind.calibration.Calibration` (applied to the vehicle as
    ``estimate`` does); ``history`` (s): the window each interval is built from.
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
        self._buf: dict[str, dict[str, np.ndarray]] = {}
        self._smoother = new_fixed_lag_smoother(cfg.solver)
        self._latest: dict[Chain, np.ndarray] = {}
        self._t0: float | None = None
        self._k = 0
        self._undelivered: list[Estimate] = []
        self.latest: Estimate | None = None

    # -- input -------------------------------------------------------------------------------------

    def add_imu(self, t: ArrayLike, accel: ArrayLike, gyro: ArrayLike) -> None:
        """IMU samples: ``t`` (N,) s, ``accel`` (N, 3) m/s² specific force and ``gyro`` (N, 3) rad/s, body FRD."""
        self._add("imu", t, accel=accel, gyro=gyro)

    def add_esc(self, t: ArrayLike, rotor_speed: ArrayLike, current: ArrayLike) -> None:
        """ESC samples: ``t`` (N,) s, ``rotor_speed`` (N, n) rad/s, ``current`` (N, n) A, the vehicle's rotor order."""
        self._add("esc", t, rotor_speed=rotor_speed, current=current)

    def add_pose(self, t: ArrayLike, position: ArrayLike, velocity: ArrayLike, orientation: ArrayLike,
                 angular_velocity: ArrayLike | None = None) -> None:
        """Pose samples: ``t`` (N,) s, ``position`` and ``velocity`` (N, 3) NED m, m/s, ``orientation`` (N, 4)
        quaternion [w, x, y, z] body → NED, optionally ``angular_velocity`` (N, 3) body rad/s (else the
        gyro's is used); give it always or never."""
        extra = {} if angular_velocity is None else {"angular_velocity": angular_velocity}
        self._add("pose", t, position=position, velocity=velocity, orientation=orientation, **extra)

    def _add(self, stream: str, t, **fields) -> None:
        where = f"OnlineEstimator.add_{stream}"
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1 or len(t) == 0:
            raise EstimationError(f"{where}: t: expected a non-empty (N,) array of seconds, got shape {t.shape}")
        arrays = {}
        spec = _FIELDS[stream] + ((("angular_velocity", 3),) if "angular_velocity" in fields else ())
        old = self._buf.get(stream)
        if old is not None and set(old) != {"t", *(name for name, _ in spec)}:
            raise EstimationError(f"{where}: angular_velocity: given in some calls and not in others")
        for name, width in spec:
            width = self.n_rotors if width is None else width
            try:
                a = np.asarray(fields[name], dtype=float).reshape(len(t), -1)
            except ValueError:
                a = None
            if a is None or a.shape != (len(t), width):
                shape = np.shape(fields[name])
                raise EstimationError(f"{where}: {name}: expected shape ({len(t)}, {width}), got {shape}")
            arrays[name] = a
        for name, a in {"t": t[:, None], **arrays}.items():
            bad = ~np.all(np.isfinite(a), axis=1)
            if bad.any():
                raise EstimationError(f"{where}: {name}: sample {int(np.argmax(bad))} is not finite")
        if "orientation" in arrays:
            norm = np.linalg.norm(arrays["orientation"], axis=1)
            bad = np.abs(norm - 1.0) > 1e-3
            if bad.any():
                i = int(np.argmax(bad))
                raise EstimationError(f"{where}: orientation: sample {i} has norm {norm[i]:.4g}; expected a unit "
                                      "quaternion [w, x, y, z]")
        last = old["t"][-1] if old is not None else -np.inf
        steps = np.diff(np.r_[last, t])
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0))
            raise EstimationError(f"{where}: t: sample {i} ({t[i]:.6f} s) is not after the previous one "
                                  f"({(last if i == 0 else t[i - 1]):.6f} s); samples must arrive in time order")
        if old is None:
            self._buf[stream] = {"t": t, **arrays}
        else:
            self._buf[stream] = {k: np.concatenate([old[k], v]) for k, v in {"t": t, **arrays}.items()}

    # -- estimation --------------------------------------------------------------------------------

    def _esc_period(self) -> float:
        esc = self._buf.get("esc")
        return float(np.median(np.diff(esc["t"]))) if esc is not None and len(esc["t"]) > 2 else 0.0

    def _power_delay(self, period: float) -> float:
        fs = 1.0 / period if period > 0 else np.inf
        return power_filter_delay(self.cfg.power.esc_cutoff, fs) if self._power else 0.0

    @property
    def latency(self) -> float:
        """s from an estimate's stamp to the data it needs: half an interval plus the ESC filter's delay."""
        return 0.5 * self.dt + self._power_delay(self._esc_period())

    def _needed(self) -> tuple[str, ...]:
        return ("pose", "esc") + (("imu",) if self._drag else ())

    def update(self) -> list[Estimate]:
        """Estimate every interval whose data are complete; returns their estimates in time order.

        If an interval cannot be estimated (:class:`EstimationError`: the graph cannot be solved, naming
        the chain, or its window's data cannot serve the sources), the estimates completed before the
        failure are returned by the next call.
        """
        need = self._needed()
        out, self._undelivered = self._undelivered, []
        if any(s not in self._buf or len(self._buf[s]["t"]) < 2 for s in need):
            return out
        if self._t0 is None:
            self._t0 = max(self._buf["pose"]["t"][0], self._buf["esc"]["t"][0])
        period = self._esc_period()
        delay = self._power_delay(period)
        while True:
            start = self._t0 + self._k * self.dt
            end = start + self.dt
            if (self._buf["pose"]["t"][-1] <= end + delay or self._buf["esc"]["t"][-1] <= end + delay + period
                    or (self._drag and self._buf["imu"]["t"][-1] < end)):
                break
            try:
                out.append(self._step(start))
            except RuntimeError as exc:  # GTSAM's C++ exceptions arrive as RuntimeError
                self._undelivered = out
                raise graph_error(exc) from None
            except EstimationError:
                self._undelivered = out
                raise
            self._k += 1
            self._trim(start + self.dt - self.history)
        return out

    def _window(self, since: float) -> Flight:
        def part(stream):
            b = self._buf.get(stream)
            if b is None:
                return None
            keep = b["t"] >= since
            return {k: v[keep] for k, v in b.items()}

        f = Flight(path=Path("online stream"))
        if (p := part("pose")) is not None:
            f.pose = Pose(p["t"], position=p["position"], velocity=p["velocity"], orientation=p["orientation"],
                          angular_velocity=p.get("angular_velocity"))
        if (e := part("esc")) is not None:
            f.esc = Esc(e["t"], rotor_speed=e["rotor_speed"], current=e["current"])
        if (i := part("imu")) is not None:
            f.imu = Imu(i["t"], accel=i["accel"], gyro=i["gyro"])
        return f

    def _step(self, start: float) -> Estimate:
        cfg, k = self.cfg, self._k
        window = self._window(start - self.history)
        inputs = build_inputs(window, self.vehicle, cfg, causal=True, calibration=self.calibration,
                              grid=(start, 1))
        builder = GraphBuilder(inputs, cfg, self.vehicle, k0=k, t0=self._t0, chains=self._chains)
        est, _ = online_step(self._smoother, builder, 0, self._latest)
        wind = est.atVector(WIND.key(k))[None, :]
        cov, _, _ = all_considers(wind, self._smoother.marginalCovariance(WIND.key(k))[None, :, :], inputs, cfg,
                                  self.vehicle, calibrated=self.calibration is not None,
                                  force_bias_estimated=self._chains.force_bias)
        self.latest = Estimate(float(inputs.t_mid[0]), wind[0].copy(), cov[0].copy())
        return self.latest

    def _trim(self, since: float) -> None:
        for stream, b in self._buf.items():
            keep = b["t"] >= since
            keep[-2:] = True  # interpolation needs a sample on each side
            if not keep.all():
                self._buf[stream] = {k: v[keep] for k, v in b.items()}
