"""Issue 16's measured output cases, replayed on every verb: one line and exit 2, earlier files untouched.

Root ignores permission bits, so a read-only place is made the way the kernel would refuse it for
anyone: a folder that is a file (ENOTDIR), an immutable file (chattr +i, skipped where not permitted),
or the refusal itself (EROFS / EACCES) raised where the output's temporary is created.
"""

from __future__ import annotations

import errno
import os
import re
import subprocess
import warnings

import numpy as np
import pytest

from factorwind import outputs
from factorwind.cli import main
from factorwind.flightlog import FlightWriter
from factorwind.mapping.synthetic import survey_samples


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """A short training flight, a validation flight and its smoothed estimate, another flight's truth."""
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.estimation.output import write_estimates
    from factorwind.flightlog import read_flight
    from factorwind.sim import simulate

    d = tmp_path_factory.mktemp("outputs")
    simulate("paper-training", seed=41, duration=20.0).write(d / "train.mcap")
    simulate("paper-validation", seed=42, duration=12.0).write(d / "val.mcap")
    simulate("paper-validation", seed=43, duration=12.0).write(d / "other.mcap")
    flight = read_flight(d / "val.mcap", required=("/imu", "/pose", "/esc"))
    config = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))
    write_estimates(d / "wind.mcap", [estimate(flight, method="smooth", config=config)], flight, config)
    return d


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    """An estimate file with its own /pose along 60 s of the survey (no simulation: fast)."""
    s = survey_samples(seed=5, duration=60.0, turbulence=False)
    path = tmp_path_factory.mktemp("survey") / "survey-wind.mcap"
    t_ns = np.round(s.t * 1e9).astype(np.int64)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(s.t), 1))
    with FlightWriter(path, metadata={"generator": "test"}) as w:
        w.write_topic("/pose", t_ns, position=s.position, velocity=np.gradient(s.position, s.t, axis=0),
                      orientation=quat)
        w.write_topic("/wind/smoothed", t_ns, wind=s.wind, covariance=s.covariance)
    return path


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and "Traceback" not in err[0], err
    return err[0]


def _refuse(monkeypatch, code):
    """Creating any output temporary fails as the kernel fails it on a read-only mount or without permission."""
    def refuse(path, mode="r", *a, **k):
        raise OSError(code, os.strerror(code), str(path))

    monkeypatch.setattr(outputs, "open", refuse, raising=False)


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------- calibrate, evaluate, map: read-only places


def test_calibrate_to_a_read_only_place_is_one_line(flights, tmp_path, capsys, monkeypatch):
    _refuse(monkeypatch, errno.EROFS)
    assert main(["calibrate", str(flights / "train.mcap"), "-o", str(tmp_path / "cal.toml"), "--quiet"]) == 2
    assert _error(capsys).endswith("cal.toml: cannot write (-o): read-only file system")
    assert _listing(tmp_path) == []


def test_calibrate_into_a_file_posing_as_a_folder(flights, tmp_path, capsys):
    (tmp_path / "notes").write_text("a file")
    assert main(["calibrate", str(flights / "train.mcap"), "-o", str(tmp_path / "notes" / "cal.toml")]) == 2
    assert "cal.toml: cannot write (-o): " in (line := _error(capsys)) and "notes is a file, not a folder" in line


def test_evaluate_plot_without_permission_is_one_line_and_no_table(flights, tmp_path, capsys, monkeypatch):
    _refuse(monkeypatch, errno.EACCES)
    assert main(["evaluate", str(flights / "wind.mcap"), "--truth", str(flights / "val.mcap"),
                 "--plot", str(tmp_path / "fig.png")]) == 2
    assert _error(capsys).endswith("fig.png: cannot write (--plot): permission denied")


def test_map_on_a_read_only_file_system_is_one_line(survey, tmp_path, capsys, monkeypatch):
    _refuse(monkeypatch, errno.EROFS)
    assert main(["map", str(survey), "-o", str(tmp_path / "map"), "--quiet"]) == 2
    assert _error(capsys).endswith("map.npz: cannot write (-o): read-only file system")


def test_map_plot_into_a_missing_folder_keeps_the_earlier_map(survey, tmp_path, capsys):
    prefix = tmp_path / "map"
    assert main(["map", str(survey), "-o", str(prefix), "--quiet"]) == 0
    before = {n: (tmp_path / n).read_bytes() for n in ("map.npz", "map.mcap")}
    assert main(["map", str(survey), "-o", str(prefix), "--plot", str(tmp_path / "missing" / "m"), "--quiet"]) == 2
    line = _error(capsys)
    assert "m_horizontal.png: cannot write (--plot): folder" in line and "missing does not exist" in line
    assert _listing(tmp_path) == ["map.mcap", "map.npz"]
    assert all((tmp_path / n).read_bytes() == b for n, b in before.items())


def test_map_with_an_immutable_earlier_file_leaves_every_file_alone(survey, tmp_path, capsys, chattr):
    prefix = tmp_path / "map"
    assert main(["map", str(survey), "-o", str(prefix), "--quiet"]) == 0
    before = {n: (tmp_path / n).read_bytes() for n in ("map.npz", "map.mcap")}
    chattr("+i", tmp_path / "map.mcap")
    try:
        assert main(["map", str(survey), "-o", str(prefix), "--plot", str(prefix), "--quiet"]) == 2
        assert "map.mcap: cannot write (-o): operation not permitted (an immutable" in _error(capsys)
        assert _listing(tmp_path) == ["map.mcap", "map.npz"]
        assert all((tmp_path / n).read_bytes() == b for n, b in before.items())
    finally:
        subprocess.run(["chattr", "-i", str(tmp_path / "map.mcap")], check=False)


def test_map_plot_writes_both_figures(survey, tmp_path, capsys):
    assert main(["map", str(survey), "-o", str(tmp_path / "map"), "--plot", str(tmp_path / "map")]) == 0
    assert "map_horizontal.png" in capsys.readouterr().err
    for name in ("map_horizontal.png", "map_vertical.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------- estimate: nothing written before everything is


def test_estimate_csv_into_a_missing_folder_writes_no_mcap(flights, tmp_path, capsys):
    out = tmp_path / "wind.mcap"
    out.write_bytes(b"the user's earlier estimate")
    assert main(["estimate", str(flights / "val.mcap"), "-o", str(out), "--csv", str(tmp_path / "no" / "w.csv"),
                 "--quiet"]) == 2
    line = _error(capsys)
    assert "w.csv: cannot write (--csv): folder" in line and "no does not exist" in line
    assert out.read_bytes() == b"the user's earlier estimate" and _listing(tmp_path) == ["wind.mcap"]


def test_estimate_that_fails_midway_leaves_the_earlier_files(flights, tmp_path, capsys):
    out, csv = tmp_path / "wind.mcap", tmp_path / "wind.csv"
    out.write_bytes(b"earlier mcap")
    csv.write_text("earlier csv")
    # a bad setting is found after the outputs were declared: the failure comes mid-run
    assert main(["estimate", str(flights / "val.mcap"), "-o", str(out), "--csv", str(csv),
                 "--set", "no_such_setting=1"]) == 2
    _error(capsys)
    assert out.read_bytes() == b"earlier mcap" and csv.read_text() == "earlier csv"
    assert _listing(tmp_path) == ["wind.csv", "wind.mcap"]


# ---------------------------------------------------------------- simulate, import: same checks


def test_simulate_to_a_read_only_place_is_one_line(tmp_path, capsys, monkeypatch):
    _refuse(monkeypatch, errno.EROFS)
    assert main(["simulate", "hover-no-yaw", "--duration", "1", "-o", str(tmp_path / "f.mcap"), "--quiet"]) == 2
    assert _error(capsys).endswith("f.mcap: cannot write (-o): read-only file system")


def test_import_into_a_missing_folder_is_one_line(tmp_path, capsys):
    (tmp_path / "log.ulg").write_bytes(b"not read: the output is checked first")
    assert main(["import", "px4", str(tmp_path / "log.ulg"), "-o", str(tmp_path / "no" / "f.mcap")]) == 2
    assert "f.mcap: cannot write (-o): folder" in _error(capsys)


# ---------------------------------------------------------------- evaluate: doubtful truths, bad covariances


def test_evaluate_with_another_flights_truth_warns(flights, capsys):
    assert main(["evaluate", str(flights / "wind.mcap"), "--truth", str(flights / "other.mcap")]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "other.mcap: is this the truth of" in err
    assert "it looks like another flight: seed '42' in the estimated flight but '43' in the truth" in err


def test_evaluate_with_its_own_truth_does_not_warn(flights, capsys):
    assert main(["evaluate", str(flights / "wind.mcap"), "--truth", str(flights / "val.mcap")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_evaluate_with_a_truth_covering_part_of_the_estimate_warns(flights, tmp_path, capsys):
    from factorwind.flightlog import read_flight

    truth = read_flight(flights / "val.mcap", required=("/wind/truth",))
    keep = truth.wind_truth.t < 5.0
    short = tmp_path / "short-truth.mcap"
    with FlightWriter(short, metadata=truth.metadata | {"format": "factorwind.flightlog/1"}) as w:
        w.write_topic("/wind/truth", truth.wind_truth.t_ns[keep], wind=truth.wind_truth.wind[keep])
    assert main(["evaluate", str(flights / "wind.mcap"), "--truth", str(short), "--skip", "0"]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and re.search(r"it covers 4\.\d s of the estimate's 11\.\d s", err), err


def test_evaluate_refuses_a_negative_variance_and_writes_no_plot(flights, tmp_path, capsys):
    from factorwind.flightlog import read_flight

    est = read_flight(flights / "wind.mcap", required=())
    s = est.estimates["/wind/smoothed"]
    cov = s.covariance.copy()
    cov[10, 1, 1] = -0.04
    bad = tmp_path / "bad-wind.mcap"
    with FlightWriter(bad, metadata=dict(est.metadata)) as w:
        w.write_topic("/wind/smoothed", s.t_ns, wind=s.wind, covariance=cov)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        code = main(["evaluate", str(bad), "--truth", str(flights / "val.mcap"), "--plot", str(tmp_path / "f.png")])
    assert code == 2 and not [r for r in record if "invalid value" in str(r.message)]
    line = _error(capsys)
    assert "bad-wind.mcap: /wind/smoothed: covariance at t = " in line
    assert "(sample 10) is not positive definite" in line
    assert _listing(tmp_path) == ["bad-wind.mcap"]


# ---------------------------------------------------------------- the command line itself


def test_factorwind_alone_prints_usage_and_exits_2(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: factorwind") and "calibrate" in err


def test_flights_may_follow_options(flights, tmp_path, capsys):
    cal = tmp_path / "x.toml"
    assert main(["calibrate", str(flights / "train.mcap"), "-o", str(cal), str(flights / "train.mcap"),
                 "--quiet"]) == 0
    assert cal.read_text().strip()
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:  # a missing flight is still argparse's one message
        main(["calibrate", "-o", str(cal)])
    assert exit_.value.code == 2
    assert "the following arguments are required: flights" in capsys.readouterr().err


def test_the_wind_plot_is_titled_and_powered_by_the_estimated_flight(flights, tmp_path, monkeypatch):
    import factorwind.plots

    seen = {}

    def capture(path, series, truth=None, power=None, title=None):
        seen.update(title=title, power=power)
        open(path, "wb").close()

    monkeypatch.setattr(factorwind.plots, "plot_wind", capture)
    assert main(["evaluate", str(flights / "wind.mcap"), "--truth", str(flights / "other.mcap"),
                 "--plot", str(tmp_path / "f.png")]) == 0
    assert seen["title"] == "val.mcap: wind estimate against the true wind in other.mcap"
    from factorwind.commands.evaluate import power_panel
    from factorwind.flightlog import read_flight

    own = power_panel(read_flight(flights / "val.mcap", required=()))
    np.testing.assert_allclose(seen["power"][1], own[1])  # the estimated flight's rotors, not the truth's
    assert seen["power"][2][:2] == ["1u: front right, upper, ccw", "1l: front right, lower, cw"]
