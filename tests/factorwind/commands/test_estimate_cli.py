"""The estimate / evaluate / calibrate verbs: outputs, and one-line errors with a non-zero exit."""

import json

import numpy as np
import pytest

from factorwind.calibration import load_calibration
from factorwind.cli import main
from factorwind.errors import CalibrationError
from factorwind.flightlog import FlightWriter, read_flight
from factorwind.sim import simulate


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    d = tmp_path_factory.mktemp("flights")
    simulate("paper-training", seed=31, duration=40.0).write(d / "train.mcap")
    simulate("paper-validation", seed=32, duration=15.0).write(d / "val.mcap")
    return d


def _one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and "Traceback" not in err[0], err
    return err[0]


def test_calibrate_estimate_evaluate_round_trip(flights, tmp_path, capsys):
    cal = tmp_path / "cal.toml"
    assert main(["calibrate", str(flights / "train.mcap"), "-o", str(cal), "--quiet"]) == 0
    c = load_calibration(cal)
    assert c.drag_linear.shape == (3, 3) and c.figure_of_merit.shape == (6,)
    out = tmp_path / "wind.mcap"
    assert main(["estimate", str(flights / "val.mcap"), "--calibration", str(cal), "--method", "online,smooth",
                 "-o", str(out), "--csv", str(tmp_path / "wind.csv"), "--quiet"]) == 0
    est = read_flight(out, required=())
    assert set(est.estimates) == {"/wind/estimate", "/wind/smoothed"}
    assert est.estimates["/wind/smoothed"].covariance.shape[1:] == (3, 3)
    assert (tmp_path / "wind.csv").read_text().startswith("topic,t,wind_n")
    capsys.readouterr()
    assert main(["evaluate", str(out), "--truth", str(flights / "val.mcap"), "--json",
                 "--plot", str(tmp_path / "fig.png")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["/wind/smoothed"]["rmse_horizontal"] < 0.5
    assert (tmp_path / "fig.png").stat().st_size > 10_000


def test_estimate_errors_are_one_line(flights, tmp_path, capsys):
    assert main(["estimate", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "o.mcap")]) == 2
    assert "missing.mcap" in _one_error_line(capsys)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert main(["estimate", str(junk), "-o", str(tmp_path / "o.mcap")]) == 2
    assert "junk.mcap" in _one_error_line(capsys)
    assert main(["estimate", str(flights / "val.mcap"), "--method", "kalman", "-o", str(tmp_path / "o.mcap")]) == 2
    assert "--method" in _one_error_line(capsys)
    for bad, word in (("drag_scale", "self-calibration"), ("drag", "px4")):
        args = ["estimate", str(flights / "val.mcap"), "--self-calibration", bad, "--drag-model", "px4",
                "-o", str(tmp_path / "o.mcap")]
        assert main(args) == 2
        assert word in _one_error_line(capsys)
    for walk, word in (("fast", "--wind-walk"), ("0.3,0.2,0.1", "--wind-walk"), ("-0.3", "q_horizontal")):
        assert main(["estimate", str(flights / "val.mcap"), "--wind-walk", walk, "-o", str(tmp_path / "o.mcap")]) == 2
        assert word in _one_error_line(capsys)
    assert not (tmp_path / "o.mcap").exists()


def test_wind_walk_reaches_the_estimator(flights, tmp_path):
    import json

    from factorwind.flightlog import read_flight

    out = tmp_path / "w.mcap"
    assert main(["estimate", str(flights / "val.mcap"), "--wind-walk", "0.5,0.3", "-o", str(out), "--quiet"]) == 0
    config = json.loads(read_flight(out, required=()).metadata["config"])
    assert (config["wind"]["q_horizontal"], config["wind"]["q_vertical"]) == (0.5, 0.3)


def test_set_reaches_the_estimator_typed_and_bad_settings_are_one_line(flights, tmp_path, capsys):
    out = tmp_path / "w.mcap"
    settings = ["calibration.power_gain_sigma=0.2", "power.horizontal=true", "drag.sigma=0.05,0.05,1",
                "calibration.gain_pass_cutoff=none", "solver.relinearize_skip=5"]
    args = [a for item in settings for a in ("--set", item)]
    assert main(["estimate", str(flights / "val.mcap"), *args, "-o", str(out), "--quiet"]) == 0
    config = json.loads(read_flight(out, required=()).metadata["config"])
    assert config["calibration"]["power_gain_sigma"] == 0.2 and config["power"]["horizontal"] is True
    assert config["drag"]["sigma"] == [0.05, 0.05, 1.0] and config["calibration"]["gain_pass_cutoff"] is None
    assert config["solver"]["relinearize_skip"] == 5
    for bad, word in (("calibration.power_gain_sigma", "NAME=VALUE"), ("warp=9", "NAME=VALUE"),
                      ("power.esc_cutoff=fast", "a number"), ("power.horizontal=maybe", "true or false"),
                      ("drag.sigma=0.1,0.1", "3 comma-separated"), ("power.esc_cutoff=none", "a number"),
                      ("sources=drag", "--sources"), ("solver.lag=-1", "solver.lag"),
                      ("esc_cutoff=2", "use --set power.esc_cutoff"), ("power.warp=1", "NAME=VALUE")):
        assert main(["estimate", str(flights / "val.mcap"), "--set", bad, "-o", str(tmp_path / "o.mcap")]) == 2
        assert word in _one_error_line(capsys), bad
    assert not (tmp_path / "o.mcap").exists()


def test_power_without_esc_is_refused(flights, tmp_path, capsys):
    f = read_flight(flights / "val.mcap")
    no_esc = tmp_path / "no_esc.mcap"
    with FlightWriter(no_esc, vehicle_toml=f.vehicle_toml) as w:
        w.write_topic("/imu", f.imu.t_ns, accel=f.imu.accel, gyro=f.imu.gyro)
        w.write_topic("/pose", f.pose.t_ns, position=f.pose.position, velocity=f.pose.velocity,
                      orientation=f.pose.orientation)
    assert main(["estimate", str(no_esc), "--sources", "power", "-o", str(tmp_path / "o.mcap")]) == 2
    assert "/esc" in _one_error_line(capsys)
    assert not (tmp_path / "o.mcap").exists()


def test_calibrate_errors(flights, tmp_path, capsys):
    f = read_flight(flights / "val.mcap")
    no_truth = tmp_path / "no_truth.mcap"
    with FlightWriter(no_truth, vehicle_toml=f.vehicle_toml) as w:
        for topic in ("/imu", "/pose", "/esc"):
            s = f.series(topic)
            fields = {k: getattr(s, k) for k in {"/imu": ("accel", "gyro"), "/pose": ("position", "velocity",
                      "orientation"), "/esc": ("rotor_speed", "current")}[topic]}
            w.write_topic(topic, s.t_ns, **fields)
    assert main(["calibrate", str(no_truth), "-o", str(tmp_path / "c.toml")]) == 2
    assert "/wind/truth" in _one_error_line(capsys)
    bad = tmp_path / "bad.toml"
    bad.write_text('format = "factorwind.calibration/1"\nrotors = 6\n[drag]\nlinear = [1, 2]\n')
    assert main(["estimate", str(flights / "val.mcap"), "--calibration", str(bad), "-o", str(tmp_path / "o.mcap")]) == 2
    assert "linear" in _one_error_line(capsys)


def test_under_determined_calibration_is_reported_not_singular(tmp_path):
    from factorwind.calibration import calibrate

    # hover without yaw in constant wind: the force bias cannot be told from the drag
    still = simulate("hover-no-yaw", seed=3, duration=30.0)
    path = tmp_path / "hover.mcap"
    still.write(path)
    cal, report = calibrate([read_flight(path)])
    names = {p for _, p, _ in report.undetermined}
    assert names & {"bias_x", "bias_y", "D_xy", "D_yx", "D_xz", "D_yz", "CdS_x", "CdS_y"}
    assert np.all(np.isfinite(cal.drag_linear))
    with pytest.raises(CalibrationError, match="at least"):
        calibrate([_short(path, tmp_path)])


def _short(path, tmp_path):
    f = read_flight(path)
    out = tmp_path / "short.mcap"
    keep = lambda s: s.t < 2.0  # noqa: E731
    with FlightWriter(out, vehicle_toml=f.vehicle_toml) as w:
        w.write_topic("/imu", f.imu.t_ns[keep(f.imu)], accel=f.imu.accel[keep(f.imu)], gyro=f.imu.gyro[keep(f.imu)])
        w.write_topic("/pose", f.pose.t_ns[keep(f.pose)], position=f.pose.position[keep(f.pose)],
                      velocity=f.pose.velocity[keep(f.pose)], orientation=f.pose.orientation[keep(f.pose)])
        w.write_topic("/esc", f.esc.t_ns[keep(f.esc)], rotor_speed=f.esc.rotor_speed[keep(f.esc)],
                      current=f.esc.current[keep(f.esc)])
        w.write_topic("/wind/truth", f.wind_truth.t_ns[keep(f.wind_truth)], wind=f.wind_truth.wind[keep(f.wind_truth)])
    return read_flight(out)


def test_self_calibration_is_printed_with_what_the_data_determine(flights, tmp_path, capsys):
    out = tmp_path / "w.mcap"
    assert main(["estimate", str(flights / "val.mcap"), "--method", "smooth", "--self-calibration",
                 "force_bias,drag", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "force_bias:" in err and "not determined by the data" in err
    # 15 s do not separate the drag scale from the wind: it is refused, held at the file's, and the note says why
    assert "drag parameters refused" in err and "did not separate the drag scale from the wind" in err
    summary = json.loads(read_flight(out, required=()).metadata["summary"])["smooth"]
    assert "drag_scale" not in summary["calibration"] and len(summary["calibration"]["force_bias"]["value"]) == 3


def test_figure_of_merit_self_calibration_from_the_cli_says_where_the_gains_come_from(flights, tmp_path, capsys):
    out = tmp_path / "w.mcap"
    assert main(["estimate", str(flights / "val.mcap"), "--method", "smooth", "--self-calibration",
                 "force_bias,power_gain", "--set", "calibration.power_gain_sigma=0.2", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "power_gain:" in err and "whole-flight pass at an ESC low-pass of 1 Hz" in err
    summary = json.loads(read_flight(out, required=()).metadata["summary"])["smooth"]
    assert summary["gain_pass"]["esc_cutoff"] == 1.0
    assert len(summary["calibration"]["power_gain"]["value"]) == 6


def test_online_alone_reads_in_windows_and_writes_what_the_whole_flight_run_writes(flights, tmp_path, capsys):
    # --method online alone streams the file; with another method the flight is read whole
    for name, method in (("alone", "online"), ("whole", "online,fixed-lag")):
        assert main(["estimate", str(flights / "val.mcap"), "--method", method, "--self-calibration",
                     "force_bias,power_gain", "-o", str(tmp_path / f"{name}.mcap")]) == 0
        report = capsys.readouterr().err
        assert "online: " in report and "power_gain" in report
    alone = read_flight(tmp_path / "alone.mcap", required=()).estimates["/wind/estimate"]
    whole = read_flight(tmp_path / "whole.mcap", required=()).estimates["/wind/estimate"]
    np.testing.assert_array_equal(alone.t_ns, whole.t_ns)
    np.testing.assert_allclose(alone.wind, whole.wind, rtol=0, atol=1e-9)
    np.testing.assert_allclose(alone.covariance, whole.covariance, rtol=1e-9, atol=1e-12)
    summaries = [json.loads(read_flight(tmp_path / f"{n}.mcap", required=()).metadata["summary"])["online"]
                 for n in ("alone", "whole")]
    for s in summaries:
        for k in ("prepare_seconds", "solve_seconds", "real_time_factor"):
            s.pop(k)
    assert summaries[0]["power"] == summaries[1]["power"] and summaries[0]["drag"] == summaries[1]["drag"]
    assert summaries[0]["latency_seconds"] == summaries[1]["latency_seconds"]
