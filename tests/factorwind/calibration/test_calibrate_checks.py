"""calibrate: the estimator's force source, a drag-only mode, unit checks, and fits marked unphysical
with what the file then holds (issue 16's measured cases, replayed)."""

import dataclasses
import math

import numpy as np
import pytest

from factorwind.calibration import calibrate, load_calibration
from factorwind.cli import main
from factorwind.flightlog import write_flight
from factorwind.flightlog.flight import Wrench
from factorwind.signals.wrench import control_wrench
from factorwind.sim import simulate
from factorwind.sources import select_sources


@pytest.fixture(scope="module")
def sim():
    return simulate("paper-training", seed=31, duration=30.0)


def _write(sim, path, *, wind=1.0, rotor_speed=1.0, current=1.0, wrench=False):
    f = sim.flight()
    f.wind_truth.wind = f.wind_truth.wind * wind
    if wrench:
        force, _ = control_wrench(sim.vehicle, f.esc.rotor_speed)
        at_imu = np.stack([np.interp(f.imu.t, f.esc.t, force[:, j]) for j in range(3)], 1)
        f.external_wrench = Wrench(f.imu.t, t_ns=f.imu.t_ns, force=sim.vehicle.mass * f.imu.accel - at_imu,
                                   torque=np.zeros_like(at_imu))
    f.esc.rotor_speed = f.esc.rotor_speed * rotor_speed
    f.esc.current = f.esc.current * current
    write_flight(path, f)
    return str(path)


def test_wrong_wind_truth_gives_fits_marked_unphysical_and_the_file_holds_what_the_report_says(sim, tmp_path,
                                                                                                 capsys):
    flight = _write(sim, tmp_path / "f.mcap", wind=-1.0)  # the truth of another flight, in effect
    out = tmp_path / "cal.toml"
    assert main(["calibrate", flight, "-o", str(out)]) == 0
    report = capsys.readouterr().out
    assert "D_xx (fitted +" in report and "positive: drag would push along the airspeed (unphysical)" in report
    assert "negative: a negative ballistic coefficient is unphysical" in report
    assert "poor fit: R² 0.00" in report
    assert "R² n/a (a ratio of force to thrust, not a regression)" in report
    assert "R² nan" not in report and "condition nan" not in report and "nominal value" not in report
    cal, v = load_calibration(out), sim.vehicle
    for i, axis in enumerate("xyz"):
        if f"D_{axis}{axis} (fitted +" in report:  # the row the report says the file holds
            np.testing.assert_allclose(cal.drag_linear[i], v.drag.linear[i])
    assert np.all(cal.px4_bcoef == 1000.0)  # the file holds what the report says: no airframe drag
    assert "the file holds BCOEF_X = 1000 kg/m² (no airframe drag)" in report
    if "CdS_z (fitted" in report:
        assert cal.drag_quadratic_area[2] == 0.0


def test_rotor_speed_in_rpm_is_refused_before_a_figure_of_merit_is_fitted(sim, tmp_path, capsys):
    flight = _write(sim, tmp_path / "rpm.mcap", rotor_speed=60 / (2 * math.pi))
    out = tmp_path / "cal.toml"
    assert main(["calibrate", flight, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "it looks like rpm instead of rad/s" in err[0], err
    assert not out.exists()


def test_zero_current_calibrates_drag_only_and_writes_no_figure_of_merit(sim, tmp_path, capsys):
    flight = _write(sim, tmp_path / "zero.mcap", current=0.0)
    out = tmp_path / "cal.toml"
    assert main(["calibrate", flight, "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert "sources: drag" in captured.err and "zero throughout (not measured)" in captured.err
    assert "figure_of_merit (a flight has no usable" not in captured.out
    assert "not determined: figure_of_merit (a drag-only calibration (sources: drag)); the file holds no " \
           "[power] table" in captured.out
    cal = load_calibration(out)
    assert cal.figure_of_merit is None and cal.drag_linear is not None
    assert main(["calibrate", flight, "--sources", "power,drag", "-o", str(tmp_path / "p.toml")]) == 2
    assert "source power cannot be used" in capsys.readouterr().err


def test_drag_only_needs_no_motor_model(sim, tmp_path):
    v = sim.vehicle
    bare = dataclasses.replace(v, rotors=tuple(dataclasses.replace(r, k_q0=float("nan"), k_q1=float("nan"),
                                                                   figure_of_merit=float("nan"))
                                               for r in v.rotors))
    used, choice = select_sources(sim.flight(), bare, sources=None, force_source=None)
    assert choice.sources == ("drag",)
    assert any("has no motor model (k_q0, figure_of_merit)" in n for n in choice.notes)
    cal, report = calibrate([used], bare, sources=choice.sources)
    assert cal.figure_of_merit is None and np.all(np.isfinite(cal.drag_linear))
    assert np.all(np.diag(cal.drag_linear) < 0)


def test_calibrate_uses_the_external_wrench_as_estimate_does(sim, tmp_path, capsys):
    flight = _write(sim, tmp_path / "w.mcap", wrench=True)
    assert main(["calibrate", flight, "--sources", "drag", "-o", str(tmp_path / "cal.toml")]) == 0
    captured = capsys.readouterr()
    assert "force: /external_wrench" in captured.err
    assert "c_t_scale (the force came from /external_wrench, which holds no thrust to scale)" in captured.out
    assert main(["calibrate", flight, "--sources", "drag", "--force-source", "esc", "-o",
                 str(tmp_path / "c2.toml")]) == 0
    captured = capsys.readouterr()
    assert "thrust from /esc" in captured.err and "c_t_scale (found" in captured.out


def test_a_figure_of_merit_above_one_is_not_written(sim, tmp_path, capsys):
    # a current reading 0.3 of the truth passes the unit check (within 5x) but makes the rotors look too good
    flight = _write(sim, tmp_path / "low.mcap", current=0.3)
    out = tmp_path / "cal.toml"
    assert main(["calibrate", flight, "-o", str(out)]) == 0
    report = capsys.readouterr().out
    assert "not determined: figure_of_merit (fitted figure of merit" in report and "> 1" in report
    assert "the current reads low (mA instead of A?)" in report and "the file holds the vehicle's" in report
    cal = load_calibration(out)
    assert np.all(cal.figure_of_merit <= 1.0)
    np.testing.assert_allclose(cal.figure_of_merit, sim.vehicle.figure_of_merit)
