"""``factorwind live`` / ``replay`` from the command line: one-line errors, and Ctrl-C leaves a complete MCAP."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("pymavlink")

from conftest import free_udp_port  # noqa: E402

from factorwind.cli import main  # noqa: E402

ROOT = Path(__file__).parents[3]
SAMPLE = ROOT / "datasets" / "sample-flight.mcap"


def test_without_pymavlink_live_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pymavlink", None)
    assert main(["live", "--mavlink", "udpin:127.0.0.1:1", "--vehicle", "tomic2016-hexa"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "pip install 'factorwind[live]'" in err


def test_a_connection_that_cannot_open_is_one_line(capsys):
    assert main(["live", "--mavlink", "/nonexistent/ttyACM9", "--vehicle", "tomic2016-hexa", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--mavlink /nonexistent/ttyACM9: cannot open the connection" in err


def test_replay_rejects_bad_faults(capsys):
    assert main(["replay", str(SAMPLE), "--mavlink", "udpout:127.0.0.1:9", "--loss", "1.5"]) == 2
    assert "--loss: expected a fraction in [0, 1)" in capsys.readouterr().err


@pytest.mark.slow
def test_ctrl_c_during_live_leaves_a_complete_recording_that_estimate_reads(tmp_path):
    from factorwind.flightlog import read_flight
    from factorwind.live.dialect import connect
    from factorwind.live.replay import replay

    port = free_udp_port()
    out = tmp_path / "live.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-m", "factorwind", "live", "--mavlink", f"udpin:127.0.0.1:{port}",
                             "--vehicle", str(SAMPLE), "--sensor-noise", str(SAMPLE), "--record", str(out),
                             "--send-wind", "--duration", "120"],
                            stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        end = time.monotonic() + 90
        while not any("listening" in line for line in lines):
            assert time.monotonic() < end and proc.poll() is None, "live did not start: " + "".join(lines)
            time.sleep(0.2)
        conn = connect(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, input=False)
        stop_at = time.monotonic() + 1e9
        sender = threading.Thread(target=replay, args=(read_flight(SAMPLE),  conn),
                                  kwargs={"speed": 2.0, "duration": 10.0, "stop": lambda: time.monotonic() > stop_at},
                                  daemon=True)
        sender.start()
        end = time.monotonic() + 60
        while not any(" | wind N" in line for line in lines):  # estimates are coming
            assert time.monotonic() < end and proc.poll() is None, "no estimate: " + "".join(lines)
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)  # mid-stream: the replay is still sending
        assert proc.wait(60) == 0, "".join(lines)
        stop_at = 0
        sender.join(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(5)
    assert out.is_file() and not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert any(line.startswith("live:") and "wrote" in line for line in lines)
    rec = read_flight(out, required=("/imu", "/pose", "/esc", "/wind/estimate"))
    assert len(rec.series("/wind/estimate").t) >= 2
    assert main(["estimate", str(out), "-o", str(tmp_path / "est.mcap"), "--quiet"]) == 0
    assert read_flight(tmp_path / "est.mcap", required=("/wind/estimate",)).series("/wind/estimate") is not None


def test_live_options_follow_estimates():
    from factorwind.cli import build_parser
    from factorwind.commands.live import options_from_args

    args = build_parser().parse_args(["live", "--mavlink", "udpin:127.0.0.1:1", "--vehicle", str(SAMPLE),
                                      "--sensor-noise", str(SAMPLE), "--self-calibration", "none",
                                      "--set", "power.esc_cutoff=3"])
    opts = options_from_args(args)
    assert opts.config.calibration.states == () and opts.config.power.esc_cutoff == 3.0
    assert opts.config.noise.rotor_speed == 2.0 and opts.vehicle.n_rotors == 6


def test_without_foxglove_sdk_the_view_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "foxglove", None)
    port = free_udp_port()
    assert main(["live", "--mavlink", f"udpin:127.0.0.1:{port}", "--vehicle", "tomic2016-hexa", "--foxglove", "0",
                 "--duration", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("factorwind live: error: --foxglove needs foxglove-sdk: pip install 'factorwind[live]'")
