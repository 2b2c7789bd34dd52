"""``factorwind vehicle check|new``, and ``--vehicle`` replacing an invalid attachment on every verb."""

from pathlib import Path
from types import SimpleNamespace

import pytest

from factorwind.cli import main
from factorwind.errors import VehicleError
from factorwind.flightlog import read_flight, write_flight
from factorwind.sim import simulate
from factorwind.vehicle import bundled_vehicle_path, load_vehicle, template_path

PARAMS = Path(__file__).parents[1] / "vehicle" / "data" / "px4-quad-x.params"


def _error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error:" in err, err
    return err


# ---------------------------------------------------------------- vehicle check


def test_check_prints_the_vehicle_and_what_follows(capsys):
    assert main(["vehicle", "check", "tomic2016-hexa"]) == 0
    out = capsys.readouterr().out
    assert "vehicle 'tomic2016-hexa', 6 rotors" in out and "mass 2.445 kg" in out
    assert "404.1" in out and "5.67" in out  # hover speed rad/s and induced velocity m/s of an upper rotor
    assert "motor current" in out and "power-based estimation: yes" in out


def test_check_lists_every_problem_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(bundled_vehicle_path("generic-quad-x").read_text().replace("c_t = 0.0048", "C_T = 0.0048", 1)
                   .replace("mass = 1.5", "mass = -1"))
    assert main(["vehicle", "check", str(bad)]) == 2
    err = _error(capsys)
    assert "3 problems" in err and "'C_T': unknown field; did you mean 'c_t'?" in err
    assert "field 'mass'" in err and "field 'rotor[0].c_t'" in err


def test_check_for_a_use_the_file_is_not_complete_for(tmp_path, capsys):
    text = bundled_vehicle_path("generic-quad-x").read_text()
    drag_only = tmp_path / "drag.toml"
    drag_only.write_text("\n".join(x for x in text.splitlines() if not x.startswith(("k_q0", "figure_of_merit"))))
    assert main(["vehicle", "check", str(drag_only), "--for", "drag"]) == 0
    capsys.readouterr()
    assert main(["vehicle", "check", str(drag_only), "--for", "drag,power"]) == 2
    assert "'rotor[0..3].k_q0', 'rotor[0..3].figure_of_merit'" in _error(capsys)
    assert main(["vehicle", "check", str(drag_only), "--for", "thrust"]) == 2
    assert "--for" in _error(capsys)


# ---------------------------------------------------------------- vehicle new


@pytest.mark.parametrize("template", ["quad-x", "hexa", "coaxial"])
def test_new_from_a_template_loads_back(tmp_path, capsys, template):
    out = tmp_path / "mine.toml"
    assert main(["vehicle", "new", "--template", template, "-o", str(out)]) == 0
    v = load_vehicle(out)
    assert v.name == "mine" and v.n_rotors == load_vehicle(template_path(template)).n_rotors
    text = out.read_text()
    assert f"Made by 'factorwind vehicle new --template {template}'" in text and "# mass: " in text
    assert main(["vehicle", "check", str(out), "--for", "drag,power,simulate"]) == 0


def test_new_never_overwrites_without_force_and_names_bad_options(tmp_path, capsys):
    out = tmp_path / "mine.toml"
    out.write_text("my own work")
    assert main(["vehicle", "new", "--template", "quad-x", "-o", str(out)]) == 2
    assert "--force" in _error(capsys) and out.read_text() == "my own work"
    assert main(["vehicle", "new", "--template", "quad-x", "-o", str(out), "--force"]) == 0
    assert load_vehicle(out).n_rotors == 4
    assert main(["vehicle", "new", "--template", "octo", "-o", str(tmp_path / "o.toml")]) == 2
    assert "quad-x" in _error(capsys)
    assert main(["vehicle", "new", "--template", "quad-x", "-o", str(tmp_path / "nope" / "o.toml")]) == 2
    assert "does not exist" in _error(capsys)
    assert list(tmp_path.iterdir()) == [out]  # no temporaries left behind


def test_new_from_px4_params(tmp_path, capsys):
    out = tmp_path / "my450.toml"
    assert main(["vehicle", "new", "--px4-params", str(PARAMS), "-o", str(out)]) == 0
    v = load_vehicle(out)
    assert v.name == "my450" and v.drag.px4_mcoef == 0.15
    text = out.read_text()
    assert "# from CA_ROTOR0_PX/PY/PZ" in text and "from EKF2_BCOEF_X, EKF2_BCOEF_Y" in text
    assert "NOT in the PX4 parameters, left at the 'quad-x' template's value" in text
    assert main(["vehicle", "new", "--px4-params", str(PARAMS), "--base-template", "hexa",
                 "-o", str(tmp_path / "h.toml")]) == 0
    assert load_vehicle(tmp_path / "h.toml").n_rotors == 4  # the rotor count comes from the parameters


# ---------------------------------------------------------------- --vehicle replaces an invalid attachment


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """A short simulated hexa flight, and the same flight with an attachment lacking rotor[0].c_t."""
    d = tmp_path_factory.mktemp("attach")
    sim = simulate("paper-validation", seed=5, duration=12.0)
    sim.write(d / "good.mcap")
    flight = read_flight(d / "good.mcap", required=())
    flight.vehicle_toml = bundled_vehicle_path("tomic2016-hexa").read_text().replace("c_t = 0.0048", "", 1)
    with pytest.MonkeyPatch.context() as mp:  # the writer refuses invalid attachments: get one past it
        mp.setattr("factorwind.flightlog.writer.vehicle_from_toml", lambda text, source: SimpleNamespace(n_rotors=6))
        write_flight(d / "broken.mcap", flight)
    return d


def test_an_invalid_attachment_is_an_error_only_where_it_is_used(flights, capsys):
    flight = read_flight(flights / "broken.mcap")  # reading no longer parses the attachment
    assert flight.esc.rotor_speed.shape[1] == 6
    with pytest.raises(VehicleError, match=r"broken\.mcap:vehicle\.toml: field 'rotor\[0\]\.c_t'"):
        _ = flight.vehicle
    assert main(["vehicle", "check", str(flights / "broken.mcap")]) == 2
    assert "broken.mcap:vehicle.toml: field 'rotor[0].c_t'" in _error(capsys)
    assert main(["vehicle", "check", str(flights / "good.mcap")]) == 0
    assert "good.mcap:vehicle.toml: vehicle 'tomic2016-hexa'" in capsys.readouterr().out


def test_estimate_with_vehicle_replaces_the_attachment(flights, tmp_path, capsys):
    out = tmp_path / "w.mcap"
    args = ["estimate", str(flights / "broken.mcap"), "--sources", "drag", "--method", "smooth", "-o", str(out),
            "--quiet"]
    assert main(args) == 2
    err = _error(capsys)
    assert err.count("\n") == 1 and "field 'rotor[0].c_t': expected a value" in err
    assert main([*args, "--vehicle", "tomic2016-hexa"]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "rotor[0].c_t" in err and "--vehicle" in err and "replaces it" in err
    assert read_flight(out, required=()).vehicle.name == "tomic2016-hexa"  # the output carries the vehicle used


def test_calibrate_evaluate_and_map_with_an_invalid_attachment(flights, tmp_path, capsys):
    cal = tmp_path / "cal.toml"
    broken = str(flights / "broken.mcap")
    assert main(["calibrate", broken, "-o", str(cal), "--quiet"]) == 2
    assert "rotor[0].c_t" in _error(capsys)
    assert main(["calibrate", broken, "-o", str(cal), "--quiet", "--vehicle", "tomic2016-hexa"]) == 0
    assert "replaces it" in capsys.readouterr().err and cal.exists()
    est = tmp_path / "w.mcap"
    assert main(["estimate", str(flights / "good.mcap"), "--method", "smooth", "-o", str(est), "--quiet"]) == 0
    # evaluate needs no vehicle of the truth's (the plot's power panel comes from the estimated flight)
    assert main(["evaluate", str(est), "--truth", broken, "--plot", str(tmp_path / "fig.png")]) == 0
    capsys.readouterr()
    assert (tmp_path / "fig.png").exists()
    assert main(["map", broken, "-o", str(tmp_path / "m"), "--vehicle", "tomic2016-hexa"]) == 0
    assert "replaces it" in capsys.readouterr().err


def test_vehicle_with_another_rotor_count_is_refused(flights, tmp_path, capsys):
    assert main(["estimate", str(flights / "good.mcap"), "--vehicle", "generic-quad-x", "--sources", "drag",
                 "-o", str(tmp_path / "w.mcap")]) == 2
    assert "4 rotors, but" in _error(capsys) and not (tmp_path / "w.mcap").exists()


def test_drag_only_vehicle_file_for_a_drag_only_estimate(flights, tmp_path, capsys):
    text = bundled_vehicle_path("tomic2016-hexa").read_text()
    keep = [x for x in text.splitlines() if x.split("=")[0].strip() not in ("k_q0", "k_q1", "figure_of_merit", "c_q")]
    veh = tmp_path / "drag-only.toml"
    veh.write_text("\n".join(keep).replace("inertia = 2.235e-5", ""))
    good = str(flights / "good.mcap")
    out = str(tmp_path / "w.mcap")
    # power is a default source only where the vehicle has a motor model: left out, and the note says why
    assert main(["estimate", good, "--vehicle", str(veh), "--method", "smooth", "-o", out]) == 0
    err = capsys.readouterr().err
    assert "power-based estimation left out" in err and "no motor model" in err and "rotor[0].k_q0" in err
    # asked for, power names every missing field
    assert main(["estimate", good, "--vehicle", str(veh), "--sources", "power,drag", "--method", "smooth", "-o", out,
                 "--quiet"]) == 2
    assert "no motor model" in _error(capsys)
    assert main(["estimate", good, "--vehicle", str(veh), "--sources", "drag", "--method", "smooth", "-o", out,
                 "--quiet"]) == 0


@pytest.mark.slow
def test_a_quad_x_template_edited_in_mass_and_geometry_runs_drag_only(tmp_path, capsys):
    """Issue 16's 'done when': vehicle new --template quad-x, edit mass and geometry, calibrate, drag-only estimate."""
    import json

    veh = tmp_path / "mine.toml"
    assert main(["vehicle", "new", "--template", "quad-x", "-o", str(veh)]) == 0
    text = veh.read_text().replace("mass = 1.5", "mass = 1.9").replace("0.1591", "0.2001").replace("-0.02]", "-0.035]")
    veh.write_text(text)
    assert load_vehicle(veh).mass == 1.9 and load_vehicle(veh).rotor_positions[0, 0] == 0.2001
    train, val = tmp_path / "train.mcap", tmp_path / "val.mcap"
    assert main(["simulate", "calibration-legs", "--vehicle", str(veh), "--duration", "60", "--seed", "3",
                 "-o", str(train), "--quiet"]) == 0
    assert main(["simulate", "paper-validation", "--vehicle", str(veh), "--duration", "30", "--seed", "4",
                 "-o", str(val), "--quiet"]) == 0
    cal = tmp_path / "cal.toml"
    assert main(["calibrate", str(train), "--vehicle", str(veh), "-o", str(cal), "--quiet"]) == 0
    # a drag-only copy of the file: no motor, rotor inertia, figure of merit, c_q or spin
    drag_only = tmp_path / "drag-only.toml"
    drop = ("k_q0", "k_q1", "figure_of_merit", "c_q", "spin")
    drag_only.write_text("\n".join(x for x in text.splitlines() if x.split("=")[0].strip() not in drop
                                   and not x.startswith("inertia = 2.235e-05")))
    for vehicle in (veh, drag_only):
        out = tmp_path / f"wind-{vehicle.stem}.mcap"
        assert main(["estimate", str(val), "--vehicle", str(vehicle), "--sources", "drag", "--calibration", str(cal),
                     "--method", "smooth", "-o", str(out), "--quiet"]) == 0
        capsys.readouterr()
        assert main(["evaluate", str(out), "--truth", str(val), "--json"]) == 0
        metrics = json.loads(capsys.readouterr().out)["/wind/smoothed"]
        assert metrics["rmse_horizontal"] < 0.4, (vehicle, metrics)
