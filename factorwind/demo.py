"""The demo: the whole pipeline on the bundled sample flight, in well under a minute.

1. simulate a short ``paper-training`` flight (hovering with yaw rotation
   through known winds, like the paper's identification flights) and
   ``calibrate`` the vehicle's drag, thrust and power models on it;
2. ``estimate`` the wind of the bundled ``paper-validation`` sample flight
   (``datasets/sample-flight.mcap``; or a fresh simulation) online and
   smoothed, with the calibration;
3. ``evaluate`` against the flight's true wind and plot estimate vs truth
   with ±2σ bands and the aerodynamic power panel.
"""

from __future__ import annotations

from pathlib import Path

from factorwind.errors import FactorwindError

# the repository's datasets/sample-flight.mcap, which an installed package carries as package data
SAMPLE = Path(__file__).resolve().parent / "data" / "sample-flight.mcap"
TRAINING = dict(scenario="paper-training", seed=7, duration=180.0)


def run_demo(out_dir, *, flight_path=None, simulate_flight=False, log=print) -> dict:
    """Run the demo into ``out_dir``; returns the evaluation metrics per topic."""
    from factorwind.calibration import calibrate
    from factorwind.commands.evaluate import evaluate_files, power_panel
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.estimation.output import write_csv, write_estimates
    from factorwind.evaluation import format_table
    from factorwind.flightlog import read_flight
    from factorwind.plots import plot_wind
    from factorwind.sim import simulate

    out = Path(out_dir)
    if not simulate_flight and not Path(flight_path or SAMPLE).exists():
        raise FactorwindError(
            f"{flight_path or SAMPLE}: sample flight not found (reinstall factorwind, or pass --flight)")
    out.mkdir(parents=True, exist_ok=True)
    if simulate_flight:
        flight_path = out / "validation-flight.mcap"
        log("simulating a 60 s paper-validation flight (seed 1) ...")
        simulate("paper-validation", seed=1, duration=60.0).write(flight_path)
    flight_path = Path(flight_path or SAMPLE)
    if not flight_path.exists():
        raise FactorwindError(f"{flight_path}: sample flight not found (reinstall factorwind, or pass --flight)")

    train_path = out / "training-flight.mcap"
    log(f"simulating a {TRAINING['duration']:.0f} s {TRAINING['scenario']} flight (seed {TRAINING['seed']}) "
        "for calibration ...")
    simulate(TRAINING["scenario"], seed=TRAINING["seed"], duration=TRAINING["duration"]).write(train_path)
    cal, _ = calibrate([read_flight(train_path, required=("/imu", "/pose", "/esc", "/wind/truth"))])
    cal_path = out / "calibration.toml"
    cal.write(cal_path)
    log(f"calibrated: {cal_path}")

    flight = read_flight(flight_path, required=("/imu", "/pose", "/esc"))
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))).with_settings(
        cal.config_changes())
    series = []
    for method in ("online", "smooth"):
        s = estimate(flight, method=method, config=cfg, calibration=cal)
        log(f"{method}: {s.summary.states} wind states, real-time factor {s.summary.real_time_factor:.0f}x")
        series.append(s)
    wind_path = out / "wind.mcap"
    write_estimates(wind_path, series, flight, cfg)
    write_csv(out / "wind.csv", series)
    est, truth, shift, results = evaluate_files(wind_path, flight_path)
    log(format_table(results))
    plot = out / "wind.png"
    plot_wind(plot, {k: (s.t + shift, s.wind, s.covariance) for k, s in est.estimates.items()},
              truth=(truth.wind_truth.t, truth.wind_truth.wind), power=power_panel(truth),
              title=f"{flight_path.name}: factor-graph wind estimate against truth (bands ±2σ)")
    log(f"wrote {wind_path}, {out / 'wind.csv'}, {plot}")
    log("the same with the CLI:\n"
        f"  factorwind simulate {TRAINING['scenario']} --seed {TRAINING['seed']} --duration "
        f"{TRAINING['duration']:.0f} -o {train_path}\n"
        f"  factorwind calibrate {train_path} -o {cal_path}\n"
        f"  factorwind estimate {flight_path} --calibration {cal_path} --method online,smooth -o {wind_path}\n"
        f"  factorwind evaluate {wind_path} --truth {flight_path} --plot {plot}")
    return results
