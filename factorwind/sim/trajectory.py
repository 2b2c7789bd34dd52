"""Reference trajectories for the controller, sampled on the simulation time grid.

A :class:`Reference` holds, per step, the reference position (N, 3) NED m,
velocity (N, 3) m/s, acceleration (N, 3) m/s², yaw ψ (N,) rad (heading of
the body x axis, from north towards east) and yaw rate ψ̇ (N,) rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from factorwind.sim import schedule


@dataclass(frozen=True)
class Reference:
    """Reference signals on the time grid ``time`` (N,) s (see the module docstring)."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray


def yaw_from_rate(t, yaw_rate, yaw0):
    """ψ(t) = ψ0 + ∫ ψ̇ dt by the trapezoidal rule on the grid."""
    steps = 0.5 * (yaw_rate[1:] + yaw_rate[:-1]) * np.diff(t)
    return yaw0 + np.concatenate([[0.0], np.cumsum(steps)])


def hover(t, position, *, yaw0=0.0, rate_times=(0.0,), rates=(0.0,), rate_ramps=0.0):
    """Hold ``position`` (3,) NED m while yawing at a scheduled rate.

    The yaw rate follows the schedule ``(rate_times, rates, rate_ramps)``
    (held values, smooth transitions; :mod:`factorwind.sim.schedule`), the
    yaw its integral from ``yaw0``.
    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    times, values, ramps = schedule.check_knots(rate_times, rates, rate_ramps)
    yaw_rate = schedule.evaluate(t, times, values, ramps)[:, 0]
    pos = np.tile(np.asarray(position, dtype=float), (n, 1))
    zeros = np.zeros((n, 3))
    return Reference(t, pos, zeros, zeros.copy(), yaw_from_rate(t, yaw_rate, yaw0), yaw_rate)


def waypoints(t, points, *, speed, accel, yaw=0.0):
    """Fly straight legs through ``points`` (K, 3) NED m, stopping at each; constant ``yaw``.

    ``speed`` (m/s) is one number or one per leg (K − 1,).

    Every leg has a trapezoidal speed profile: accelerate at ``accel`` m/s²
    to ``speed`` m/s, cruise, decelerate to rest at the next point (a
    triangle profile on legs too short to reach ``speed``).  After the last
    point the reference holds it.
    """
    t = np.asarray(t, dtype=float)
    pts = np.asarray(points, dtype=float)
    legs = np.diff(pts, axis=0)
    length = np.linalg.norm(legs, axis=1)
    keep = length > 0
    speed = np.broadcast_to(np.asarray(speed, dtype=float), length.shape)[keep]
    pts = np.vstack([pts[:1], pts[1:][keep]])
    legs, length = legs[keep], length[keep]
    direction = legs / length[:, None]
    v_top = np.minimum(speed, np.sqrt(accel * length))  # peak speed of each leg
    t_acc = v_top / accel
    t_cruise = (length - v_top * t_acc) / v_top
    duration = 2.0 * t_acc + t_cruise
    starts = np.concatenate([[0.0], np.cumsum(duration)])
    leg = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(legs) - 1)
    tau = np.clip(t - starts[leg], 0.0, duration[leg])
    ta, tc, vt, L = t_acc[leg], t_cruise[leg], v_top[leg], length[leg]
    left = duration[leg] - tau  # time to the end of the leg
    accelerating, cruising = tau < ta, tau < ta + tc
    s = np.where(
        accelerating,
        0.5 * accel * tau**2,
        np.where(cruising, vt * (tau - 0.5 * ta), L - 0.5 * accel * left**2),
    )
    v = np.where(accelerating, accel * tau, np.where(cruising, vt, accel * left))
    a = np.where(accelerating, accel, np.where(cruising, 0.0, np.where(left > 0, -accel, 0.0)))
    d = direction[leg]
    n = len(t)
    return Reference(
        t,
        pts[leg] + s[:, None] * d,
        v[:, None] * d,
        a[:, None] * d,
        np.full(n, float(yaw)),
        np.zeros(n),
    )


def figure_eight(t, centre, *, across, vertical, period, yaw=0.0, heading=0.0):
    """A figure-8 in the vertical plane across ``heading`` (rad, from north), at a fixed ``yaw``.

    With Ω = 2π / ``period`` (s) and the horizontal unit e across the heading
    (to its right), the position is

        r(t) = centre + across sin(Ω t) e + vertical sin(2 Ω t) e3        (NED, m)

    (``across``, ``vertical`` in m; e3 down), so the vehicle sweeps side to
    side once a period and climbs and descends twice; velocity and
    acceleration are the exact derivatives.
    """
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi / float(period)
    e = np.array([-np.sin(heading), np.cos(heading), 0.0])
    d = np.array([0.0, 0.0, 1.0])
    s1, c1, s2, c2 = np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)
    pos = np.asarray(centre, dtype=float) + across * s1[:, None] * e + vertical * s2[:, None] * d
    vel = across * w * c1[:, None] * e + 2 * vertical * w * c2[:, None] * d
    acc = -across * w * w * s1[:, None] * e - 4 * vertical * w * w * s2[:, None] * d
    n = len(t)
    return Reference(t, pos, vel, acc, np.full(n, float(yaw)), np.zeros(n))


def duration_of_waypoints(points, *, speed, accel):
    """Time (s) that :func:`waypoints` takes to fly through ``points`` (K, 3)."""
    length = np.linalg.norm(np.diff(np.asarray(points, dtype=float), axis=0), axis=1)
    speed = np.broadcast_to(np.asarray(speed, dtype=float), length.shape)[length > 0]
    length = length[length > 0]
    v_top = np.minimum(speed, np.sqrt(accel * length))
    return float(np.sum(v_top / accel + length / v_top))
