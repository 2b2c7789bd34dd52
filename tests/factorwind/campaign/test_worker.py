"""One flight's task: skipped when current, redone after any change or interruption, failures reported."""

from __future__ import annotations

import numpy as np
import pytest

from factorwind.campaign import worker
from factorwind.campaign.hashing import settings_digest
from factorwind.campaign.layout import prepare_output, record_path, result_path
from factorwind.campaign.worker import FlightTask, estimate_flight
from factorwind.cli import main
from factorwind.errors import FlightLogError
from factorwind.flightlog import read_flight


@pytest.fixture
def fake_estimate(monkeypatch):
    """Replaces the estimate verb by one that writes the flight's bytes and counts its calls."""
    calls = []

    def run(task, output):
        calls.append(task.name)
        output.write_bytes(open(task.flight, "rb").read() + repr(sorted(task.estimate.items())).encode())
        return []

    monkeypatch.setattr(worker, "_run_estimate", run)
    return calls


def _task(tmp_path, flight, settings=None):
    settings = settings or {"method": "smooth"}
    return FlightTask(str(flight), flight.stem, str(tmp_path / "out"), settings_digest(settings, {}), settings)


@pytest.fixture
def flight(tmp_path):
    prepare_output(tmp_path / "out")
    path = tmp_path / "f.mcap"
    path.write_bytes(b"flight bytes")
    return path


def test_second_run_skips_a_current_result(tmp_path, flight, fake_estimate):
    first = estimate_flight(_task(tmp_path, flight))
    second = estimate_flight(_task(tmp_path, flight))
    assert (first["status"], second["status"]) == ("done", "skipped")
    assert fake_estimate == ["f"]
    assert second["key"] == first["key"] and second["wall_seconds"] == first["wall_seconds"]
    assert sorted(p.name for p in (tmp_path / "out" / "flights").iterdir()) == ["f.wind.json", "f.wind.mcap"]


def test_changed_flight_or_settings_is_redone(tmp_path, flight, fake_estimate):
    estimate_flight(_task(tmp_path, flight))
    assert estimate_flight(_task(tmp_path, flight, {"method": "online"}))["status"] == "done"
    flight.write_bytes(b"other flight bytes")
    assert estimate_flight(_task(tmp_path, flight, {"method": "online"}))["status"] == "done"
    assert len(fake_estimate) == 3


def test_result_without_its_record_is_redone(tmp_path, flight, fake_estimate):
    """An interruption between the result's rename and its record's: the result is not trusted."""
    estimate_flight(_task(tmp_path, flight))
    record_path(tmp_path / "out", "f").unlink()
    assert estimate_flight(_task(tmp_path, flight))["status"] == "done"
    assert len(fake_estimate) == 2


def test_interrupted_estimate_leaves_no_record_and_no_temporary(tmp_path, flight, monkeypatch):
    def interrupted(task, output):
        output.write_bytes(b"half")
        raise KeyboardInterrupt

    monkeypatch.setattr(worker, "_run_estimate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        estimate_flight(_task(tmp_path, flight))
    assert list((tmp_path / "out" / "flights").iterdir()) == []


def test_failure_is_one_line_and_removes_a_stale_result(tmp_path, flight, fake_estimate, monkeypatch):
    estimate_flight(_task(tmp_path, flight))
    flight.write_bytes(b"now corrupt")

    def fails(task, output):
        raise FlightLogError(f"{task.flight}: not an MCAP file\n(second line)")

    monkeypatch.setattr(worker, "_run_estimate", fails)
    rec = estimate_flight(_task(tmp_path, flight))
    assert rec["status"] == "failed" and rec["error"] == f"{flight}: not an MCAP file"
    assert not result_path(tmp_path / "out", "f").exists() and not record_path(tmp_path / "out", "f").exists()


def test_missing_flight_fails_with_its_path(tmp_path, flight):
    rec = estimate_flight(_task(tmp_path, tmp_path / "gone.mcap"))
    assert rec["status"] == "failed" and "gone.mcap: cannot read" in rec["error"]


@pytest.mark.slow
def test_task_result_equals_the_estimate_verb(tmp_path, campaign_flights):
    """In-process, no Dask: the task runs `factorwind estimate`; same estimates, bit for bit."""
    out = tmp_path / "out"
    prepare_output(out)
    settings = {"method": "smooth", "state_rate": 4.0}
    task = FlightTask(str(campaign_flights["north"]), "north", str(out), settings_digest(settings, {}), settings)
    rec = estimate_flight(task)
    assert rec["status"] == "done" and rec["flight_seconds"] == pytest.approx(10, abs=0.5)
    assert rec["real_time_factor"] > 0 and rec["peak_rss_mib"] > 0
    ref = tmp_path / "ref.wind.mcap"
    assert main(["estimate", str(campaign_flights["north"]), "-o", str(ref), "--method", "smooth",
                 "--state-rate", "4", "--quiet"]) == 0
    a = read_flight(result_path(out, "north"), required=()).estimates["/wind/smoothed"]
    b = read_flight(ref, required=()).estimates["/wind/smoothed"]
    np.testing.assert_array_equal(a.t_ns, b.t_ns)
    np.testing.assert_array_equal(a.wind, b.wind)
    np.testing.assert_array_equal(a.covariance, b.covariance)
