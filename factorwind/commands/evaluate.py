"""``factorwind evaluate``: accuracy and covariance consistency of wind estimates."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np

from factorwind.errors import FactorwindError, FlightLogWarning, VehicleError

NAME = "evaluate"
HELP = "compare wind estimates with the true wind (RMSE, NEES, σ coverage, plot)"
DESCRIPTION = (
    "RMSE per axis (N, E, D), horizontal speed and direction error, vertical error, horizontal NEES (2 ideal) "
    "and 3-D NEES (3 ideal) with the full covariance, and the "
    "fraction of errors inside the 1σ and 2σ bounds, for each estimate topic of ESTIMATE.mcap "
    "against /wind/truth of the truth flight."
)


def add_arguments(p):
    p.add_argument("estimate", help="MCAP with /wind/estimate and/or /wind/smoothed (from 'factorwind estimate')")
    p.add_argument("--truth", required=True, help="flight log with /wind/truth (e.g. the simulated flight)")
    p.add_argument("--skip", type=float, default=2.0, help="seconds left out at the start (default 2)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON instead of a table")
    p.add_argument("--plot", help="write estimate-vs-truth figure with ±2σ bands (PNG)")


def power_panel(flight):
    """(t, P_a (N, n), rotor names) from the flight's ESC data and vehicle, or None."""
    from factors.motor import aero_power_from_esc
    from factorwind.signals.rotor_acceleration import rotor_acceleration

    if flight.esc is None:
        return None
    try:
        v = flight.vehicle
    except VehicleError as exc:  # the panel is an extra: the metrics and wind panels do not need a vehicle
        warnings.warn(f"{exc.summary() if hasattr(exc, 'summary') else exc}; plot without its power panel",
                      FlightLogWarning, stacklevel=2)
        return None
    if v is None or v.missing(("power",)):  # a drag-only vehicle file has no motor model
        return None
    w_dot = rotor_acceleration(flight.esc.t, flight.esc.rotor_speed, causal=False)
    p = aero_power_from_esc(flight.esc.current, flight.esc.rotor_speed, w_dot, v.k_q0, v.k_q1,
                            v.rotor_inertia, v.figure_of_merit)
    return flight.esc.t, p, rotor_labels(v)


def rotor_labels(vehicle) -> list[str]:
    """One legend label per rotor: its name in the vehicle file and where it sits, e.g. '1u: front right, upper'."""
    by_name = {r.name: r for r in vehicle.rotors}
    radius = max((float(np.hypot(*r.position[:2])) for r in vehicle.rotors), default=0.0)
    labels = []
    for r in vehicle.rotors:
        x, y = float(r.position[0]), float(r.position[1])
        where = [w for w, on in (("front", x > 0.2 * radius), ("rear", x < -0.2 * radius)) if on]
        where += [w for w, on in (("right", y > 0.2 * radius), ("left", y < -0.2 * radius)) if on]
        text = " ".join(where) or "centre"
        partner = by_name.get(r.coaxial_partner) if r.coaxial_partner else None
        if partner is not None:  # FRD: z grows downwards
            text += ", upper" if r.position[2] < partner.position[2] else ", lower"
        labels.append(f"{r.name}: {text}, {'ccw' if r.spin > 0 else 'cw'}")
    return labels


def evaluate_files(estimate_path, truth_path, skip=2.0):
    """Read both files and compare: (estimate flight, truth flight, clock shift s, metrics per topic).

    Warns (FlightLogWarning) when the truth does not cover the estimate's time span or looks like
    another flight; a covariance that is not positive definite is an EstimationError.
    """
    from factorwind.evaluation import check_covariance, metrics, truth_mismatch
    from factorwind.flightlog import read_flight

    est = read_flight(estimate_path, required=())
    if not est.estimates:
        raise FactorwindError(f"{estimate_path}: no /wind/estimate or /wind/smoothed topic")
    for topic, s in sorted(est.estimates.items()):
        if s.covariance is not None:
            check_covariance(s.t, s.covariance, f"{estimate_path}: {topic}")
    truth = read_flight(truth_path, required=("/wind/truth",))
    # both files count time from their own first message: align on absolute log time
    shift = (est.t0_ns - truth.t0_ns) * 1e-9
    results = {}
    for topic, s in sorted(est.estimates.items()):
        cov = s.covariance if s.covariance is not None else np.full((len(s.t), 3, 3), np.nan)
        results[topic] = metrics(s.t + shift, s.wind, cov, truth.wind_truth.t, truth.wind_truth.wind, skip=skip)
    first = min(s.t[0] for s in est.estimates.values() if len(s.t)) + shift
    last = max(s.t[-1] for s in est.estimates.values() if len(s.t)) + shift
    nees = [m["nees"] for m in results.values() if "nees" in m]
    reasons = truth_mismatch(est.metadata, truth.metadata, (first, last),
                             (truth.wind_truth.t[0], truth.wind_truth.t[-1]), max(nees) if nees else None)
    if reasons:
        warnings.warn(f"{truth_path}: is this the truth of {estimate_path}'s flight? " + "; ".join(reasons),
                      FlightLogWarning, stacklevel=2)
    return est, truth, shift, results


def estimated_flight(est, truth):
    """The flight the estimate was made from (its metadata 'source_flight'), when readable; else None."""
    from factorwind.flightlog import read_flight

    source = est.metadata.get("source_flight")
    if not source:
        return None
    if truth.path is not None and Path(source).resolve() == Path(truth.path).resolve():
        return truth
    try:
        return read_flight(source, required=())
    except (FactorwindError, OSError):
        return None


def plot_title(est, estimate_path) -> str:
    """The estimated flight's name (or the estimate file's), for figure titles."""
    source = est.metadata.get("source_flight")
    return Path(source).name if source else Path(estimate_path).name


def flagged(metadata: dict) -> dict[str, list[dict]]:
    """The consistency tests' flagged episodes per estimate topic, from an estimate file's ``summary`` metadata."""
    from factorwind.estimation.series import TOPIC

    try:
        summary = json.loads(metadata.get("summary") or "{}")
    except (TypeError, ValueError):
        return {}
    out = {}
    for method, s in summary.items() if isinstance(summary, dict) else ():
        episodes = s.get("flag_episodes") if isinstance(s, dict) else None
        if method in TOPIC and isinstance(episodes, list):
            out[TOPIC[method]] = episodes
    return out


def episodes_of(est, metadata_flags: dict[str, list[dict]], shift: float = 0.0) -> dict[str, list[dict]]:
    """Flagged episodes per topic: from the messages' own ``flags`` where the topic has any, else the summary's.
    ``shift`` (s) puts the messages' times on the truth's clock, as the metrics are.

    The messages' flags are what a reader of the file sees without factorwind's metadata; a topic whose messages
    hold none keeps the summary's episodes (files written before the field existed; an empty list: none flagged).
    """
    from factorwind.evaluation import message_flag_episodes

    out = dict(metadata_flags)
    for topic, s in est.estimates.items():
        if s.flags is not None and any(len(row) for row in s.flags):
            out[topic] = message_flag_episodes(s.t + shift, s.flags)
    return out


def contact_episodes_of(est, shift: float = 0.0) -> dict[str, list[dict]]:
    """Per contact topic (``/contact``, ``/contact/smoothed``): the runs of messages whose probability exceeds 0.5,
    with their mean force (body FRD, N) over the messages that held a force (non-zero covariance)."""
    from factorwind.evaluation import message_flag_episodes

    out = {}
    for topic, c in sorted(est.contacts.items()):
        rows = [("contact",) if p > 0.5 else () for p in np.atleast_1d(c.probability)]
        episodes = message_flag_episodes(c.t + shift, rows)
        for e in episodes:
            span = (c.t + shift >= e["start"]) & (c.t + shift <= e["end"])
            held = span & (np.einsum("kii->k", c.covariance) > 0)
            e["mean_force"] = (c.force[held].mean(axis=0) if held.any() else np.zeros(3)).tolist()
            del e["flag"]
        out[topic] = episodes
    return out


def flag_lines(flags: dict[str, list[dict]]) -> list[str]:
    """One line per flagged episode (``/wind/estimate: contact from 20.0 to 23.4 s``), or that none was."""
    lines = []
    for topic, episodes in sorted(flags.items()):
        lines += [f"{topic}: {e['flag']} from {e['start']:.1f} to {e['end']:.1f} s" for e in episodes]
        if not episodes:
            lines.append(f"{topic}: no contact or fault flagged")
    return lines


def run(args):
    from factorwind.evaluation import format_table
    from factorwind.outputs import OutputSet
    from factorwind.plots import plot_wind

    with OutputSet() as outs:
        png = outs.add(args.plot, "--plot") if args.plot else None
        est, truth, shift, results = evaluate_files(args.estimate, args.truth, args.skip)
        if png is not None:
            series = {k: (s.t + shift, s.wind, s.covariance) for k, s in est.estimates.items()}  # None: no band
            source = estimated_flight(est, truth)
            power = power_panel(source) if source is not None else None
            if power is not None:  # onto the truth's clock, like the estimates
                power = (power[0] + (source.t0_ns - truth.t0_ns) * 1e-9, *power[1:])
            name = plot_title(est, args.estimate)
            title = f"{name}: wind estimate against " + (
                "its true wind" if source is truth else f"the true wind in {Path(args.truth).name}")
            plot_wind(png, series, truth=(truth.wind_truth.t, truth.wind_truth.wind), power=power, title=title)
    flags = episodes_of(est, flagged(est.metadata), shift)
    for topic, s in est.estimates.items():
        if s.flags is not None and topic in results and any(len(row) for row in s.flags):
            results[topic]["flagged_fraction"] = float(np.mean([len(row) > 0 for row in s.flags]))
    contacts = contact_episodes_of(est, shift)
    if args.json:
        for topic, episodes in flags.items():
            if topic in results:
                results[topic]["flags"] = episodes
        print(json.dumps({**results, **{t: {"contact_episodes": e} for t, e in contacts.items()}}, indent=2))
    else:
        print(format_table(results))
        for line in flag_lines(flags):
            print(f"flagged {line}" if " from " in line else line)
        for topic, episodes in contacts.items():
            for e in episodes:
                force = " / ".join(f"{x:.1f}" for x in e["mean_force"])
                print(f"{topic}: contact from {e['start']:.1f} to {e['end']:.1f} s, mean force {force} N (body FRD)")
    if args.plot:
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
