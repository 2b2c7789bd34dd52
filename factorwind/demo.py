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

import threading
import time
from pathlib import Path

from factorwind.errors import FactorwindError

SAMPLE = Path(__file__).resolve().parent.parent / "datasets" / "sample-flight.mcap"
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


class StepBar:
    """A progress bar over named steps, moving with the time each step is expected to take.

    The bar exists from the first second; within a step it advances with the clock up to
    95 % of the step's weight, so tqdm's rate (weight per second) gives an ETA throughout.
    ``enabled`` False: no bar, ``log`` lines only; ``file``: where the bar goes (default stderr).
    """

    def __init__(self, steps: dict[str, float], enabled: bool, log=print, file=None):
        self.steps, self.log, self.bar = steps, log, None
        self._done, self._current, self._started = 0.0, None, time.monotonic()
        self._t0 = self._started
        self._lock, self._stop = threading.Lock(), threading.Event()
        if enabled:
            import shutil

            from tqdm import tqdm

            # a terminal that reports no size (some ptys) would get an empty bar: 80 columns then
            self.bar = tqdm(total=sum(steps.values()), desc="demo", leave=False, mininterval=0.2, file=file,
                            ncols=shutil.get_terminal_size().columns, nrows=shutil.get_terminal_size().lines,
                            bar_format="{desc}|{bar}| {elapsed} elapsed")
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()

    def step(self, name: str, message: str | None = None) -> None:
        """Start step ``name`` (a key of ``steps``), finishing the one before."""
        with self._lock:
            if self._current is not None:
                self._done += self.steps[self._current]
            self._current, self._started = name, time.monotonic()
            if self.bar is not None:
                self._move()
        if message:
            self.say(message)

    def say(self, message: str) -> None:
        """A log line that does not break the bar."""
        if self.bar is not None:
            self.bar.write(message, file=self.bar.fp)
        else:
            self.log(message)

    def close(self) -> None:
        self._stop.set()
        if self.bar is not None:
            self._thread.join()
            self.bar.close()

    def _move(self) -> None:
        names, total = list(self.steps), sum(self.steps.values())
        weight = self.steps.get(self._current, 0.0)
        n = self._done + min(time.monotonic() - self._started, 0.95 * weight)
        elapsed = time.monotonic() - self._t0
        # the weights' seconds, scaled by how fast the finished steps went on this machine
        pace = elapsed / n if self._done > 0 and n > 0 else 1.0
        eta = max(0.0, (total - n) * pace)
        step = f"step {names.index(self._current) + 1}/{len(names)} {self._current}" if self._current else ""
        self.bar.n = n
        self.bar.set_description_str(f"demo {100 * n / total:3.0f}% {step}, ~{int(eta) // 60}:{int(eta) % 60:02d} "
                                     "left ", refresh=False)
        self.bar.refresh()

    def _tick(self) -> None:
        while not self._stop.wait(0.5):
            with self._lock:
                self._move()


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
            f"{flight_path or SAMPLE}: sample flight not found (run from a checkout, or pass --flight)")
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
        raise FactorwindError(f"{flight_path}: sample flight not found (run from a checkout, or pass --flight)")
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
    cfg = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")),
                          **cal.config_changes())
    series = []
    for method, step in (("online", "estimate online"), ("smooth", "estimate smoothed")):
        bar.step(step)
        s = estimate(flight, method=method, config=cfg, calibration=cal)
        bar.say(f"{method}: {s.summary['states']} wind states, real-time factor {s.summary['real_time_factor']:.0f}x")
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
