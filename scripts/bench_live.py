"""Benchmark of the live MAVLink path on the loopback: replay → ``factorwind live`` (a subprocess) → WIND_COV.

    python scripts/bench_live.py [--flight datasets/sample-flight.mcap] [--duration 60]
                                 [--only update,stages,latency,cpu,faults]

* latency: replay at ``--latency-speed`` (10×); per WIND_COV, the time from the replay's write of the last
  input its interval needs (the first pose and ESC sample past the interval's end plus the ESC filter's delay,
  and the IMU to its end) to the WIND_COV's arrival here (end to end, both clocks CLOCK_MONOTONIC), and the
  live process's own figure (newest datagram read → WIND_COV written); p50 / p99.
* cpu: replay at 1× for ``--cpu-duration`` s; the live process's CPU time over the span it received packets.
* update: the estimator alone in this process: the flight pushed in ``--chunk`` s pieces (as ``live`` hands
  them over), the wall and CPU time of every ``OnlineEstimator.update`` that completed an interval, per
  interval, after the first ``--warmup`` s (median / p99), and its winds against ``estimate --method online``.
* stages: the live loop's stages offline in this process: ``--duration`` s of the flight replayed as fast as
  the loopback takes it into a socket, then its datagrams decoded, assembled, handed to the estimator and
  estimated as ``live`` does it; CPU ms per second of flight of each stage.
* faults: horizontal RMSE against ``/wind/truth`` of ``estimate --method online`` on the flight, of live
  loss-free, live with 10 % loss, and live with a 5 s drop; and how soon estimates resume after the drop.

Prints one JSON document; every figure comes with the command line that measured it.  The machine's load
(``os.getloadavg``) is printed with it: the live loop shares the cores with whatever else runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate  # noqa: E402
from factorwind.estimation.measurements import power_filter_delay  # noqa: E402
from factorwind.flightlog import read_flight  # noqa: E402
from factorwind.live.dialect import connect  # noqa: E402
from factorwind.live.replay import LinkFaults, replay  # noqa: E402


def free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Live:
    """``factorwind live`` as a subprocess on a free UDP port, recording and writing its stats."""

    def __init__(self, flight_path: Path, folder: Path, name: str):
        self.port = free_port()
        self.record = folder / f"{name}.mcap"
        self.stats_path = folder / f"{name}.json"
        self.cmd = [sys.executable, "-m", "factorwind", "live", "--mavlink", f"udpin:127.0.0.1:{self.port}",
                    "--vehicle", str(flight_path), "--sensor-noise", str(flight_path), "--send-wind",
                    "--record", str(self.record), "--stats", str(self.stats_path), "--exit-after-idle", "8"]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.log = open(folder / f"{name}.log", "w+")  # noqa: SIM115 - closed in finish()
        self.proc = subprocess.Popen(self.cmd, stderr=self.log, env=env)
        end = time.monotonic() + 180
        while True:
            self.log.seek(0)
            if "listening" in self.log.read():
                break
            if time.monotonic() > end or self.proc.poll() is not None:
                raise SystemExit(f"live did not start: {' '.join(self.cmd)}")
            time.sleep(0.2)

    def finish(self) -> dict:
        self.proc.wait(600)
        self.log.close()
        return json.loads(self.stats_path.read_text())


def run_pair(flight, flight_path: Path, folder: Path, name: str, speed: float, duration: float | None,
             faults: LinkFaults | None = None):
    """One replay into one live process; returns (stats, WIND_COV [(wall, time_usec, wind, var_h)], writes)."""
    from pymavlink.dialects.v20 import ardupilotmega

    live = Live(flight_path, folder, name)
    conn = connect(f"udpout:127.0.0.1:{live.port}", source_system=1, source_component=1, input=False)
    heard, writes, done = [], [], threading.Event()

    def listen():
        parser = ardupilotmega.MAVLink(None)
        conn.port.settimeout(0.05)
        while not done.is_set():
            try:
                data = conn.port.recv(65536)
            except (TimeoutError, BlockingIOError, OSError):
                continue
            now = time.monotonic()
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "WIND_COV":
                    heard.append((now, m.time_usec, (m.wind_x, m.wind_y, m.wind_z), m.var_horiz))

    listener = threading.Thread(target=listen, daemon=True)
    listener.start()
    counts = replay(flight, conn, speed=speed, duration=duration, faults=faults,
                    on_send=lambda t, wall: writes.append((t, wall)))
    stats = live.finish()
    done.set()
    listener.join(5)
    replay_cmd = (f"factorwind replay {flight_path} --mavlink udpout:127.0.0.1:PORT --speed {speed:g}"
                  + (f" --duration {duration:g}" if duration else "") + _fault_args(faults))
    stats["commands"] = [" ".join(live.cmd[1:]).replace(sys.executable, "python"), replay_cmd]
    stats["replay"] = counts
    return stats, heard, np.array(writes), live.record


def _fault_args(faults: LinkFaults | None) -> str:
    if faults is None:
        return ""
    out = ""
    for name in ("loss", "duplicate", "reorder"):
        if getattr(faults, name):
            out += f" --{name} {getattr(faults, name):g}"
    if faults.drop:
        out += f" --drop {faults.drop[0]:g},{faults.drop[1]:g}"
    return out + f" --seed {faults.seed}"


def needed_time(flight, t_mid: np.ndarray, dt: float, latency: float) -> np.ndarray:
    """Log time of the last input the online estimator waits for before estimating the interval at t_mid."""
    end = t_mid + 0.5 * dt
    delay = latency - 0.5 * dt
    period = float(np.median(np.diff(flight.esc.t)))

    def first(t, after, strict=True):
        i = np.searchsorted(t, after, side="right" if strict else "left")
        return t[np.minimum(i, len(t) - 1)]

    return np.maximum.reduce([first(flight.pose.t, end + delay), first(flight.esc.t, end + delay + period),
                              first(flight.imu.t, end, strict=False)])


def update_cost(flight, cfg, duration: float, chunk: float, warmup: float) -> dict:
    """Per-interval wall and CPU ms of OnlineEstimator.update in this process (see the module docstring)."""
    from factorwind.estimation.stream import OnlineEstimator

    est = OnlineEstimator(flight.vehicle, cfg)
    t_first = flight.pose.t[0]
    edges = np.arange(t_first, t_first + duration + chunk, chunk)
    wall, cpu, out = [], [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        for name in ("imu", "esc", "pose"):
            s = getattr(flight, name)
            m = (s.t >= a) & (s.t < b)
            if not m.any():
                continue
            if name == "imu":
                est.add_imu(s.t[m], s.accel[m], s.gyro[m])
            elif name == "esc":
                est.add_esc(s.t[m], s.rotor_speed[m], s.current[m])
            else:
                est.add_pose(s.t[m], s.position[m], s.velocity[m], s.orientation[m],
                             None if s.angular_velocity is None else s.angular_velocity[m])
        tic, c0 = time.perf_counter(), time.process_time()
        done = est.update()
        if done and a >= t_first + warmup:
            wall.append((time.perf_counter() - tic) / len(done))
            cpu.append((time.process_time() - c0) / len(done))
        out += done
    ref = estimate(flight, method="online", config=cfg)
    t = np.array([e.t for e in out])
    k = np.searchsorted(ref.t, t - 1e-9)
    wind = np.array([e.wind for e in out])
    sigma = np.sqrt(np.einsum("kii->ki", np.array([e.covariance for e in out])))
    ms = {"wall": np.array(wall) * 1e3, "cpu": np.array(cpu) * 1e3}
    return {"intervals": len(wall), **{f"{name}_ms": {"p50": float(np.median(v)), "p99": float(np.percentile(v, 99))}
                                       for name, v in ms.items()},
            "max_abs_wind_diff_vs_estimate_online": float(np.max(np.abs(wind - ref.wind[k]))),
            "max_rel_sigma_diff": float(np.max(np.abs(sigma / ref.sigma[k] - 1)))}


def stage_costs(flight, cfg, duration: float) -> dict:
    """CPU ms per flight second of decoding, assembling, handing over and estimating (module docstring)."""
    import socket

    from factorwind.estimation.stream import OnlineEstimator
    from factorwind.live.dialect import mavlink
    from factorwind.live.fastdecode import FrameDecoder
    from factorwind.live.receiver import Assembler, esc_order

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16 << 20)
    rx.bind(("127.0.0.1", 0))
    conn = connect(f"udpout:127.0.0.1:{rx.getsockname()[1]}", source_system=1, source_component=1, input=False)
    replay(flight, conn, speed=20.0, duration=duration)
    rx.settimeout(0.5)
    grams = []
    try:
        while True:
            grams.append(rx.recv(65536))
    except (TimeoutError, OSError):
        pass
    rx.close()
    mod = mavlink()
    mav, dec = mod.MAVLink(None), FrameDecoder(mod)
    asm, est = Assembler(flight.vehicle.n_rotors, esc_order(flight.vehicle)), OnlineEstimator(flight.vehicle, cfg)
    cpu = dict.fromkeys(("decode", "assemble", "hand_over", "estimate"), 0.0)
    n_est = 0
    for i in range(0, len(grams), 10):  # about what a loop iteration reads at 10x
        c = time.process_time()
        msgs = [m for g in grams[i:i + 10] for m in dec.parse(g, mav)]
        cpu["decode"] += time.process_time() - c
        c = time.process_time()
        for m in msgs:
            asm.feed(m)
        need = est.waiting_for()
        batch = asm.drain() if not need or all((getattr(asm, k).last or -np.inf) > v for k, v in need.items()) \
            else {}
        cpu["assemble"] += time.process_time() - c
        c = time.process_time()
        for name, b in batch.items():
            if name == "imu":
                est.add_imu(b["t"], b["accel"], b["gyro"])
            elif name == "esc":
                est.add_esc(b["t"], b["rotor_speed"], b["current"])
            else:
                est.add_pose(b["t"], b["position"], b["velocity"], b["orientation"], b.get("angular_velocity"))
        cpu["hand_over"] += time.process_time() - c
        c = time.process_time()
        n_est += len(est.update()) if batch else 0
        cpu["estimate"] += time.process_time() - c
    per_s = {k: v / duration * 1e3 for k, v in cpu.items()}
    return {"datagrams": len(grams), "messages": dec.fast + dec.passed, "estimates": n_est,
            "cpu_ms_per_flight_second": per_s, "total": sum(per_s.values())}


def horizontal_rmse(t, wind, truth) -> float:
    tw = np.column_stack([np.interp(t, truth.t, truth.wind[:, i]) for i in range(2)])
    return float(np.sqrt(np.mean(np.sum((wind[:, :2] - tw) ** 2, axis=1))))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--flight", default=str(ROOT / "datasets" / "sample-flight.mcap"))
    p.add_argument("--duration", type=float, default=60.0, help="s of the flight replayed (latency, faults)")
    p.add_argument("--latency-speed", type=float, default=10.0)
    p.add_argument("--fault-speed", type=float, default=10.0, help="replay speed of the loss-free and loss runs")
    p.add_argument("--drop-speed", type=float, default=1.0,
                   help="replay speed of the drop run (1: the wall-clock resume time means what it says)")
    p.add_argument("--cpu-duration", type=float, default=20.0, help="s replayed at 1x for the CPU figure")
    p.add_argument("--chunk", type=float, default=0.02, help="s of samples pushed at a time (update)")
    p.add_argument("--warmup", type=float, default=3.0, help="s of the flight not timed (update)")
    p.add_argument("--only", default="update,stages,latency,cpu,faults")
    args = p.parse_args(argv)
    parts = set(args.only.split(","))
    path = Path(args.flight)
    flight = read_flight(path, required=("/imu", "/pose", "/esc"))
    report = {"command": "python scripts/bench_live.py " + " ".join(argv if argv is not None else sys.argv[1:]),
              "loadavg_before": os.getloadavg()}
    with tempfile.TemporaryDirectory(prefix="bench-live-") as tmp:
        folder = Path(tmp)
        cfg = EstimatorConfig()
        dt = 1.0 / cfg.state_rate
        period = float(np.median(np.diff(flight.esc.t)))
        filter_latency = 0.5 * dt + power_filter_delay(cfg.power.esc_cutoff, 1.0 / period)

        def end_to_end(heard, writes) -> dict:
            stamp = np.array([h[1] for h in heard]) * 1e-6
            need = needed_time(flight, stamp, dt, filter_latency)
            k = np.minimum(np.searchsorted(writes[:, 0], need - 1e-9), len(writes) - 1)
            e2e = (np.array([h[0] for h in heard]) - writes[k, 1]) * 1e3
            worst = np.argsort(e2e)[-3:][::-1]
            return {"p50": float(np.percentile(e2e, 50)), "p99": float(np.percentile(e2e, 99)),
                    "worst": [[round(float(stamp[i] - stamp[0]), 2), round(float(e2e[i]), 1)] for i in worst]}

        if "update" in parts:
            noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
            report["update"] = update_cost(flight, EstimatorConfig(noise=noise), args.duration, args.chunk,
                                           args.warmup)
        if "stages" in parts:
            noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
            report["stages"] = stage_costs(flight, EstimatorConfig(noise=noise), min(args.duration, 20.0))
        if "latency" in parts:
            stats, heard, writes, _ = run_pair(flight, path, folder, "latency", args.latency_speed, args.duration)
            report["latency"] = {"speed": args.latency_speed, "wind_cov": len(heard),
                                 "end_to_end_ms": end_to_end(heard, writes),
                                 "in_live_ms": stats["latency_ms"], "drops": stats["drops"],
                                 "cpu_fraction_streaming": stats["streaming"], "commands": stats["commands"]}
        if "cpu" in parts:
            stats, heard, writes, _ = run_pair(flight, path, folder, "cpu", 1.0, args.cpu_duration)
            report["cpu_1x"] = {"streaming": stats["streaming"], "wind_cov": len(heard),
                                "end_to_end_ms": end_to_end(heard, writes),
                                "in_live_latency_ms": stats["latency_ms"], "commands": stats["commands"]}
        if "faults" in parts:
            truth = flight.series("/wind/truth")
            noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
            ref = estimate(flight, method="online", config=EstimatorConfig(noise=noise))
            keep = ref.t < args.duration
            out = {"estimate_online": horizontal_rmse(ref.t[keep], ref.wind[keep], truth),
                   "reference_command": f"factorwind estimate {path} --method online -o OUT.mcap"}
            drop_start = min(20.0, 0.4 * args.duration)
            runs = {"loss_free": None, "loss_10pct": LinkFaults(loss=0.1, seed=1),
                    "drop_5s": LinkFaults(drop=(drop_start, 5.0), seed=1)}
            for name, faults in runs.items():
                speed = args.drop_speed if name == "drop_5s" else args.fault_speed
                stats, heard, writes, record = run_pair(flight, path, folder, name, speed, args.duration, faults)
                w = read_flight(record, required=("/wind/estimate",)).series("/wind/estimate")
                t = w.t_ns / 1e9
                entry = {"rmse_horizontal": horizontal_rmse(t, w.wind, truth), "estimates": len(t),
                         "drops": stats["drops"], "estimator_errors": stats["estimator_errors"],
                         "commands": stats["commands"]}
                if name == "loss_free":  # against estimate --method online, interval by interval
                    k = np.searchsorted(ref.t, t - 1e-9)
                    sig = np.sqrt(np.einsum("kii->ki", w.covariance))
                    entry["max_abs_diff_vs_estimate_online"] = np.max(np.abs(w.wind - ref.wind[k]), axis=0).tolist()
                    entry["max_rel_sigma_diff"] = np.max(np.abs(sig / ref.sigma[k] - 1), axis=0).tolist()
                if faults is not None and faults.drop:
                    back = drop_start + 5.0
                    after = t[t >= back]
                    entry["first_stamp_after_drop_s"] = float(after.min() - back) if after.size else None
                    # wall clock: the link's return (first write after the drop) to the first WIND_COV after it
                    ret = writes[np.searchsorted(writes[:, 0], back), 1]
                    later = [h[0] for h in heard if h[1] * 1e-6 >= back]
                    entry["speed"] = speed
                    entry["resume_wall_s"] = float(min(later) - ret) if later else None
                    gap = (t > drop_start) & (t < back)
                    pre = (t > drop_start - 2) & (t <= drop_start)
                    sig = np.sqrt(w.covariance[:, 0, 0] + w.covariance[:, 1, 1])
                    entry["sigma_h_before_drop"] = float(sig[pre].mean()) if pre.any() else None
                    entry["sigma_h_end_of_drop"] = float(sig[gap].max()) if gap.any() else None
                out[name] = entry
            base = out["estimate_online"]
            out["rmse_growth_loss_10pct"] = out["loss_10pct"]["rmse_horizontal"] / base - 1
            report["faults"] = out
    report["loadavg_after"] = os.getloadavg()
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
