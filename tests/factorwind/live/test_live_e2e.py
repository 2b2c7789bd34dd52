"""replay → live on the loopback: the estimate of ``estimate --method online``, WIND_COV to an independent
listener, a Foxglove client, link faults.  In-process (threads), bounded in time."""

import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pymavlink")

from conftest import free_tcp_port, free_udp_port  # noqa: E402

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate  # noqa: E402
from factorwind.flightlog import Esc, Flight, Imu, Pose, read_flight  # noqa: E402
from factorwind.live.dialect import connect  # noqa: E402
from factorwind.live.replay import LinkFaults, replay  # noqa: E402
from factorwind.live.session import LiveOptions, LiveSession  # noqa: E402

pytestmark = pytest.mark.slow  # replay into live over loopback sockets: several s each

SAMPLE = Path(__file__).parents[3] / "datasets" / "sample-flight.mcap"
SECONDS = 6.0  # of the sample flight replayed


@pytest.fixture(scope="module")
def flight():
    return read_flight(SAMPLE, required=("/imu", "/pose", "/esc"))


@pytest.fixture(scope="module")
def config(flight):
    noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
    # the stream cannot drop the force bias for a small heading range as a recorded flight may
    return EstimatorConfig(noise=noise).with_(calibration={"force_bias_min_heading_range": 0.0})


def head(flight, seconds):
    """The flight's first ``seconds`` (what the online estimator has seen by then)."""
    def cut(series, cls, names):
        keep = series.t < seconds
        extra = {n: getattr(series, n)[keep] for n in names if getattr(series, n) is not None}
        return cls(series.t[keep], t_ns=series.t_ns[keep], **extra)

    return Flight(path=flight.path, t0_ns=flight.t0_ns, metadata=flight.metadata, vehicle_toml=flight.vehicle_toml,
                  imu=cut(flight.imu, Imu, ("accel", "gyro")),
                  pose=cut(flight.pose, Pose, ("position", "velocity", "orientation", "angular_velocity")),
                  esc=cut(flight.esc, Esc, ("rotor_speed", "current", "voltage")))


def start_live(opts):
    """LiveSession in a thread; returns (session, thread, result dict) once it listens."""
    ready, result = threading.Event(), {}
    session = LiveSession(opts, out=None, on_ready=lambda s: ready.set())

    def run():
        try:
            result["stats"] = session.run()
        except BaseException as exc:  # reported by the test
            result["error"] = exc
            ready.set()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(60), "live did not start"
    assert "error" not in result, result.get("error")
    return session, thread, result


def drain_wind_cov(conn, seconds=1.0):
    """WIND_COV packets that came back to the replay's socket, decoded by pymavlink's own ArduPilot dialect."""
    from pymavlink.dialects.v20 import ardupilotmega

    parser, out, end = ardupilotmega.MAVLink(None), [], time.monotonic() + seconds
    conn.port.settimeout(0.1)
    while time.monotonic() < end:
        try:
            data = conn.port.recv(65536)
        except (TimeoutError, BlockingIOError, OSError):
            continue
        out += [m for m in parser.parse_buffer(data) or [] if m.get_type() == "WIND_COV"]
    return out


def test_replay_into_live_gives_the_batch_online_estimate_and_wind_cov(flight, config, tmp_path):
    port = free_udp_port()
    out = tmp_path / "live.mcap"
    opts = LiveOptions(url=f"udpin:127.0.0.1:{port}", vehicle=flight.vehicle, config=config, send_wind=True,
                       record=str(out), foxglove_port=0, status_interval=0.5, idle_exit=2.0, max_seconds=90)
    session, thread, result = start_live(opts)
    fox = threading.Thread(target=lambda: result.update(fox=foxglove_client(session.port)), daemon=True)
    fox.start()
    conn = connect(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, input=False)
    counts = replay(flight, conn, speed=2.0, duration=SECONDS)
    assert counts["lost"] == 0 and counts["sent"] > 5000
    heard = drain_wind_cov(conn, 3.0)
    thread.join(60)
    fox.join(10)
    assert not thread.is_alive() and "error" not in result, result.get("error")
    stats = result["stats"]
    assert stats["drops"].get("seq_lost", 0) == 0 and stats["system"] == 1

    ref = estimate(head(flight, SECONDS), method="online", config=config)
    rec = read_flight(out, required=("/imu", "/pose", "/esc", "/wind/estimate"))
    live = rec.series("/wind/estimate")
    t = live.t_ns / 1e9
    k = np.searchsorted(ref.t, t - 1e-9)
    assert len(t) >= 0.8 * len(ref.t) and np.allclose(ref.t[k], t, atol=1e-6)
    assert np.max(np.abs(live.wind - ref.wind[k])) < 0.02  # m/s
    sigma = np.sqrt(np.einsum("kii->ki", live.covariance))
    np.testing.assert_allclose(sigma, ref.sigma[k], rtol=0.05)
    # the recording is a flight log the batch estimator reads, with the sensor noise the live one used
    assert SensorNoise.from_metadata(rec.metadata["sensor_noise"]) == config.noise
    assert rec.vehicle.text == flight.vehicle.text

    # an independent listener (pymavlink's stock dialect) got WIND_COV carrying the same estimates
    assert len(heard) >= len(t) - 2
    stamp = np.array([m.time_usec for m in heard]) * 1e-6
    j = np.searchsorted(t, stamp - 1e-7)
    np.testing.assert_allclose(t[j], stamp, atol=1e-6)
    np.testing.assert_allclose([[m.wind_x, m.wind_y, m.wind_z] for m in heard], live.wind[j], atol=1e-5)
    np.testing.assert_allclose([m.var_horiz for m in heard], live.covariance[j, 0, 0] + live.covariance[j, 1, 1],
                               rtol=1e-5)

    # the Foxglove client saw the wind channel advertised and at least one message on it
    fox_result = result.get("fox")
    assert fox_result is not None and fox_result["advertised"] and fox_result["messages"] >= 1
    assert {"north", "north_lo", "north_hi", "east_sigma", "speed"} <= set(fox_result["first"])


def foxglove_client(port):
    """Subscribe to /wind over the Foxglove WebSocket protocol; returns what came in 10 s at most."""
    from websockets.sync.client import connect as ws_connect

    got = {"advertised": False, "messages": 0, "first": {}}
    end = time.monotonic() + 20
    with ws_connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                    open_timeout=10) as ws:
        while time.monotonic() < end and got["messages"] < 2:
            try:
                frame = ws.recv(timeout=1.0)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        if ch["topic"] == "/wind":
                            got["advertised"] = True
                            sub = {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": ch["id"]}]}
                            ws.send(json.dumps(sub))
            elif frame[0] == 1:  # message data: opcode, subscription id u32, log time u64, payload
                got["messages"] += 1
                got["first"] = got["first"] or json.loads(frame[13:])
    return got


def test_link_faults_a_drop_and_a_second_system_are_counted_and_survived(flight, config):
    port = free_udp_port()
    opts = LiveOptions(url=f"udpin:127.0.0.1:{port}", vehicle=flight.vehicle, config=config, send_wind=True,
                       system=1, status_interval=0.5, idle_exit=2.0, max_seconds=90)
    session, thread, result = start_live(opts)
    conn = connect(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, input=False)
    other = connect(f"udpout:127.0.0.1:{port}", source_system=2, source_component=1, input=False)
    stop = threading.Event()

    def second_system():  # another vehicle on the link, with its own (wrong) IMU
        while not stop.wait(0.05):
            other.mav.heartbeat_send(2, 3, 0, 0, 4)
            other.mav.highres_imu_send(int(time.monotonic() * 1e6), 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x3F)

    intruder = threading.Thread(target=second_system, daemon=True)
    faults = LinkFaults(loss=0.1, duplicate=0.05, reorder=0.05, drop=(3.0, 2.0), seed=3)
    intruder.start()
    counts = replay(flight, conn, speed=2.0, duration=8.0, faults=faults)
    stop.set()
    thread.join(60)
    assert not thread.is_alive() and "error" not in result, result.get("error")
    assert counts["lost"] > 0 and counts["dropped"] > 0
    stats = result["stats"]
    drops = stats["drops"]
    assert stats["system"] == 1 and drops["other_system"] > 0
    assert drops["seq_lost"] > 0 and drops.get("imu:duplicate", 0) + drops.get("esc:duplicate", 0) > 0
    assert sum(v for k, v in drops.items() if k.endswith(":late")) > 0
    assert not stats["estimator_errors"]
    t = np.array([e[0] for e in session.estimates])
    sigma_h = np.array([np.sqrt(e[2][0, 0] + e[2][1, 1]) for e in session.estimates])
    assert np.all(np.diff(t) > 0) and np.allclose(np.diff(t), 0.2)  # every interval, the drop's too
    # the drop covers 3-5 s of the flight: σ widens over it, and estimates resume within 1 s of its end
    before, during = sigma_h[(t > 2.0) & (t < 3.0)], sigma_h[(t > 4.0) & (t < 5.0)]
    assert during.max() > 1.2 * before.mean()
    after = t[(t > 5.0)]
    assert after.size and after.min() < 6.0


def test_a_missing_stream_is_named_with_what_to_enable(flight, config, monkeypatch):
    import io

    from factorwind.live import session as session_module

    monkeypatch.setattr(session_module, "MISSING_AFTER", 0.5)
    port = free_udp_port()
    out = io.StringIO()
    opts = LiveOptions(url=f"udpin:127.0.0.1:{port}", vehicle=flight.vehicle, config=config, status_interval=0.5,
                       max_seconds=4.0)
    ready, result = threading.Event(), {}
    session = LiveSession(opts, out=out, on_ready=lambda s: ready.set())
    thread = threading.Thread(target=lambda: result.update(stats=session.run()), daemon=True)
    thread.start()
    assert ready.wait(60)
    conn = connect(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, input=False)
    end = time.monotonic() + 2.5
    k = 0
    while time.monotonic() < end:  # heartbeats and IMU only: no pose, no ESC
        conn.mav.heartbeat_send(13, 12, 0, 0, 4)
        conn.mav.highres_imu_send(k * 10_000, 0, 0, -9.8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x3F)
        k += 1
        time.sleep(0.01)
    thread.join(30)
    lines = out.getvalue().splitlines()
    esc = [line for line in lines if line.startswith("factorwind live: no esc samples from system 1")]
    assert esc and "ESC_STATUS" in esc[0] and "mavlink stream" in esc[0] and "ESC_TELEMETRY_1_TO_4" in esc[0]
    assert any(line.startswith("factorwind live: no pose samples") for line in lines)
    assert not any(line.startswith("factorwind live: no imu samples") for line in lines)
    assert any("HIGHRES_IMU" in line and "/s" in line for line in lines)  # the status line's rates


def test_over_tcp_the_estimate_and_wind_cov_flow_too(flight, config):
    from pymavlink.dialects.v20 import ardupilotmega

    port = free_tcp_port()
    opts = LiveOptions(url=f"tcpin:127.0.0.1:{port}", vehicle=flight.vehicle, config=config, send_wind=True,
                       status_interval=0.5, idle_exit=2.0, max_seconds=60)
    session, thread, result = start_live(opts)
    conn = connect(f"tcp:127.0.0.1:{port}", source_system=1, source_component=1, input=False)
    replay(flight, conn, speed=3.0, duration=3.0)
    parser, heard, end = ardupilotmega.MAVLink(None), [], time.monotonic() + 5
    conn.port.settimeout(0.2)
    while time.monotonic() < end and len(heard) < 5:
        try:
            data = conn.port.recv(65536)
        except (TimeoutError, BlockingIOError):
            continue
        heard += [m for m in parser.parse_buffer(data) or [] if m.get_type() == "WIND_COV"]
    conn.close()
    thread.join(30)
    assert not thread.is_alive() and "error" not in result, result.get("error")
    assert len(session.estimates) >= 10 and len(heard) >= 5


def test_ardupilot_esc_telemetry_feeds_the_estimate_too(flight, config):
    port = free_udp_port()
    opts = LiveOptions(url=f"udpin:127.0.0.1:{port}", vehicle=flight.vehicle, config=config, status_interval=0.5,
                       idle_exit=2.0, max_seconds=60)
    session, thread, result = start_live(opts)
    conn = connect(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, input=False)
    replay(flight, conn, speed=3.0, duration=3.0, esc_mode="telemetry")
    thread.join(30)
    assert not thread.is_alive() and "error" not in result, result.get("error")
    assert session.assembler.source["esc"] == "ESC_TELEMETRY" and result["stats"]["messages"]["ESC_TELEMETRY_5_TO_8"]
    ref = estimate(head(flight, 3.0), method="online", config=config)
    t = np.array([e[0] for e in session.estimates])
    wind = np.array([e[1] for e in session.estimates])
    k = np.searchsorted(ref.t, t - 1e-9)
    assert len(t) >= 10 and np.allclose(ref.t[k], t)
    # rpm as uint16 and current in cA: a little coarser than ESC_STATUS, still within 2 cm/s here
    assert np.max(np.abs(wind - ref.wind[k])) < 0.02
