"""`factorwind simulate`: listing, writing a readable flight log, one-line errors."""

from factorwind.cli import main
from factorwind.flightlog import read_flight
from factorwind.sim import SCENARIOS


def test_list_shows_every_scenario(capsys):
    assert main(["simulate", "--list"]) == 0
    out = capsys.readouterr().out
    for name, s in SCENARIOS.items():
        line = next(line for line in out.splitlines() if line.startswith(name + " "))
        assert s.vehicle in line and f"{s.duration:g} s" in line


def test_writes_a_readable_flight_log(tmp_path, capsys):
    path = tmp_path / "g.mcap"
    rc = main(["simulate", "gusts", "--seed", "2", "--duration", "1.5", "-o", str(path)])
    assert rc == 0
    flight = read_flight(path, required=("/imu", "/pose", "/esc", "/wind/truth"))
    assert flight.metadata["scenario"] == "gusts" and len(flight.pose.t) == 150
    assert "wrote" in capsys.readouterr().err


def test_unknown_scenario_is_one_line(tmp_path, capsys):
    rc = main(["simulate", "nope", "-o", str(tmp_path / "x.mcap")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "unknown scenario 'nope'" in err
    assert not (tmp_path / "x.mcap").exists()


def test_bad_vehicle_and_missing_output_are_one_line(tmp_path, capsys):
    assert main(["simulate", "gusts", "--vehicle", str(tmp_path / "v.toml"), "-o", "x.mcap"]) == 2
    assert "vehicle file not found" in capsys.readouterr().err
    assert main(["simulate", "gusts"]) == 2
    assert "-o FLIGHT.mcap" in capsys.readouterr().err
    assert main(["simulate", "gusts", "-o", str(tmp_path / "no" / "x.mcap")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_mismatch_knobs_and_no_faults_from_the_command_line(tmp_path, capsys):
    import json

    path = tmp_path / "c.mcap"
    args = ["simulate", "contact", "--duration", "1", "-o", str(path), "--quiet"]
    assert main([*args, "--mismatch", "rotor_drag=1e-4", "--mismatch", "inflow_thrust=1"]) == 0
    meta = read_flight(path).metadata
    mismatch = json.loads(meta["mismatch"])
    assert mismatch["rotor_drag"] == 1e-4 and mismatch["inflow_thrust"] == 1.0 and mismatch["fm_drift"] == 0.03
    assert [e["kind"] for e in json.loads(meta["faults"])] == ["push", "tether", "collision", "stuck-esc"]
    assert main([*args, "--no-faults"]) == 0
    assert json.loads(read_flight(path).metadata["faults"]) == []


def test_bad_mismatch_knob_is_one_line(tmp_path, capsys):
    out = str(tmp_path / "x.mcap")
    for bad in ("nope=1", "rotor_drag", "rotor_drag=abc", "inflow_thrust=-1"):
        assert main(["simulate", "gusts", "--duration", "1", "-o", out, "--mismatch", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--mismatch" in err, err
    assert not (tmp_path / "x.mcap").exists()
