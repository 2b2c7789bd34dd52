"""The recording process: what it is sent is in the file it closes; a bad target is one line, an abort no file."""

import numpy as np
import pytest

from factorwind.errors import FlightLogError
from factorwind.estimation import SensorNoise
from factorwind.flightlog import read_flight
from factorwind.live.recorder import Recorder
from factorwind.vehicle import bundled_vehicle


def _vehicle():
    return bundled_vehicle("tomic2016-hexa")


def _batch(t0: float, n: int, rotors: int) -> dict:
    t = t0 + 0.01 * np.arange(n)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return {"imu": {"t": t, "accel": np.tile([0.0, 0.0, -9.81], (n, 1)), "gyro": np.zeros((n, 3))},
            "esc": {"t": t, "rotor_speed": np.full((n, rotors), 400.0), "current": np.full((n, rotors), 5.0)},
            "pose": {"t": t, "position": np.zeros((n, 3)), "velocity": np.zeros((n, 3)), "orientation": q}}


def test_the_recording_process_writes_what_it_was_sent(tmp_path):
    vehicle = _vehicle()
    out = tmp_path / "rec.mcap"
    rec = Recorder(out, vehicle, SensorNoise(), {"mavlink_url": "udpin:test"}, background=True)
    rec.samples(_batch(1.0, 50, vehicle.n_rotors))
    rec.samples(_batch(1.5, 50, vehicle.n_rotors))
    rec.estimate(1.1, np.array([1.0, -2.0, 0.5]), np.eye(3) * 0.04)
    rec.close()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    f = read_flight(out, required=("/imu", "/pose", "/esc", "/wind/estimate"))
    assert len(f.imu.t) == len(f.esc.t) == len(f.pose.t) == 100
    w = f.series("/wind/estimate")
    np.testing.assert_allclose(w.wind[0], [1.0, -2.0, 0.5])
    np.testing.assert_allclose(w.covariance[0], np.eye(3) * 0.04)
    assert rec.counts == {"/imu": 100, "/pose": 100, "/esc": 100, "/wind/estimate": 1}


@pytest.mark.slow  # two recording processes started: several s on a loaded machine
def test_a_missing_folder_is_one_line_and_an_abort_leaves_nothing(tmp_path):
    vehicle = _vehicle()
    with pytest.raises(FlightLogError, match="does not exist") as info:
        Recorder(tmp_path / "no" / "rec.mcap", vehicle, SensorNoise(), background=True)
    assert "\n" not in str(info.value)
    rec = Recorder(tmp_path / "rec.mcap", vehicle, SensorNoise(), background=True)
    rec.samples(_batch(1.0, 10, vehicle.n_rotors))
    rec.abort()
    assert list(tmp_path.iterdir()) == []
