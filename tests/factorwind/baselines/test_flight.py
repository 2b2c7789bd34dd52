"""The baselines on simulated flight logs: run_baseline and the estimate command's baseline methods.

The easy case: a yawing hover in a constant wind with perfect sensors and no model mismatch,
calibrated on a 60 s training flight simulated the same way.  There the linear drag inversion,
the power NLS and the combined estimator are exact; the RBF inversion is as good as its fit
and PX4's filter as its (slow, PX4-default) time constant allows.
"""

import dataclasses

import numpy as np
import pytest

from factorwind.baselines import VERTICAL_VARIANCE
from factorwind.baselines.flight import BASELINES, TOPIC_PREFIX, run_baseline
from factorwind.calibration import calibrate
from factorwind.cli import main
from factorwind.errors import EstimationError
from factorwind.flightlog import read_flight
from factorwind.sim import simulate, trajectory
from factorwind.sim.mismatch import Mismatch
from factorwind.sim.scenarios import HOVER_POSITION, Scenario, ScenarioSetup
from factorwind.sim.sensors import SensorNoise
from factorwind.sim.wind import ConstantWind

pytestmark = pytest.mark.slow  # every baseline on a simulated flight: ~10 s of set-up

WIND = np.array([2.5, -1.0, 0.5])  # NED, m/s
PERFECT = dict(sensor_noise=SensorNoise.none(), mismatch=Mismatch.none())
STEADY = Scenario(
    "steady-yaw",
    "yawing hover (0.4 rad/s) in a constant wind",
    "tomic2016-hexa",
    30.0,
    lambda t, rng, vehicle: ScenarioSetup(
        ConstantWind(WIND), trajectory.hover(t, HOVER_POSITION, rates=(0.4,))
    ),
)
# |error| bounds (m/s) on the horizontal after the first 5 s
HORIZONTAL_TOLERANCE = {
    "drag-linear": 0.02,
    "power-nls": 0.02,
    "combined": 0.02,
    "drag-rbf": 1.0,
    "combined-rbf": 1.0,
    "px4-ekf": 0.6,
}


@pytest.fixture(scope="module")
def calibration():
    training = simulate("paper-training", seed=3, duration=60.0, **PERFECT).flight()
    return calibrate([training])[0]


@pytest.fixture(scope="module")
def steady():
    return simulate(STEADY, seed=1, duration=30.0, **PERFECT)


@pytest.fixture(scope="module")
def series(steady, calibration):
    flight = steady.flight()
    return {m: run_baseline(flight, m, calibration=calibration, stride=0.5) for m in BASELINES}


@pytest.mark.parametrize("method", BASELINES)
def test_each_baseline_finds_the_steady_wind(series, method):
    s = series[method]
    late = s.t > 5.0
    error = s.wind[late] - WIND
    assert np.all(np.isfinite(s.wind[:, :2]))
    assert np.max(np.abs(error[:, :2])) < HORIZONTAL_TOLERANCE[method]
    assert s.topic == TOPIC_PREFIX + method and s.covariance.shape == (len(s.t), 3, 3)
    assert s.summary.horizontal_only == (method in ("drag-linear", "px4-ekf"))
    assert s.summary.real_time_factor > 1.0


def test_vertical_and_covariance_say_what_each_method_estimates(series):
    assert np.all(np.isnan(series["drag-linear"].wind[:, 2]))
    for method in ("power-nls", "combined"):
        late = series[method].t > 5.0
        assert np.max(np.abs(series[method].wind[late, 2] - WIND[2])) < 0.02
    for method in BASELINES[:-1]:
        assert np.all(np.isnan(series[method].covariance))
    px4 = series["px4-ekf"]
    assert np.all(px4.wind[:, 2] == 0.0) and np.all(px4.covariance[:, 2, 2] == VERTICAL_VARIANCE)
    assert np.all(np.linalg.eigvalsh(px4.covariance[:, :2, :2]) > 0)
    assert abs(px4.wind[-1, 0] - WIND[0]) < 0.3  # PX4's default filter has converged by the end


def test_missing_inputs_are_one_clear_error(steady, calibration):
    flight = steady.flight()
    with pytest.raises(EstimationError, match="calibration with RBF weights"):
        run_baseline(flight, "drag-rbf")
    with pytest.raises(EstimationError, match="calibration with RBF weights"):
        run_baseline(flight, "combined-rbf", calibration=dataclasses.replace(calibration, rbf=None))
    with pytest.raises(EstimationError, match="expected one of"):
        run_baseline(flight, "kalman")
    no_esc = dataclasses.replace(flight, esc=None)
    with pytest.raises(EstimationError, match="/esc is missing"):
        run_baseline(no_esc, "power-nls", calibration=calibration)
    with pytest.raises(EstimationError, match="shorter than one window"):
        run_baseline(flight, "drag-linear", calibration=calibration, window=60.0)


@pytest.fixture(scope="module")
def files(steady, calibration, tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    steady.write(folder / "steady.mcap")
    calibration.write(folder / "cal.toml")
    return folder


def test_cli_names_the_missing_calibration_in_one_line(files, capsys):
    flight, out = str(files / "steady.mcap"), files / "rbf.mcap"
    assert main(["estimate", flight, "--method", "drag-rbf", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "drag-rbf: needs a calibration with RBF weights" in err
    assert not out.exists()
    assert main(["estimate", flight, "--method", "kalman", "-o", str(out)]) == 2
    assert "px4-ekf" in capsys.readouterr().err


def _cli(files, out):
    return main(
        ["estimate", str(files / "steady.mcap"), "--method", "px4-ekf,drag-linear", "--calibration",
         str(files / "cal.toml"), "-o", str(out), "--quiet"]
    )  # fmt: skip


def test_cli_writes_each_baseline_topic(files):
    out = files / "baselines.mcap"
    assert _cli(files, out) == 0
    written = read_flight(out, required=())
    assert TOPIC_PREFIX + "px4-ekf" in written.estimates
