"""Self-calibration without wind truth against calibration with it (issue 6), on a mismatched hexacopter.

    python scripts/bench_self_calibration.py                  # seeds 21 22 23, 300 s flights
    python scripts/bench_self_calibration.py --seeds 21 --duration 120
    python scripts/bench_self_calibration.py --ideal          # no other mismatch (Mismatch.none())

The simulated vehicle has 20 % more linear drag and a figure of merit of 0.7
where its file says 0.6, plus the simulator's default mismatch (airframe
quadratic drag, 3 % figure-of-merit drift), or with ``--ideal`` nothing else
(``Mismatch.none()``: only the coefficients differ, as in issue 6's text).  Each seed flies the
``calibration-legs`` scenario; every row estimates that flight with
``method="smooth"``:

* ``true vehicle``: the simulated vehicle's own file (no quadratic drag in it);
* ``calibrated (truth)``: ``calibrate`` on a separate 300 s ``paper-training``
  flight of the same vehicle with its wind truth (seed 41), then the file + calibration;
* ``file``: the nominal file, nothing calibrated;
* ``self-cal drag``: the file, drag scale and quadratic drag estimated in the graph
  (horizontal wind from drag, power vertical only: the default split);
* ``self-cal drag+FM``: also the per-rotor power gains (figure of merit), prior σ 0.2,
  power informing the horizontal too, ESC low-pass 1 Hz; the gains walk as the simulated
  figure of merit drifts (the estimator's defaults), or nearly not at all with ``--ideal``.

Prints per row horizontal and vertical RMSE (m/s), 2σ coverage N/E/D, the
estimated horizontal drag scales and mean power gain with σ (truth: 1.2 and
0.6 / 0.7 = 0.857), and each RMSE relative to ``calibrated (truth)``.
"""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

import numpy as np

from factorwind.calibration import calibrate
from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.evaluation import metrics
from factorwind.flightlog import read_flight
from factorwind.sim import Mismatch, simulate
from factorwind.vehicle import bundled_vehicle_path, vehicle_from_toml

# drag self-calibration keeps the default split (horizontal from drag): with an unknown figure of
# merit the power factors' horizontal information is biased and drags the drag scale along
SELF_CAL = dict(drag_sigma_rel=0.03)
# free gains want a narrower ESC low-pass: their bias grows with the noise bandwidth (true vehicle, ideal,
# seed 21: common gain -0.6 / -1.5 / -2.6 % at 1 / 2 / 4 Hz)
GAINS = dict(power_gain_sigma=0.2, hold_power_gains=False, power_horizontal=True, esc_cutoff=1.0)
# the gains walk as the simulated figure of merit does: the estimator's defaults (3 %, 60 s drift per rotor:
# 6e-3/√s each, 2.5e-3/√s for their mean) with the default mismatch; nearly still in the ideal case (no drift)
DRIFT_WALKS = dict(power_gain_walk=6e-3, power_gain_common_walk=2.5e-3)
STILL_WALKS = dict(power_gain_walk=1e-3, power_gain_common_walk=1e-4)


def hexa(drag_scale: float, fm: float):
    text = bundled_vehicle_path("tomic2016-hexa").read_text()
    text = re.sub(r"figure_of_merit = [0-9.]+", f"figure_of_merit = {fm}", text)
    text = text.replace("linear = [-1.5e-4, -1.5e-4, -0.5e-4]",
                        f"linear = [{-1.5e-4 * drag_scale}, {-1.5e-4 * drag_scale}, {-0.5e-4 * drag_scale}]")
    return vehicle_from_toml(text, f"hexa drag x{drag_scale} FM {fm}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[21, 22, 23])
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--ideal", action="store_true", help="no model mismatch beyond the coefficients")
    args = ap.parse_args()
    mismatch = Mismatch.none() if args.ideal else None
    walks = STILL_WALKS if args.ideal else DRIFT_WALKS
    truth, file = hexa(1.2, 0.7), hexa(1.0, 0.6)
    with tempfile.TemporaryDirectory() as tmp:
        train = Path(tmp) / "train.mcap"
        simulate("paper-training", vehicle=truth, seed=41, duration=300.0, mismatch=mismatch).write(train)
        cal, _ = calibrate([read_flight(train)], vehicle=file)
        print(f"{'seed':>4} {'row':20} {'horiz':>6} {'vert':>6} {'2σ N/E/D':>15} {'drag scale x, y':>22} "
              f"{'mean gain (σ per rotor)':>23} {'horiz/ref':>9} {'vert/ref':>8}")
        for seed in args.seeds:
            path = Path(tmp) / f"legs{seed}.mcap"
            legs = simulate("calibration-legs", vehicle=truth, seed=seed, duration=args.duration, mismatch=mismatch)
            legs.write(path)
            flight = read_flight(path)
            noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
            rows = {
                "true vehicle": dict(vehicle=truth, cfg={}),
                "calibrated (truth)": dict(vehicle=file, calibration=cal, cfg=cal.config_changes()),
                "file": dict(vehicle=file, cfg={}),
                "self-cal drag": dict(vehicle=file, cfg=SELF_CAL | dict(self_calibration=("force_bias", "drag"))),
                "self-cal drag+FM": dict(vehicle=file, cfg=SELF_CAL | GAINS | walks | dict(
                    self_calibration=("force_bias", "drag", "power_gain"))),
            }
            ref = None
            for name, kw in rows.items():
                cfg = EstimatorConfig(noise=noise, **kw.pop("cfg"))
                s = estimate(flight, method="smooth", config=cfg, **kw)
                m = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind, skip=5)
                h, v = float(np.hypot(*m["rmse"][:2])), float(m["rmse"][2])
                if name == "calibrated (truth)":
                    ref = (h, v)
                c = s.summary.get("calibration", {})
                drag = c.get("drag_scale")
                drag_s = ", ".join(f"{drag['value'][i]:.3f}±{drag['sigma'][i]:.3f}" for i in (0, 1)) if drag else "-"
                gain = c.get("power_gain")
                gain_s = f"{np.mean(gain['value']):.3f} (σ {np.mean(gain['sigma']):.3f})" if gain else "-"
                cov = "/".join(f"{x:.2f}" for x in m["coverage_2sigma"])
                rel = f"{h / ref[0]:9.2f} {v / ref[1]:8.2f}" if ref else f"{'':9} {'':8}"
                print(f"{seed:4d} {name:20} {h:6.3f} {v:6.3f} {cov:>15} {drag_s:>22} {gain_s:>23} {rel}", flush=True)


if __name__ == "__main__":
    main()
