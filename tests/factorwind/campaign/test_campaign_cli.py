"""``factorwind campaign`` end to end: a two-worker local cluster, a corrupt flight, reruns and interruptions."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from factorwind.campaign.layout import partial_path, record_path, result_path
from factorwind.cli import build_parser, main
from factorwind.commands import campaign as campaign_verb
from factorwind.flightlog import read_flight

ROOT = Path(__file__).resolve().parents[3]
LIMIT_S = 240
"""No run of the cluster tests may take longer (a stuck cluster fails the test instead of hanging CI)."""


@pytest.fixture
def bounded_time():
    def expire(signum, frame):
        raise TimeoutError(f"campaign test took longer than {LIMIT_S} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(LIMIT_S)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def _report(out: Path) -> dict:
    return json.loads((out / "campaign.json").read_text())


def _status(report: dict) -> dict[str, str]:
    return {r["name"]: r["status"] for r in report["flights"]}


@pytest.fixture
def dummy_flight(tmp_path) -> Path:
    """A file that exists (the checks before any flight runs look no further)."""
    path = tmp_path / "north.mcap"
    path.write_bytes(b"")
    return path


def test_without_dask_one_line_names_the_extra(tmp_path, dummy_flight, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now raises ImportError
    rc = main(["campaign", str(dummy_flight), "-o", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and 'pip install "factorwind[campaign]"' in err
    assert not (tmp_path / "out").exists()


def test_bad_input_is_refused_before_any_flight_runs(tmp_path, dummy_flight, capsys):
    north = str(dummy_flight)
    twin = tmp_path / "other" / "north.mcap"
    twin.parent.mkdir()
    twin.write_bytes(b"")
    for argv, message in [
        ([north, "--bounds", "1,2"], "--bounds: expected 4 or 6 numbers"),
        ([north, str(tmp_path / "missing.mcap")], "missing.mcap: no such flight file"),
        ([north, str(twin)], "both would write flights/north.wind.mcap"),
        ([north, north], "given twice"),
        ([north, "--calibration", str(tmp_path / "none.toml")], "--calibration"),
        ([north, "--workers", "0"], "--workers: expected at least 1"),
    ]:
        assert main(["campaign", *argv, "-o", str(tmp_path / "out"), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "out" / "flights").exists()


def test_every_estimate_and_map_option_is_offered():
    """The campaign takes the verbs' own options: a new estimate or map option appears here by itself."""
    parser = build_parser()
    verbs = parser._subparsers._group_actions[0].choices
    options = {a.dest for a in verbs["campaign"]._actions}
    for verb, skip in (("estimate", campaign_verb.ESTIMATE_SKIP), ("map", campaign_verb.MAP_SKIP)):
        wanted = {a.dest for a in verbs[verb]._actions if a.dest != "help"} - skip
        assert wanted <= options, f"{verb} options missing from campaign: {wanted - options}"
    args = parser.parse_args(["campaign", "f.mcap", "-o", "out"])
    assert args.method == "smooth"


def _compare_npz(a: Path, b: Path) -> None:
    """Equal maps: names and counts exactly, numbers to 1e-9 (on two workers the campaign solves the map in two
    halves, the same system in another floating-point order: factorwind.mapping.split)."""
    with np.load(a) as x, np.load(b) as y:
        assert sorted(x.files) == sorted(y.files)
        for k in x.files:
            if x[k].dtype.kind == "f":
                np.testing.assert_allclose(x[k], y[k], rtol=0, atol=1e-9, err_msg=k)
            else:
                np.testing.assert_array_equal(x[k], y[k], err_msg=k)


@pytest.mark.slow
def test_two_worker_campaign_skips_reruns_and_resumes(tmp_path, campaign_flights, bounded_time, capsys):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    flights = [str(campaign_flights[n]) for n in ("north", "south", "broken")]
    argv = ["campaign", *flights, "-o", str(out), "--workers", "2", "--quiet"]

    assert main(argv) == 1  # one flight failed, the others went on
    report = _report(out)
    assert _status(report) == {"north": "done", "south": "done", "broken": "failed"}
    broken = next(r for r in report["flights"] if r["name"] == "broken")
    assert "broken.mcap" in broken["error"] and "\n" not in broken["error"]
    assert report["cluster"]["workers"] == 2 and report["map"]["flights"] == ["north", "south"]
    for r in report["flights"][:2]:
        assert r["wall_seconds"] > 0 and r["real_time_factor"] > 0 and r["peak_rss_mib"] > 0
        assert r["map_part_seconds"] > 0  # each good flight's map part was made by a worker

    # each result is what `factorwind estimate` writes, and the map what `factorwind map` makes of them
    results = [str(result_path(out, n)) for n in ("north", "south")]
    for name, flight, result in zip(("north", "south"), flights, results, strict=False):
        ref = tmp_path / f"{name}.ref.mcap"
        assert main(["estimate", flight, "--method", "smooth", "-o", str(ref), "--quiet"]) == 0
        a = read_flight(result, required=()).estimates["/wind/smoothed"]
        b = read_flight(ref, required=()).estimates["/wind/smoothed"]
        np.testing.assert_array_equal(a.wind, b.wind)
        np.testing.assert_array_equal(a.covariance, b.covariance)
    assert main(["map", *results, "-o", str(tmp_path / "refmap"), "--quiet"]) == 0
    _compare_npz(out / "map.npz", tmp_path / "refmap.npz")

    # run again: both good flights and the map are current
    stamp = os.stat(result_path(out, "north")).st_mtime_ns
    assert main(argv) == 1
    report = _report(out)
    assert _status(report) == {"north": "skipped", "south": "skipped", "broken": "failed"}
    assert report["map"]["status"] == "skipped"
    assert os.stat(result_path(out, "north")).st_mtime_ns == stamp

    # as if killed while south's result was being replaced: no record for it, and a temporary left over
    record_path(out, "south").unlink()
    partial_path(result_path(out, "south")).write_bytes(b"half a file")
    assert main(argv[:-1] + ["--no-map", "--quiet"]) == 1
    assert _status(_report(out)) == {"north": "skipped", "south": "done", "broken": "failed"}
    assert sorted(p.name for p in (out / "flights").iterdir()) == [  # the map parts stay from the first run
        "north.map-part.npz", "north.wind.json", "north.wind.mcap",
        "south.map-part.npz", "south.wind.json", "south.wind.mcap"]
    capsys.readouterr()


@pytest.mark.slow
def test_ctrl_c_keeps_finished_flights_and_a_rerun_finishes(tmp_path, campaign_flights, bounded_time):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "factorwind", "campaign", str(campaign_flights["north"]),
           str(campaign_flights["south"]), "-o", str(out), "--workers", "1", "--no-map", "--quiet"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    while proc.poll() is None and not any(record_path(out, n).exists() for n in ("north", "south")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    # a flight is finished once its record is written, whether or not the client heard of it before the signal
    finished = {n for n in ("north", "south") if record_path(out, n).exists()}
    assert finished, err
    assert all(result_path(out, n).is_file() for n in finished)
    if proc.returncode == 130:  # interrupted mid-campaign (else both had finished before the signal)
        assert err.strip().endswith("interrupted")
        assert set(_status(_report(out)).values()) <= {"done", "interrupted"}
    rerun = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=180)
    assert rerun.returncode == 0, rerun.stderr
    status = _status(_report(out))
    assert all(status[n] == "skipped" for n in finished) and set(status.values()) <= {"done", "skipped"}


@pytest.mark.slow
def test_a_worker_killed_mid_flight_is_retried_on_a_running_scheduler(tmp_path, campaign_flights, bounded_time):
    """``--scheduler`` of a cluster the test runs; one worker is killed while it estimates; Dask reruns the flight."""
    distributed = pytest.importorskip("distributed")
    import threading

    out = tmp_path / "out"
    flights = [str(campaign_flights[n]) for n in ("north", "south")]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  preload=["factorwind.campaign.preload"]) as cluster, \
            distributed.Client(cluster) as client:
        outcome = {}
        runner = threading.Thread(target=lambda: outcome.setdefault("rc", main(
            ["campaign", *flights, "-o", str(out), "--scheduler", cluster.scheduler_address, "--no-map", "--quiet"])))
        runner.start()
        busy = {}
        while runner.is_alive() and not busy:
            busy = {w: tasks for w, tasks in client.processing().items() if tasks}
            time.sleep(0.05)
        if busy:
            pids = client.run(os.getpid)
            os.kill(pids[next(iter(busy))], signal.SIGKILL)
        runner.join(timeout=LIMIT_S - 20)
    assert busy, "the campaign finished before a worker could be killed"
    assert outcome.get("rc") == 0
    assert _status(_report(out)) == {"north": "done", "south": "done"}
