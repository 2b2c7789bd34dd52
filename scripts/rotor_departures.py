"""Which rotor departs from the others, and when: a check of "rotor N inconsistent" flags against the raw /esc data.

    python scripts/rotor_departures.py FLIGHT.mcap --at 1436,2434,3227 [--window 4]

For every rotor k the torque coefficient c_k = I_k / ϖ_k² (motor current over rotor
speed squared, /esc) is divided by the median over the rotors at the same sample, so
that what all rotors share (the inflow, the thrust, the air density) cancels to first
order; the table prints, per window of ``--window`` s starting at each time of
``--at``, its mean over the flight's mean.  A rotor whose efficiency changes alone
(a drift of its figure of merit, a damaged blade, a motor heating) stands out as a
value away from 1 while the others stay near it.  The check shares no model with the
estimator's consistency test (no momentum theory, no motor model), so it is an
independent reading of the flags the estimate reports.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from factorwind.errors import FactorwindError
from factorwind.flightlog import read_flight


def relative_torque_coefficients(current: np.ndarray, rotor_speed: np.ndarray) -> np.ndarray:
    """(n, k) each rotor's I / ϖ² over the median of the rotors' at the same sample (dimensionless)."""
    c = current / np.maximum(rotor_speed, 1.0) ** 2
    return c / np.median(c, axis=1, keepdims=True)


def _times(text: str) -> list[float]:
    try:
        return [float(s) for s in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds separated by commas, e.g. 10,60.5; got {text!r}") from None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("flight")
    ap.add_argument("--at", required=True, type=_times,
                    help="window start times, s from the flight's start, comma-separated")
    ap.add_argument("--window", type=float, default=4.0, help="window length, s (default 4)")
    args = ap.parse_args()
    try:
        esc = read_flight(args.flight).esc
    except FactorwindError as exc:
        print(f"rotor_departures: {exc}", file=sys.stderr)
        return 2
    if esc is None or esc.current is None:
        raise SystemExit(f"rotor_departures: {args.flight}: no /esc motor current; nothing to compare")
    rel = relative_torque_coefficients(esc.current, esc.rotor_speed)
    t = esc.t - esc.t[0]
    mean = rel.mean(axis=0)
    names = " | ".join(f"rotor {k + 1}" for k in range(rel.shape[1]))
    print(f"| window [s] | {names} |")
    print("|---|" + "---|" * rel.shape[1])
    for start in args.at:
        m = (t >= start) & (t < start + args.window)
        if not m.any():
            print(f"| {start:.0f}–{start + args.window:.0f} | (no /esc samples) |")
            continue
        vals = " | ".join(f"{v:.3f}" for v in rel[m].mean(axis=0) / mean)
        print(f"| {start:.0f}–{start + args.window:.0f} | {vals} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
