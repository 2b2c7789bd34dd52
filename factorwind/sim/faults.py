"""Faults: contact forces on the airframe and ESC telemetry faults, scripted in time.

Contacts change the dynamics.  Each acts at the centre of gravity (a force,
no torque) on the steps ``start ≤ t < start + duration`` (s since the start of
the flight, which is also the flight log's t = 0):

:class:`Push`
    A constant force (N) in the body FRD or the world NED frame (a hand, a
    wall, a cable held taut).
:class:`Collision`
    A short rectangular impulse: a push of ``force`` for ``duration`` (by
    default 50 N for 50 ms, 2.5 N s).
:class:`Tether`
    A constant pull of ``tension`` N from the vehicle towards ``anchor``
    (NED m), its direction following the vehicle.

:class:`RotorEfficiencyLoss` makes one rotor depart from the motor model
the estimators use: its true figure of merit is multiplied by ``factor`` < 1
during the fault (a chipped or bent blade, a failing bearing), so it needs
more shaft torque and draws more current for the same thrust.

ESC faults change only what the flight log records (the rotor keeps
turning and drawing current as before); ``rotor`` is the 0-based index in
the vehicle file's ``[[rotor]]`` order:

:class:`StuckEsc`
    The rotor's ``current``, ``rotor_speed`` or ``both`` readings repeat the
    last value reported before ``start`` until the fault ends.
:class:`DroppedEsc`
    The rotor's telemetry is lost.  Flight-log v1 holds no NaN and one
    ``/esc`` message carries every rotor, so a lost ESC is either a gap
    (``mode="gap"``: no ``/esc`` messages during the fault; this is what the
    PX4 importer leaves when ``esc_online_flags`` marks an ESC offline, and
    what a dropped telemetry link gives) or, as loggers that fill a missing
    ESC with zeros write it, ``mode="zero"``: that rotor reads 0 rad/s and 0 A.

The truth goes into the flight log's metadata (:func:`episodes_json`,
:func:`contact_series_json`; ``docs/simulator.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from factorwind.errors import FactorwindError

COLLISION_FORCE = (50.0, 0.0, 0.0)  # N, body FRD: 50 N for 50 ms
COLLISION_DURATION = 0.05  # s
FRAMES = ("body", "world")
STUCK_READINGS = ("current", "rotor_speed", "both")
DROP_MODES = ("gap", "zero")


def _interval(name, start, duration):
    if not (_finite(start) and start >= 0 and _finite(duration) and duration > 0):
        raise FactorwindError(
            f"fault {name}: needs start >= 0 s and duration > 0 s, got start={start!r}, duration={duration!r}"
        )


def _finite(value) -> bool:
    try:
        return math.isfinite(value)
    except TypeError:
        return False


def _vector(name, what, value):
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = np.full(1, np.nan)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise FactorwindError(f"fault {name}: {what} must be 3 finite numbers, got {value!r}")
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class Push:
    """A constant ``force`` (3,) N in ``frame`` ("body" FRD or "world" NED) from ``start`` for ``duration`` s."""

    start: float
    duration: float
    force: tuple[float, float, float]
    frame: str = "body"
    kind: str = field(default="push", init=False)

    def __post_init__(self):
        _interval(self.kind, self.start, self.duration)
        object.__setattr__(self, "force", _vector(self.kind, "force", self.force))
        if self.frame not in FRAMES:
            raise FactorwindError(f"fault {self.kind}: frame must be one of {FRAMES}, got {self.frame!r}")

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class Collision:
    """A short impulse: ``force`` (3,) N in ``frame`` for ``duration`` s (default 50 N along body x for 50 ms)."""

    start: float
    force: tuple[float, float, float] = COLLISION_FORCE
    duration: float = COLLISION_DURATION
    frame: str = "body"
    kind: str = field(default="collision", init=False)

    __post_init__ = Push.__post_init__
    end = Push.end


@dataclass(frozen=True)
class Tether:
    """A pull of ``tension`` N towards ``anchor`` (3,) NED m from ``start`` for ``duration`` s."""

    start: float
    duration: float
    anchor: tuple[float, float, float]
    tension: float
    kind: str = field(default="tether", init=False)

    def __post_init__(self):
        _interval(self.kind, self.start, self.duration)
        object.__setattr__(self, "anchor", _vector(self.kind, "anchor", self.anchor))
        if not (_finite(self.tension) and self.tension >= 0):
            raise FactorwindError(f"fault tether: tension must be a finite number >= 0 N, got {self.tension!r}")

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class StuckEsc:
    """Rotor ``rotor``'s ``reading`` ("current", "rotor_speed", "both") frozen from ``start`` for ``duration`` s."""

    start: float
    duration: float
    rotor: int
    reading: str = "current"
    kind: str = field(default="stuck-esc", init=False)

    def __post_init__(self):
        _interval(self.kind, self.start, self.duration)
        if self.reading not in STUCK_READINGS:
            raise FactorwindError(
                f"fault stuck-esc: reading must be one of {STUCK_READINGS}, got {self.reading!r}"
            )

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class DroppedEsc:
    """Rotor ``rotor``'s telemetry lost from ``start`` for ``duration`` s: ``mode`` "gap" or "zero"."""

    start: float
    duration: float
    rotor: int
    mode: str = "gap"
    kind: str = field(default="dropped-esc", init=False)

    def __post_init__(self):
        _interval(self.kind, self.start, self.duration)
        if self.mode not in DROP_MODES:
            raise FactorwindError(f"fault dropped-esc: mode must be one of {DROP_MODES}, got {self.mode!r}")

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class RotorEfficiencyLoss:
    """Rotor ``rotor``'s true figure of merit times ``factor`` (0 < factor ≤ 1) from ``start`` for ``duration`` s."""

    start: float
    duration: float
    rotor: int
    factor: float = 0.8
    kind: str = field(default="rotor-efficiency", init=False)

    def __post_init__(self):
        _interval(self.kind, self.start, self.duration)
        if not (_finite(self.factor) and 0 < self.factor <= 1):
            raise FactorwindError(f"fault rotor-efficiency: factor must be in (0, 1], got {self.factor!r}")

    @property
    def end(self) -> float:
        return self.start + self.duration

    def apply(self, figure_of_merit, t):
        """The true figure of merit (N, n) on the grid ``t`` with this loss applied (a copy)."""
        out = np.array(figure_of_merit, dtype=float, copy=True)
        i0, i1 = _steps(t, self.start, self.end)
        out[i0:i1, self.rotor] *= self.factor
        return out


CONTACTS = (Push, Collision, Tether)
ESC_FAULTS = (StuckEsc, DroppedEsc)
ROTOR_FAULTS = (StuckEsc, DroppedEsc, RotorEfficiencyLoss)


def check_faults(faults, n_rotors: int) -> tuple:
    """The faults as a tuple, each a known kind with its rotor in range; raises FactorwindError."""
    faults = tuple(faults)
    for f in faults:
        if not isinstance(f, CONTACTS + ROTOR_FAULTS):
            raise FactorwindError(
                f"unknown fault {f!r}: expected Push, Collision, Tether, StuckEsc, DroppedEsc "
                "or RotorEfficiencyLoss"
            )
        if isinstance(f, ROTOR_FAULTS):
            if isinstance(f.rotor, bool) or not isinstance(f.rotor, int | np.integer) or not 0 <= f.rotor < n_rotors:
                raise FactorwindError(
                    f"fault {f.kind}: rotor must be an index 0..{n_rotors - 1} of the vehicle's rotors, got {f.rotor!r}"
                )
    return faults


def _steps(t, start, end):
    """Step indices [i0, i1) of the interval on the uniform grid ``t``."""
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    i0 = min(max(int(round(start / dt)), 0), len(t))
    i1 = min(max(int(round(end / dt)), i0), len(t))
    return i0, i1


class ContactForces:
    """The contact forces of a flight on its step grid ``t`` (N,) s; None from :meth:`build` if there are none."""

    def __init__(self, contacts, t):
        n = len(t)
        self.active = np.zeros(n, dtype=bool)  # steps on which some contact acts
        self.body = np.zeros((n, 3))  # N, body FRD: pushes given in the body frame
        self.world = np.zeros((n, 3))  # N, NED: pushes given in the world frame
        self.tethers = []
        for c in contacts:
            i0, i1 = _steps(t, c.start, c.end)
            self.active[i0:i1] = True
            if isinstance(c, Tether):
                self.tethers.append((i0, i1, np.array(c.anchor), c.tension))
            else:
                (self.body if c.frame == "body" else self.world)[i0:i1] += c.force

    @classmethod
    def build(cls, faults, t):
        contacts = [f for f in faults if isinstance(f, CONTACTS)]
        return cls(contacts, t) if contacts else None

    def at(self, j, position, R):
        """The contact force (3,) body FRD N at step ``j``, vehicle at ``position`` (3,) NED with attitude R.

        None on a step where no contact acts.
        """
        if not self.active[j]:
            return None
        f_world = self.world[j]
        for i0, i1, anchor, tension in self.tethers:
            if i0 <= j < i1:
                d = anchor - position
                norm = math.sqrt(float(d @ d))
                if norm > 1e-9:
                    f_world = f_world + (tension / norm) * d
        return self.body[j] + f_world @ R


def apply_esc_faults(esc: dict, faults) -> tuple[dict, list[dict]]:
    """The ``/esc`` stream with the ESC faults applied, and for each ESC fault (in order) what it did.

    ``esc`` is ``{"t_ns", "rotor_speed", "current"}`` (the arrays are copied,
    not changed).  A stuck reading repeats the last sample before the fault
    (the first sample if the fault starts with the flight); a gap's messages
    are removed at the end, so the values around it are those of the other faults.
    """
    out = {k: np.array(v, copy=True) for k, v in esc.items()}
    t = out["t_ns"] * 1e-9
    keep = np.ones(len(t), dtype=bool)
    notes = []
    for f in faults:
        if not isinstance(f, ESC_FAULTS):
            continue
        inside = (t >= f.start - 1e-12) & (t < f.end - 1e-12)
        k = f.rotor
        if isinstance(f, StuckEsc):
            before = np.flatnonzero(t < f.start - 1e-12)
            last = before[-1] if before.size else 0
            names = ("current", "rotor_speed") if f.reading == "both" else (f.reading,)
            frozen = {}
            for name in names:
                frozen[name] = float(out[name][last, k])
                out[name][inside, k] = frozen[name]
            notes.append({"value": frozen, "samples": int(inside.sum())})
        elif f.mode == "zero":
            out["rotor_speed"][inside, k] = 0.0
            out["current"][inside, k] = 0.0
            notes.append({"samples": int(inside.sum())})
        else:
            keep &= ~inside
            notes.append({"samples_removed": int(inside.sum())})
    if not keep.all():
        out = {name: value[keep] for name, value in out.items()}
    return out, notes


def _round(values, digits=6):
    return [round(float(x), digits) for x in values]


def episodes_json(faults, contact_force, R_bn, t, rotor_names, esc_notes) -> list[dict]:
    """One record per fault for the metadata: kind, start, end (s), its parameters and its truth.

    Contacts carry ``mean_force_body`` and ``mean_force_world`` (3,) N, the
    means of the true force over the episode's steps in body FRD and in NED
    (``contact_force`` (N, 3) body on the grid ``t``, ``R_bn`` (N, 3, 3) body →
    NED, only used when there are contacts); ESC faults their rotor (index and
    name) and what they did (``esc_notes`` from :func:`apply_esc_faults`).
    """
    records = []
    notes = iter(esc_notes)
    for f in faults:
        rec = {"kind": f.kind, "start": float(f.start), "end": float(f.end)}
        if isinstance(f, CONTACTS):
            i0, i1 = _steps(t, f.start, f.end)
            if isinstance(f, Tether):
                rec |= {"anchor_ned": list(f.anchor), "tension": float(f.tension)}
            else:
                rec |= {"frame": f.frame, "force": list(f.force)}
                if isinstance(f, Collision):
                    rec["impulse"] = _round(np.asarray(f.force) * f.duration)
            f = contact_force[i0:i1]
            rec["mean_force_body"] = _round(f.mean(axis=0) if i1 > i0 else np.zeros(3))
            world = np.einsum("nij,nj->ni", R_bn[i0:i1], f)
            rec["mean_force_world"] = _round(world.mean(axis=0) if i1 > i0 else np.zeros(3))
        elif isinstance(f, RotorEfficiencyLoss):
            rec |= {"rotor": int(f.rotor), "rotor_name": rotor_names[f.rotor], "factor": float(f.factor)}
        else:
            rec |= {"rotor": int(f.rotor), "rotor_name": rotor_names[f.rotor]}
            rec |= {"reading": f.reading} if isinstance(f, StuckEsc) else {"mode": f.mode}
            rec |= next(notes)
        records.append(rec)
    return records


def contact_series_json(contact_force, t_ns, decimation) -> dict | None:
    """The true contact force at every ``decimation``-th step where one acts, for the metadata; None if none."""
    f = contact_force[::decimation]
    ts = t_ns[::decimation]
    active = np.any(f != 0.0, axis=1)
    if not active.any():
        return None
    return {
        "frame": "body FRD",
        "unit": "N",
        "t_ns": [int(x) for x in ts[active]],
        "force": [_round(row, 4) for row in f[active]],
    }
