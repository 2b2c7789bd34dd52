"""Wind fields: anything with ``at(t, position_ned) -> wind_ned``.

Protocol (:class:`WindField`): ``at(t, position_ned)`` takes times ``t`` (N,)
in s and positions (N, 3) NED in m and returns the wind, the velocity of the
air, (N, 3) NED in m/s.  A field whose ``uniform`` attribute is True does not
depend on the position; the simulator then evaluates it once over the whole
time grid instead of once per step.  Every random field takes a seed and is
a pure function of it.

Height is ``h = −z`` (NED down), with the NED origin on the ground.

Fields here: :class:`ConstantWind`; :class:`ScheduledWind` (steps, ramps,
held segments with smooth transitions); :class:`SineWind` (a swinging wind,
as a wind tunnel's modulated fans give); :class:`DrydenTurbulence`
(MIL-F-8785C spectra, shaped noise); :class:`CompositeWind` (a sum); and the
spatially varying :class:`ShearLayer`, :class:`Downburst` and
:class:`LambOseenVortex`, smooth in space, for wind mapping.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.signal import cont2discrete, lfilter

from factorwind.sim import schedule


@runtime_checkable
class WindField(Protocol):
    """The wind-field protocol: ``at(t (N,), position_ned (N, 3)) -> wind_ned (N, 3)``, m/s."""

    def at(self, t, position_ned) -> np.ndarray: ...


def _horizontal_unit(direction) -> np.ndarray:
    d = np.asarray(direction, dtype=float)[:2]
    norm = np.hypot(*d)
    if norm == 0:
        raise ValueError("a wind direction needs a non-zero horizontal part")
    return np.array([d[0] / norm, d[1] / norm, 0.0])


def _n(t) -> int:
    return np.asarray(t, dtype=float).reshape(-1).shape[0]


class ConstantWind:
    """The same wind everywhere, always: ``wind_ned`` (3,) m/s."""

    uniform = True

    def __init__(self, wind_ned):
        self.wind = np.asarray(wind_ned, dtype=float).reshape(3)

    def at(self, t, position_ned=None):
        return np.tile(self.wind, (_n(t), 1))


class ScheduledWind:
    """Uniform wind following a schedule (see :mod:`factorwind.sim.schedule`).

    ``times`` (K,) s, ``winds`` (K, 3) NED m/s, ``ramps`` (K,) or scalar s:
    the wind is ``winds[0]`` until ``times[1]``, then moves to ``winds[i]``
    over ``ramps[i]`` seconds from ``times[i]``.  ``ramps = 0`` gives sharp
    steps; ``shape="linear"`` straight ramps, ``"smooth"`` smoothstep ones.
    """

    uniform = True

    def __init__(self, times, winds, ramps=0.0, shape="smooth"):
        self.times, self.winds, self.ramps = schedule.check_knots(times, winds, ramps, shape)
        if self.winds.shape[1] != 3:
            raise ValueError("ScheduledWind needs winds of shape (K, 3)")
        self.shape = shape

    def at(self, t, position_ned=None):
        t = np.asarray(t, dtype=float).reshape(-1)
        return schedule.evaluate(t, self.times, self.winds, self.ramps, self.shape)


class SineWind:
    """A swinging uniform wind: ``mean + amplitude sin(frequency t + phase)``.

    ``mean``, ``amplitude`` (3,) NED m/s; ``frequency`` rad/s; ``phase`` rad.
    """

    uniform = True

    def __init__(self, mean, amplitude, frequency, phase=0.0):
        self.mean = np.asarray(mean, dtype=float).reshape(3)
        self.amplitude = np.asarray(amplitude, dtype=float).reshape(3)
        self.frequency, self.phase = float(frequency), float(phase)

    def at(self, t, position_ned=None):
        t = np.asarray(t, dtype=float).reshape(-1)
        return self.mean + np.sin(self.frequency * t + self.phase)[:, None] * self.amplitude


class CompositeWind:
    """The sum of several fields; uniform when all of them are."""

    def __init__(self, *fields):
        self.fields = fields
        self.uniform = all(getattr(f, "uniform", False) for f in fields)

    def at(self, t, position_ned):
        out = np.zeros((_n(t), 3))
        for f in self.fields:
            out += f.at(t, position_ned)
        return out


def split_uniform(field):
    """(uniform, spatial): the fields of a (possibly nested) :class:`CompositeWind`, by ``uniform``.

    Lets the simulator evaluate the uniform parts once over the whole time
    grid and only the spatially varying ones at every step.
    """
    if isinstance(field, CompositeWind):
        uniform, spatial = [], []
        for f in field.fields:
            u, s = split_uniform(f)
            uniform += u
            spatial += s
        return uniform, spatial
    return ([field], []) if getattr(field, "uniform", False) else ([], [field])


def dryden_low_altitude(height, wind_speed_6m):
    """MIL-F-8785C low-altitude Dryden intensities and scales: (sigma (3,) m/s, length (3,) m).

    With h the height in feet (clamped to the model's 10–1000 ft) and W20 the
    mean wind at 20 ft (6.1 m):  L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    σ_w = 0.1 W20,  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4.  Order (u, v, w):
    along the mean wind, across it, vertical.
    """
    h_ft = min(max(height / 0.3048, 10.0), 1000.0)
    base = 0.177 + 0.000823 * h_ft
    l_w = h_ft * 0.3048
    l_uv = h_ft / base**1.2 * 0.3048
    s_w = 0.1 * wind_speed_6m
    s_uv = s_w / base**0.4
    return np.array([s_uv, s_uv, s_w]), np.array([l_uv, l_uv, l_w])


class DrydenTurbulence:
    """Uniform Dryden turbulence (MIL-F-8785C spectra), shaped white noise, seeded.

    Components in wind axes: ``u`` along the horizontal ``direction`` of the
    mean wind, ``v`` across it (to the right, horizontal), ``w`` down.  With
    ``V`` the speed at which the frozen turbulence passes the vehicle (the
    mean wind speed for a hovering vehicle; at least 0.5 m/s) the spectra
    (one-sided, rad/s) are

        Φ_u(Ω) = σ_u² (2 L_u / πV) / (1 + (L_u Ω / V)²)
        Φ_v(Ω) = σ_v² (L_v / πV) (1 + 3 (L_v Ω / V)²) / (1 + (L_v Ω / V)²)²   (same for w)

    realised by the first-order filter for ``u`` (an exact AR(1) with time
    constant L_u / V) and the zero-order-hold discretisation of the
    second-order Dryden filter ``(1 + √3 (L/V) s) / (1 + (L/V) s)²`` for ``v``
    and ``w``, scaled so each component's stationary standard deviation is
    exactly ``sigma``.  The process is generated on a grid of ``dt`` over
    ``[0, duration]`` (started in its stationary state by a burn-in) and
    interpolated linearly; ``at`` beyond ``duration`` raises ValueError.
    ``seed`` is an int or a numpy Generator; a longer ``duration`` with the
    same seed extends the same realisation.
    """

    uniform = True

    def __init__(
        self, sigma, length_scale, speed, duration, *, direction=(1.0, 0.0), seed=0, dt=0.01
    ):
        self.sigma = np.broadcast_to(np.asarray(sigma, dtype=float), (3,)).copy()
        self.length_scale = np.broadcast_to(np.asarray(length_scale, dtype=float), (3,)).copy()
        if np.any(self.sigma < 0) or np.any(self.length_scale <= 0):
            raise ValueError("Dryden sigma must be >= 0 and length scales > 0")
        self.speed = max(float(speed), 0.5)
        self.duration, self.dt = float(duration), float(dt)
        u = _horizontal_unit(direction)
        self.axes = np.array([u, [-u[1], u[0], 0.0], [0.0, 0.0, 1.0]])  # rows: u, v, w in NED
        # one generator per component: a longer duration extends the same realisation
        rngs = np.random.default_rng(seed).spawn(3)
        n = int(math.ceil(self.duration / self.dt)) + 2
        self.grid = np.arange(n) * self.dt
        components = [self._component(k, n, rngs[k]) for k in range(3)]
        self.values = np.stack(components, axis=1) @ self.axes  # (n, 3) NED

    def _component(self, k, n, rng):
        tau = self.length_scale[k] / self.speed  # s: the filter time constant L / V
        burn = int(math.ceil(10.0 * tau / self.dt))
        noise = rng.standard_normal(n + burn)
        if k == 0:
            phi = math.exp(-self.dt / tau)
            x = lfilter([math.sqrt(1.0 - phi * phi)], [1.0, -phi], noise)
        else:
            num = [math.sqrt(3.0) * tau, 1.0]
            den = [tau * tau, 2.0 * tau, 1.0]
            b, a, _ = cont2discrete((num, den), self.dt, method="zoh")
            b = np.ravel(b)
            # normalise the filter to unit output variance from its impulse response energy
            impulse = np.zeros(int(60.0 * tau / self.dt) + 200)
            impulse[0] = 1.0
            gain = math.sqrt(float(np.sum(lfilter(b, a, impulse) ** 2)))
            x = lfilter(b / gain, a, noise)
        return self.sigma[k] * x[burn:]

    def at(self, t, position_ned=None):
        t = np.asarray(t, dtype=float).reshape(-1)
        if t.size and (t.min() < 0 or t.max() > self.grid[-1]):
            raise ValueError(
                f"DrydenTurbulence was generated for 0..{self.duration} s, asked for t={t.max()}"
            )
        return np.stack([np.interp(t, self.grid, self.values[:, j]) for j in range(3)], axis=1)


def _smooth_ratio(s):
    """(1 − e^{−s}) / s for s ≥ 0, continuous at s = 0 (where it is 1), to 5e-13 relative."""
    s = np.maximum(s, 1e-12)
    return -np.expm1(-s) / s


class ShearLayer:
    """Horizontal wind whose speed changes smoothly with height (a tanh shear layer).

        U(h) = U_low + (U_high − U_low) (1 + tanh((h − h_0) / δ)) / 2,   wind = U(h) d

    along the horizontal unit ``direction`` d (NED), with ``height`` h_0 (m)
    the centre of the layer and ``thickness`` δ (m); h = −z.  No vertical part.
    """

    uniform = False

    def __init__(self, direction, speed_low, speed_high, height, thickness):
        self.direction = _horizontal_unit(direction)
        self.speed_low, self.speed_high = float(speed_low), float(speed_high)
        self.height, self.thickness = float(height), float(thickness)
        if self.thickness <= 0:
            raise ValueError("shear layer thickness must be > 0")

    def at(self, t, position_ned):
        h = -np.asarray(position_ned, dtype=float).reshape(-1, 3)[:, 2]
        s = 0.5 * (1.0 + np.tanh((h - self.height) / self.thickness))
        return (self.speed_low + (self.speed_high - self.speed_low) * s)[:, None] * self.direction


class Downburst:
    """Axisymmetric downburst of Oseguera & Bowles (NASA TM-100632, 1988), divergence-free.

    With r the horizontal distance from ``center`` (N, E in m), h = −z ≥ 0 the
    height, R the core ``radius``, z_m the outflow depth and ε the surface
    boundary-layer depth (m):

        u_r = (λ R² / 2r) (1 − e^{−(r/R)²}) (e^{−h/z_m} − e^{−h/ε})          (radial, outward)
        w   = −λ e^{−(r/R)²} [ ε (e^{−h/ε} − 1) − z_m (e^{−h/z_m} − 1) ]      (upward)

    which satisfy (1/r) ∂(r u_r)/∂r + ∂w/∂h = 0.  λ = ``downdraft`` / (z_m − ε)
    makes the core's downdraft tend to ``downdraft`` (m/s, > 0 is down) far
    above the ground.  NED wind: (u_r x/r, u_r y/r, −w); smooth at r = 0.
    """

    uniform = False

    def __init__(self, center, radius, downdraft, outflow_depth=30.0, boundary_depth=3.0):
        self.center = np.asarray(center, dtype=float)[:2]
        self.radius, self.z_m, self.eps = float(radius), float(outflow_depth), float(boundary_depth)
        if not (self.radius > 0 and self.z_m > self.eps > 0):
            raise ValueError("downburst needs radius > 0 and outflow_depth > boundary_depth > 0")
        self.lam = float(downdraft) / (self.z_m - self.eps)

    def at(self, t, position_ned):
        p = np.asarray(position_ned, dtype=float).reshape(-1, 3)
        x, y = p[:, 0] - self.center[0], p[:, 1] - self.center[1]
        h = np.maximum(-p[:, 2], 0.0)
        s = (x * x + y * y) / self.radius**2
        ez, ee = np.exp(-h / self.z_m), np.exp(-h / self.eps)
        # u_r / r = (λ/2) (1 − e^{−s}) / s (e^{−h/z_m} − e^{−h/ε})
        radial_over_r = 0.5 * self.lam * _smooth_ratio(s) * (ez - ee)
        w_up = -self.lam * np.exp(-s) * (self.eps * (ee - 1.0) - self.z_m * (ez - 1.0))
        return np.array([radial_over_r * x, radial_over_r * y, -w_up]).T


class LambOseenVortex:
    """Columnar Lamb–Oseen vortex about a vertical axis through ``center`` (N, E in m).

        v_θ(r) = Γ / (2π r) (1 − e^{−(r/r_c)²})

    with circulation Γ (m²/s; > 0 turns clockwise seen from above, i.e.
    right-handed about NED +z) and core radius r_c (m); the peak speed,
    ≈ 0.1017 Γ / r_c, is at r ≈ 1.121 r_c.  Independent of height; smooth at
    the axis.  NED wind: v_θ/r · (−y, x, 0).
    """

    uniform = False

    def __init__(self, center, circulation, core_radius):
        self.center = np.asarray(center, dtype=float)[:2]
        self.circulation, self.core_radius = float(circulation), float(core_radius)
        if self.core_radius <= 0:
            raise ValueError("vortex core radius must be > 0")

    def at(self, t, position_ned):
        p = np.asarray(position_ned, dtype=float).reshape(-1, 3)
        x, y = p[:, 0] - self.center[0], p[:, 1] - self.center[1]
        s = (x * x + y * y) / self.core_radius**2
        omega = self.circulation / (2.0 * math.pi * self.core_radius**2) * _smooth_ratio(s)
        return np.array([-omega * y, omega * x, np.zeros_like(x)]).T
