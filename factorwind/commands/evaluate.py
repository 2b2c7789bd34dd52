"""``factorwind evaluate``: accuracy and covariance consistency of wind estimates."""

from __future__ import annotations

import json
import sys
import warnings

import numpy as np

from factorwind.errors import FactorwindError, FlightLogWarning, VehicleError

NAME = "evaluate"
HELP = "compare wind estimates with the true wind (RMSE, NEES, σ coverage, plot)"
DESCRIPTION = (
    "RMSE per axis (N, E, D), horizontal speed and direction error, vertical error, NEES and the "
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
    return flight.esc.t, p, [r.name for r in v.rotors]


def evaluate_files(estimate_path, truth_path, skip=2.0):
    from factorwind.evaluation import metrics
    from factorwind.flightlog import read_flight

    est = read_flight(estimate_path, required=())
    if not est.estimates:
        raise FactorwindError(f"{estimate_path}: no /wind/estimate or /wind/smoothed topic")
    truth = read_flight(truth_path, required=("/wind/truth",))
    # both files count time from their own first message: align on absolute log time
    shift = (est.t0_ns - truth.t0_ns) * 1e-9
    results = {}
    for topic, s in sorted(est.estimates.items()):
        cov = s.covariance if s.covariance is not None else np.full((len(s.t), 3, 3), np.nan)
        results[topic] = metrics(s.t + shift, s.wind, cov, truth.wind_truth.t, truth.wind_truth.wind, skip=skip)
    return est, truth, shift, results


def run(args):
    from factorwind.evaluation import format_table
    from factorwind.plots import plot_wind

    est, truth, shift, results = evaluate_files(args.estimate, args.truth, args.skip)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(format_table(results))
    if args.plot:
        series = {k: (s.t + shift, s.wind, s.covariance) for k, s in est.estimates.items()}  # None: no band
        plot_wind(args.plot, series, truth=(truth.wind_truth.t, truth.wind_truth.wind), power=power_panel(truth),
                  title=f"{truth.path.name}: wind estimate against truth (bands ±2σ)")
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
