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
from factorwind.progress import StepBar

# the repository's datasets/sample-flight.mcap, which an installed package carries as package data
SAMPLE = Path(__file__).resolve().parent / "data" / "sample-flight.mcap"
TRAINING = dict(scenario="paper-training", seed=7, duration=180.0)
STEPS = {
    "start": 4.0,
    "simulate the validation flight": 4.0,
    "simulate the training flight": 10.0,
    "calibrate": 4.0,
    "estimate online": 8.0,
    "estimate smoothed": 6.0,
    "evaluate and plot": 4.0,
}
"""The demo's steps with their rough seconds on a two-core machine: the progress bar's weights (and so its ETA)."""


def run_demo(out_dir, *, flight_path=None, simulate_flight=False, log=print, progress: bool = False) -> dict:
    """Run the demo into ``out_dir``; returns the evaluation metrics per topic.

    All outputs (training flight, calibration, estimates MCAP and CSV, plot; and the
    simulated validation flight) are checked first and renamed into place together at
    the end: a failure leaves the folder's earlier files as they were.  ``progress``: a
    bar on stderr from the first second, with the step, elapsed time and ETA.
    """
    from factorwind.outputs import OutputSet

    out = Path(out_dir)
    if not simulate_flight and not Path(flight_path or SAMPLE).exists():
        raise FactorwindError(
            f"{flight_path or SAMPLE}: sample flight not found (reinstall factorwind, or pass --flight)")
    steps = {k: v for k, v in STEPS.items() if simulate_flight or k != "simulate the validation flight"}
    bar = StepBar(steps, progress, log)
    try:
        with OutputSet() as outs:
            outs.add_folder(out, "-o")
            paths = {name: out / name for name in ("training-flight.mcap", "calibration.toml", "wind.mcap",
                                                   "wind.csv", "wind.png")}
            if simulate_flight:
                paths["validation-flight.mcap"] = out / "validation-flight.mcap"
            tmp = {name: outs.add(path, "-o") for name, path in paths.items()}
            bar.step("start")
            results = _run(bar, paths, tmp, flight_path, simulate_flight)
    finally:
        bar.close()
    return results


def _run(bar, paths, tmp, flight_path, simulate_flight) -> dict:
    from factorwind.calibration import calibrate
    from factorwind.commands.evaluate import evaluate_files, power_panel
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.estimation.output import write_csv, write_estimates
    from factorwind.evaluation import format_table
    from factorwind.flightlog import read_flight
    from factorwind.plots import plot_wind
    from factorwind.sim import simulate

    if simulate_flight:
        bar.step("simulate the validation flight", "simulating a 60 s paper-validation flight (seed 1) ...")
        simulate("paper-validation", seed=1, duration=60.0).write(tmp["validation-flight.mcap"])
        flight_path = tmp["validation-flight.mcap"]
    flight_path = Path(flight_path or SAMPLE)
    if not flight_path.exists():
        raise FactorwindError(f"{flight_path}: sample flight not found (reinstall factorwind, or pass --flight)")
    shown_flight = paths["validation-flight.mcap"] if simulate_flight else flight_path

    bar.step("simulate the training flight",
             f"simulating a {TRAINING['duration']:.0f} s {TRAINING['scenario']} flight (seed {TRAINING['seed']}) "
             "for calibration ...")
    simulate(TRAINING["scenario"], seed=TRAINING["seed"], duration=TRAINING["duration"]).write(
        tmp["training-flight.mcap"])
    bar.step("calibrate")
    training = read_flight(tmp["training-flight.mcap"], required=("/imu", "/pose", "/esc", "/wind/truth"))
    training.path = paths["training-flight.mcap"]
    cal, _ = calibrate([training])
    cal.write(tmp["calibration.toml"])
    bar.say(f"calibrated: {paths['calibration.toml']}")

    flight = read_flight(flight_path, required=("/imu", "/pose", "/esc"))
    flight.path = shown_flight  # the name the estimate file records as its source
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))).with_settings(
        cal.config_changes())
    series = []
    for method, step in (("online", "estimate online"), ("smooth", "estimate smoothed")):
        bar.step(step)
        s = estimate(flight, method=method, config=cfg, calibration=cal)
        bar.say(f"{method}: {s.summary.states} wind states, real-time factor {s.summary.real_time_factor:.0f}x")
        series.append(s)
    bar.step("evaluate and plot")
    write_estimates(tmp["wind.mcap"], series, flight, cfg)
    write_csv(tmp["wind.csv"], series)
    est, truth, shift, results = evaluate_files(tmp["wind.mcap"], flight_path)
    bar.say(format_table(results))
    plot_wind(tmp["wind.png"], {k: (s.t + shift, s.wind, s.covariance) for k, s in est.estimates.items()},
              truth=(truth.wind_truth.t, truth.wind_truth.wind), power=power_panel(truth),
              title=f"{shown_flight.name}: factor-graph wind estimate against its true wind")
    bar.say(f"wrote {paths['wind.mcap']}, {paths['wind.csv']}, {paths['wind.png']}")
    bar.say("the same with the CLI:\n"
            f"  factorwind simulate {TRAINING['scenario']} --seed {TRAINING['seed']} --duration "
            f"{TRAINING['duration']:.0f} -o {paths['training-flight.mcap']}\n"
            f"  factorwind calibrate {paths['training-flight.mcap']} -o {paths['calibration.toml']}\n"
            f"  factorwind estimate {shown_flight} --calibration {paths['calibration.toml']} --method online,smooth "
            f"-o {paths['wind.mcap']}\n"
            f"  factorwind evaluate {paths['wind.mcap']} --truth {shown_flight} --plot {paths['wind.png']}")
    return results
