"""Fixtures shared across the factorwind tests."""

from __future__ import annotations

import shutil
import subprocess
from types import SimpleNamespace

import pytest


@pytest.fixture(scope="session")
def sample_calibrated(tmp_path_factory):
    """The bundled sample flight and a calibration for it (``path``, ``calibration``, ``calibration_path``,
    ``training``, ``folder``), shared by the contract and golden tests.

    The calibration comes from a 60 s simulated training flight (the demo's scenario and seed), fitted
    with its wind truth, so that every method, the RBF baselines included, can run on the sample.
    """
    from factorwind.calibration import calibrate
    from factorwind.demo import SAMPLE, TRAINING
    from factorwind.flightlog import read_flight
    from factorwind.sim import simulate

    folder = tmp_path_factory.mktemp("sample")
    train = folder / "training.mcap"
    simulate(TRAINING["scenario"], seed=TRAINING["seed"], duration=60.0).write(train)
    cal, _ = calibrate([read_flight(train, required=("/imu", "/pose", "/esc", "/wind/truth"))])
    cal_path = folder / "calibration.toml"
    cal.write(cal_path)
    return SimpleNamespace(path=SAMPLE, calibration=cal, calibration_path=cal_path, training=train, folder=folder)


@pytest.fixture
def chattr():
    """``chattr(flag, path)``: set a file attribute (``+i``: immutable, which even root cannot write), or skip
    the test where the machine does not allow it; the tests remove the flag themselves."""
    def run(flag, path):
        if shutil.which("chattr") is None:
            pytest.skip("no chattr on this machine")
        done = subprocess.run(["chattr", flag, str(path)], capture_output=True)
        if done.returncode != 0:
            pytest.skip(f"chattr {flag} not permitted here: {done.stderr.decode().strip()}")

    return run
