"""Where a free figure of merit's bias comes from: rotor-speed noise through the joint solve (docs/calibration.md).

    python scripts/diagnose_gain_bias.py                 # seed 21, 150 s calibration-legs, true vehicle
    python scripts/diagnose_gain_bias.py --seed 11 --duration 300

The true vehicle (the hexacopter of bench_self_calibration.py with figure of merit 0.6 on every rotor, the
file the simulator flies; nothing mismatched, ``Mismatch.none()``) is estimated
with its per-rotor power gains free and nearly constant (true value 1), smoothing, at ESC low-passes of
1, 2 and 4 Hz, for the simulator's default sensor noise and with one noise source removed at a time.
Prints per variant and cutoff:

* ``solved gain``: the mean of the gains the joint solve (wind + gains + force bias) finds;
* ``fit at truth``: the weighted least-squares gain of measured against modelled power with the wind
  held at its true value (what the data say when the wind is known);
* the vertical wind RMSE of the joint solve, m/s.

A bias that grows with the cutoff in ``solved gain`` while ``fit at truth`` stays 1 is made by the
solve, not carried by the data.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from bench_self_calibration import hexa  # scripts/ is on the path when run as a script

from factors.momentum import NORMAL
from factors.power_factor import power_model
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.estimation.measurements import build_inputs
from factorwind.evaluation import metrics
from factorwind.flightlog import read_flight
from factorwind.sim import Mismatch, simulate
from factorwind.sim.sensors import SensorNoise as SimNoise

CUTOFFS = (1.0, 2.0, 4.0)
# free gains, nearly constant over the flight (the coefficients do not drift here)
GAINS = {"calibration.states": ("force_bias", "power_gain"), "calibration.power_gain_sigma": 0.2,
         "calibration.hold_power_gains": False, "power.horizontal": True, "calibration.power_gain_walk": 2e-4,
         "calibration.power_gain_common_walk": 3e-5}


def variants() -> dict[str, SimNoise]:
    default = SimNoise()
    return {
        "default noise": default,
        "no speed noise": replace(default, rotor_speed_sigma=0.0),
        "no current noise": replace(default, current_sigma=0.0, current_resolution=0.0),
        "no ESC noise": replace(default, rotor_speed_sigma=0.0, current_sigma=0.0, current_resolution=0.0),
    }


def fit_at_truth(flight, vehicle, cfg) -> float:
    """Weighted LS gain of measured on modelled power, the model evaluated at the true wind."""
    inputs = build_inputs(flight, vehicle, cfg, causal=False)
    truth = np.column_stack([np.interp(inputs.t_mid, flight.wind_truth.t, flight.wind_truth.wind[:, i])
                             for i in range(3)])
    num = den = 0.0
    for k, block in enumerate(inputs.power):
        if block is None:
            continue
        p, _, state = power_model(replace(block, horizontal=True), truth[k])
        ok = state == NORMAL
        w = 1.0 / block.sigma[ok] ** 2
        num += float(np.sum(w * block.p_meas[ok] * p[ok]))
        den += float(np.sum(w * p[ok] ** 2))
    return num / den


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--duration", type=float, default=150.0)
    args = ap.parse_args()
    vehicle = hexa(1.0, 0.6)
    print(f"{'variant':18} {'ESC low-pass':>12} {'solved gain':>11} {'fit at truth':>12} {'vertical RMSE':>13}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, sim_noise in variants().items():
            path = Path(tmp) / "legs.mcap"
            simulate("calibration-legs", vehicle=vehicle, seed=args.seed, duration=args.duration,
                     mismatch=Mismatch.none(), sensor_noise=sim_noise).write(path)
            flight = read_flight(path)
            noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
            for cutoff in CUTOFFS:
                cfg = EstimatorConfig(noise=noise).with_settings(GAINS | {"power.esc_cutoff": cutoff})
                s = estimate(flight, method="smooth", vehicle=vehicle, config=cfg)
                m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5)
                gain = float(np.mean(s.summary.calibration["power_gain"].value))
                print(f"{name:18} {cutoff:9.0f} Hz {gain:11.4f} {fit_at_truth(flight, vehicle, cfg):12.4f} "
                      f"{m['rmse'][2]:13.3f}", flush=True)


if __name__ == "__main__":
    main()
