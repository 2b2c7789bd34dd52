"""Which measurements an estimate or calibration uses, chosen visibly.

Two choices are made per run and printed:

* the *sources* of wind information: ``power`` (rotor power from ``/esc`` rotor speed and current)
  and ``drag`` (the external force against the drag model);
* the *force source* of the drag: ``external_wrench`` (``/external_wrench``, body FRD, N), or
  mass × ``/imu`` specific force − the rotor thrust, the thrust coming from ``esc`` (each rotor's
  T = ρ D⁴ C_T ϖ² along its axis) or ``collective_thrust`` (``/collective_thrust``).

The estimator takes ``/external_wrench`` whenever the flight has it and the thrust from ``/esc``
whenever the flight has it (``factorwind.estimation.measurements``, ``signals.wrench``), so a choice
is made by handing it a copy of the flight whose other force topics are removed.  Power is a
default source only where the current is finite, measured and plausible for the vehicle
(:mod:`factorwind.plausibility`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from factorwind.errors import FactorwindError
from factorwind.plausibility import current_problem, rotor_speed_problem

SOURCES = ("power", "drag")
FORCE_SOURCES = ("esc", "collective_thrust", "external_wrench")

THRUST_MAX_GAP = 0.1
"""s: the drag model uses a force sample only with a thrust sample this close (as the estimator's
drag inputs do), so a thrust source slower than 10 Hz gives no drag samples."""

_TOPIC = {"esc": "/esc", "collective_thrust": "/collective_thrust", "external_wrench": "/external_wrench"}


class SourceError(FactorwindError):
    """A requested source or force source cannot be used with this flight."""


@dataclass
class SourceChoice:
    """What a run uses: ``sources`` (power, drag), ``force`` (a :data:`FORCE_SOURCES` entry or None
    without drag) and ``thrust`` (``esc`` or ``collective_thrust``: the thrust, or Σϖ beside an
    external wrench); ``notes`` say what was left out and what else the flight offers."""

    sources: tuple[str, ...]
    force: str | None
    thrust: str | None
    notes: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The lines a command prints before it runs."""
        out = [f"sources: {' + '.join(self.sources)}"]
        if self.force == "external_wrench":
            speed = f"; Σϖ for the drag model from {_TOPIC[self.thrust]}" if self.thrust else ""
            out.append(f"  force: {_TOPIC['external_wrench']}{speed}")
        elif self.force is not None:
            how = "rotor speeds" if self.thrust == "esc" else "collective thrust"
            out.append(f"  force: mass × /imu − thrust; thrust from {_TOPIC[self.thrust]} ({how})")
        out.extend(f"  note: {n}" for n in self.notes)
        return out


def parse_sources(text: str | None, option: str = "--sources") -> tuple[str, ...] | None:
    """``"power,drag"`` → ("power", "drag"); None stays None (the default is chosen from the flight)."""
    if text is None:
        return None
    items = tuple(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    bad = [s for s in items if s not in SOURCES]
    if bad or not items:
        raise SourceError(f"{option}: expected power, drag or power,drag, got {text!r}")
    return items


def select_sources(flight, vehicle, *, sources: tuple[str, ...] | None, force_source: str | None,
                   where: str = "", drag_only_default: bool = False):
    """(flight to use, :class:`SourceChoice`) for ``flight`` and ``vehicle``.

    ``sources`` None: drag where a force and thrust exist, power where the current is plausible
    (``drag_only_default``: drag alone unless power is asked for).  ``force_source`` None keeps the
    estimator's preference (``/external_wrench``, then ``/esc``, then ``/collective_thrust``).
    Raises :class:`SourceError` (or ImplausibleInputError) naming the source and why it cannot be used.
    """
    prefix = f"{where}: " if where else ""
    has = {name: getattr(flight, name, None) is not None for name in FORCE_SOURCES}
    present = ", ".join(_TOPIC[n] for n in FORCE_SOURCES if has[n]) or "none of them"
    if force_source is not None:
        if force_source not in FORCE_SOURCES:
            raise SourceError(f"--force-source: expected one of {', '.join(FORCE_SOURCES)}, got {force_source!r}")
        if not has[force_source]:
            raise SourceError(f"{prefix}--force-source {force_source}: the flight has no {_TOPIC[force_source]} "
                              f"(of the force topics it has {present})")
    used = copy.copy(flight)
    notes: list[str] = []
    if force_source in ("esc", "collective_thrust"):
        used.external_wrench = None
        if force_source == "esc":
            used.collective_thrust = None
        else:
            used.esc = None
    if force_source is None:
        if has["external_wrench"]:
            notes.append("the force comes from /external_wrench; --force-source esc or collective_thrust uses "
                         "mass × /imu − thrust instead")
        elif has["esc"] and has["collective_thrust"]:
            notes.append("the flight also has /collective_thrust; --force-source collective_thrust takes the "
                         "thrust from it instead of the /esc rotor speeds")
    # the rotor speed gives the thrust and Σϖ wherever /esc is used, so its unit is checked for every source
    problem = rotor_speed_problem(used, vehicle, prefix)
    if problem is not None:
        if has["collective_thrust"] and force_source != "collective_thrust":
            problem += " (or use --force-source collective_thrust)"
        raise SourceError(problem)

    can_drag = (used.imu is not None or used.external_wrench is not None) and (
        used.esc is not None or used.collective_thrust is not None)
    power_why = current_problem(used, vehicle, prefix) if used.esc is not None else (
        f"{prefix}/esc is not used (--force-source {force_source})" if has["esc"] else f"{prefix}no /esc topic")
    if sources is None:
        chosen = []
        if power_why is None and not drag_only_default:
            chosen.append("power")
        elif power_why is not None and not drag_only_default:
            notes.append(f"power-based estimation left out: {power_why.removeprefix(prefix)}")
        if can_drag:
            chosen.append("drag")
        if not chosen:
            raise SourceError(f"{prefix}no usable source: drag needs /imu (or /external_wrench) and a thrust "
                              f"(/esc or /collective_thrust), power needs a measured /esc current ({power_why})")
        sources = tuple(chosen)
    if "power" in sources and power_why is not None:
        hint = "; power needs /esc, which then also gives the thrust" if force_source == "collective_thrust" else ""
        raise SourceError(f"{prefix}source power cannot be used: {power_why.removeprefix(prefix)}{hint} "
                          "(use --sources drag)")
    if "drag" in sources and not can_drag:
        force_ok = used.imu is not None or used.external_wrench is not None
        thrust_ok = used.esc is not None or used.collective_thrust is not None
        need = [t for t, ok in (("/imu or /external_wrench", force_ok), ("/esc or /collective_thrust", thrust_ok))
                if not ok]
        raise SourceError(f"{prefix}source drag cannot be used: the flight has no {' and no '.join(need)}")
    force = thrust = None
    if "drag" in sources:
        force = "external_wrench" if used.external_wrench is not None else (
            "esc" if used.esc is not None else "collective_thrust")
        thrust = "esc" if used.esc is not None else "collective_thrust"
    return used, SourceChoice(tuple(sources), force, thrust, notes)


def _median_step(t) -> float:
    t = np.asarray(t, dtype=float)
    return float(np.median(np.diff(t))) if len(t) > 1 else float("inf")


def why_no_drag(flight) -> str:
    """Why no force sample fed the drag model: the thrust source's rate or a missing overlap in time."""
    force_t = flight.external_wrench.t if flight.external_wrench is not None else flight.imu.t
    force_name = "/external_wrench" if flight.external_wrench is not None else "/imu"
    thrust = flight.esc if flight.esc is not None else flight.collective_thrust
    thrust_name = "/esc" if flight.esc is not None else "/collective_thrust"
    step = _median_step(thrust.t)
    if step > THRUST_MAX_GAP:
        return (f"{thrust_name} has a sample every {step:.3g} s ({1 / step:.3g} Hz): the drag model needs a thrust "
                f"sample within {THRUST_MAX_GAP:g} s of each {force_name} sample (10 Hz or faster)")
    lo = max(flight.pose.t[0], thrust.t[0])
    hi = min(flight.pose.t[-1], thrust.t[-1])
    inside = np.count_nonzero((force_t >= lo) & (force_t < hi))
    if not inside:
        return f"no {force_name} sample inside the span {lo:.3f}-{hi:.3f} s that /pose and {thrust_name} share"
    return (f"none of the {inside} {force_name} samples inside the flight's span had a valid /pose, a "
            f"{thrust_name} sample within {THRUST_MAX_GAP:g} s and finite values")


def check_samples_used(series, choice: SourceChoice, flight, where: str = "") -> None:
    """Raise :class:`SourceError` when an estimate used no sample of a source it was asked for."""
    prefix = f"{where}: " if where else ""
    s = series.summary
    drag, power = s.drag, s.power
    if "drag" in choice.sources and (drag is None or drag.samples == 0 or drag.intervals == 0):
        raise SourceError(f"{prefix}{series.method}: source drag used no sample: {why_no_drag(flight)}; "
                          "nothing written")
    if "power" in choice.sources and (power is None or power.used == 0):
        vrs, windmill, invalid = (0, 0, 0) if power is None else (power.vortex_ring, power.windmill, power.invalid)
        raise SourceError(
            f"{prefix}{series.method}: source power used no rotor sample ({vrs} in the "
            f"vortex ring state, {windmill} windmilling, {invalid} invalid: "
            "rotor speed below the minimum, outside /pose, or beside an ESC gap); nothing written")
