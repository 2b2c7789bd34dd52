"""The calibration file carries the per-flight force errors the fit measured over its flights (the horizontal
force-bias spread and the vertical force error), estimate uses them unless --set says otherwise, and files
written before they existed still read."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from factorwind.calibration import calibrate, load_calibration
from factorwind.calibration.fit import per_flight_errors
from factorwind.cli import main
from factorwind.errors import CalibrationError
from factorwind.flightlog import read_flight
from factorwind.sim import simulate

VEHICLE = SimpleNamespace(mass=2.0, weight=2.0 * 9.81)


def _residuals(biases, n=50, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    return np.concatenate([np.tile(b, (n, 1)) + noise * rng.standard_normal((n, 3)) for b in biases])


def test_the_bias_spread_is_the_rms_of_the_flights_mean_horizontal_residuals():
    biases = np.array([[0.02, -0.04, 0.1], [-0.06, 0.0, -0.1], [0.04, 0.04, 0.1]])  # N
    res = _residuals(biases)
    spread, vertical = per_flight_errors(res, [50, 50, 50], VEHICLE, fitted_bias=np.array([False, False]))
    assert spread == pytest.approx(np.sqrt(np.mean(biases[:, :2] ** 2)) / VEHICLE.mass)
    assert vertical == pytest.approx(0.1 / VEHICLE.weight)
    # with a common bias fitted, the deviations from it lose a degree of freedom and a new flight carries
    # the common bias's own error too
    fitted, _ = per_flight_errors(res, [50, 50, 50], VEHICLE, fitted_bias=np.array([True, True]))
    assert fitted == pytest.approx(spread * np.sqrt(3 / 2 * (1 + 1 / 3)))


def test_one_flight_cannot_show_a_per_flight_error():
    assert per_flight_errors(_residuals([[0.1, 0.1, 0.1]]), [50], VEHICLE, np.array([True, True])) == (None, None)


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    d = tmp_path_factory.mktemp("flights")
    for name, seed in (("a", 41), ("b", 42)):
        simulate("paper-training", seed=seed, duration=15.0).write(d / f"{name}.mcap")
    simulate("paper-validation", seed=43, duration=10.0).write(d / "val.mcap")
    return d


def test_calibrate_writes_them_from_two_flights_and_not_from_one(flights, tmp_path):
    two, _ = calibrate([read_flight(flights / "a.mcap"), read_flight(flights / "b.mcap")], sources=("drag",))
    assert 0 < two.force_bias_sigma < 1 and 0 < two.thrust_sigma_rel < 0.1
    two.write(tmp_path / "cal.toml")
    back = load_calibration(tmp_path / "cal.toml")
    assert back.force_bias_sigma == pytest.approx(two.force_bias_sigma)
    assert back.thrust_sigma_rel == pytest.approx(two.thrust_sigma_rel)
    assert back.config_changes()["calibration.accel_bias_sigma"] == pytest.approx(two.force_bias_sigma)
    assert back.config_changes()["drag.thrust_sigma_rel"] == pytest.approx(two.thrust_sigma_rel)
    one, _ = calibrate([read_flight(flights / "a.mcap")], sources=("drag",))
    assert one.force_bias_sigma is None and one.thrust_sigma_rel is None
    assert "[uncertainty]" not in one.to_toml()


def test_a_file_without_them_still_reads_and_a_bad_one_names_the_field(tmp_path):
    old = tmp_path / "old.toml"
    old.write_text('format = "factorwind.calibration/1"\nvehicle = "v"\nrotors = 4\n[drag]\nsigma = [0.1, 0.1, 0.2]\n')
    cal = load_calibration(old)
    assert cal.force_bias_sigma is None and cal.thrust_sigma_rel is None
    assert set(cal.config_changes()) == {"drag.sigma", "drag.sigma_rel"}
    bad = tmp_path / "bad.toml"
    bad.write_text(old.read_text() + "[uncertainty]\nforce_bias_sigma = -0.1\n")
    with pytest.raises(CalibrationError, match=r"uncertainty\.force_bias_sigma.*>= 0"):
        load_calibration(bad)


def test_estimate_uses_the_files_vertical_error_unless_set_overrides_it(flights, tmp_path):
    cal, _ = calibrate([read_flight(flights / "a.mcap"), read_flight(flights / "b.mcap")], sources=("drag",))
    cal.write(tmp_path / "cal.toml")
    weight = read_flight(flights / "val.mcap").vehicle.weight
    for extra, want in (([], cal.thrust_sigma_rel), (["--set", "drag.thrust_sigma_rel=0.05"], 0.05)):
        out = tmp_path / "w.mcap"
        assert main(["estimate", str(flights / "val.mcap"), "--calibration", str(tmp_path / "cal.toml"), "--sources",
                     "drag", "--method", "online", "-o", str(out), "--quiet", *extra]) == 0
        summary = json.loads(read_flight(out, required=()).metadata["summary"])["online"]
        assert summary["considered"]["thrust"] == pytest.approx(want * weight)
