"""``factorwind demo``: simulate, calibrate, estimate, evaluate and plot on the bundled sample flight."""

from __future__ import annotations

import sys

NAME = "demo"
HELP = "run the whole pipeline on the bundled sample flight (under a minute)"
DESCRIPTION = (
    "Simulate a short paper-training flight and calibrate on it, estimate the wind of the bundled "
    "paper-validation sample flight online and smoothed, evaluate against its true wind and write "
    "a plot with ±2σ bands. Outputs go to --output (default out/demo)."
)


def add_arguments(p):
    p.add_argument("-o", "--output", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--flight", help="use this flight instead of the bundled sample (needs /wind/truth)")
    p.add_argument("--simulate", action="store_true", help="simulate a fresh validation flight instead")


def run(args):
    from factorwind.demo import run_demo

    run_demo(args.output, flight_path=args.flight, simulate_flight=args.simulate,
             log=lambda msg: print(msg, file=sys.stderr), progress=sys.stderr.isatty())
    return 0
