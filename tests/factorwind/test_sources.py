"""Sources and force source chosen visibly (issue 16's measured cases, replayed through the CLI)."""

import numpy as np
import pytest

from factorwind.cli import main
from factorwind.flightlog import read_flight, write_flight
from factorwind.flightlog.flight import CollectiveThrust, Wrench
from factorwind.signals.wrench import control_wrench
from factorwind.sim import simulate


@pytest.fixture(scope="module")
def sim():
    return simulate("paper-validation", seed=41, duration=12.0)


def _variant(sim, path, *, rotor_speed=1.0, current=1.0, thrust=False, wrench=False):
    """The simulated flight with its /esc units changed, or /collective_thrust or /external_wrench added."""
    f = sim.flight()
    v = sim.vehicle
    if thrust or wrench:
        force, _ = control_wrench(v, f.esc.rotor_speed)
        if thrust:
            f.collective_thrust = CollectiveThrust(f.esc.t, t_ns=f.esc.t_ns, thrust=force)
        if wrench:
            at_imu = np.stack([np.interp(f.imu.t, f.esc.t, force[:, j]) for j in range(3)], 1)
            f.external_wrench = Wrench(f.imu.t, t_ns=f.imu.t_ns, force=v.mass * f.imu.accel - at_imu,
                                       torque=np.zeros_like(at_imu))
    f.esc.rotor_speed = f.esc.rotor_speed * rotor_speed
    f.esc.current = f.esc.current * current
    write_flight(path, f)
    return str(path)


def _run(capsys, *args):
    code = main(["estimate", *args])
    return code, capsys.readouterr().err


def test_zero_current_leaves_power_out_by_default_and_refuses_it_when_asked(sim, tmp_path, capsys):
    flight = _variant(sim, tmp_path / "zero.mcap", current=0.0)
    out = tmp_path / "o.mcap"
    code, err = _run(capsys, flight, "-o", str(out))
    assert code == 0, err
    assert "sources: drag\n" in err
    assert "power-based estimation left out: /esc current: zero throughout (not measured)" in err
    code, err = _run(capsys, flight, "--sources", "power,drag", "-o", str(tmp_path / "p.mcap"))
    assert code == 2 and "source power cannot be used: /esc current: zero throughout" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "p.mcap").exists()


def test_rotor_speed_in_rpm_is_refused_naming_the_unit(sim, tmp_path, capsys):
    flight = _variant(sim, tmp_path / "rpm.mcap", rotor_speed=60 / (2 * np.pi))
    code, err = _run(capsys, flight, "-o", str(tmp_path / "o.mcap"))
    assert code == 2, err
    assert "/esc rotor_speed" in err and "it looks like rpm instead of rad/s" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "o.mcap").exists()


def test_current_in_milliamps_is_named(sim, tmp_path, capsys):
    flight = _variant(sim, tmp_path / "ma.mcap", current=1000.0)
    code, err = _run(capsys, flight, "--sources", "power", "-o", str(tmp_path / "o.mcap"))
    assert code == 2 and "it looks like mA instead of A" in err, err


def test_thrust_source_is_printed_and_selectable(sim, tmp_path, capsys):
    flight = _variant(sim, tmp_path / "ct.mcap", thrust=True)
    out = tmp_path / "o.mcap"
    code, err = _run(capsys, flight, "--sources", "drag", "-o", str(out))
    assert code == 0, err
    assert "thrust from /esc (rotor speeds)" in err and "--force-source collective_thrust" in err
    code, err = _run(capsys, flight, "--sources", "drag", "--force-source", "collective_thrust", "-o", str(out))
    assert code == 0, err
    assert "thrust from /collective_thrust (collective thrust)" in err
    assert read_flight(out, required=()).estimates["/wind/estimate"] is not None
    # power needs /esc, which would then give the thrust: said, not silently overridden
    code, err = _run(capsys, flight, "--sources", "power,drag", "--force-source", "collective_thrust",
                     "-o", str(tmp_path / "x.mcap"))
    assert code == 2 and "power needs /esc, which then also gives the thrust" in err


def test_external_wrench_is_named_as_the_force_and_can_be_bypassed(sim, tmp_path, capsys):
    flight = _variant(sim, tmp_path / "w.mcap", wrench=True)
    code, err = _run(capsys, flight, "--sources", "drag", "-o", str(tmp_path / "o.mcap"))
    assert code == 0, err
    assert "force: /external_wrench; Σϖ for the drag model from /esc" in err
    assert "force samples in" in err and "IMU samples" not in err
    code, err = _run(capsys, flight, "--sources", "drag", "--force-source", "esc", "-o", str(tmp_path / "o.mcap"))
    assert code == 0 and "force: mass × /imu − thrust; thrust from /esc" in err, err


def test_a_force_source_the_flight_lacks_is_one_line(sim, tmp_path, capsys):
    flight = _variant(sim, tmp_path / "plain.mcap")
    code, err = _run(capsys, flight, "--force-source", "external_wrench", "-o", str(tmp_path / "o.mcap"))
    assert code == 2 and "--force-source external_wrench: the flight has no /external_wrench" in err
    assert "(of the force topics it has /esc)" in err


def test_slow_thrust_gives_no_drag_samples_and_nothing_is_written(sim, tmp_path, capsys):
    f = sim.flight()
    keep = np.arange(0, len(f.esc.t), 25)  # ~3 Hz ESC telemetry, as in PX4's sample_px4_events.ulg
    for name in ("t", "t_ns", "rotor_speed", "current"):
        setattr(f.esc, name, getattr(f.esc, name)[keep])
    write_flight(tmp_path / "slow.mcap", f)
    code, err = _run(capsys, str(tmp_path / "slow.mcap"), "--sources", "drag", "-o", str(tmp_path / "o.mcap"))
    assert code == 2, err
    assert "source drag used no sample: /esc has a sample every" in err and "10 Hz or faster" in err
    assert not (tmp_path / "o.mcap").exists()
