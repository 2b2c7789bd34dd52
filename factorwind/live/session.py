"""The live loop: MAVLink in, the online estimator, WIND_COV / Foxglove / recording out, a status line.

One thread: read every datagram that has arrived (select, 50 ms at most), decode, assemble
(:class:`~factorwind.live.receiver.Assembler`), push the new samples into
:class:`~factorwind.estimation.OnlineEstimator` (the same online step as ``estimate --method online``), and
for every estimate it completes send WIND_COV, publish to Foxglove and record.  ``latency`` is measured from
the arrival of the newest datagram that went into an update to the WIND_COV of each estimate it produced.
"""

from __future__ import annotations

import resource
import select
import socket
import sys
import time
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from factorwind.errors import FactorwindError
from factorwind.live.dialect import connect, mavlink
from factorwind.live.fastdecode import FrameDecoder
from factorwind.live.receiver import Assembler, esc_order

# what to enable on the autopilot when a stream never comes, per estimator stream
ENABLE_HINT = {
    "imu": "HIGHRES_IMU (or SCALED_IMU): PX4 `mavlink stream -d DEV -s HIGHRES_IMU -r 250` (the Onboard "
           "MAV_x_MODE sends it); ArduPilot: request message 105 with MAV_CMD_SET_MESSAGE_INTERVAL",
    "pose": "ATTITUDE_QUATERNION and LOCAL_POSITION_NED (or ODOMETRY): PX4 `mavlink stream -d DEV -s "
            "ATTITUDE_QUATERNION -r 100` and `-s LOCAL_POSITION_NED -r 100`; ArduPilot SRn_POSITION, and "
            "message 31 by MAV_CMD_SET_MESSAGE_INTERVAL",
    "esc": "ESC_STATUS (PX4: `mavlink stream -d DEV -s ESC_STATUS -r 100`, ESC telemetry enabled, e.g. "
           "DSHOT_TEL_CFG) or ESC_TELEMETRY_1_TO_4 … (ArduPilot: SRn_EXTRA3, ESC telemetry on SERVO_BLH_* / "
           "SERVO_DSHOT_*)",
}
RECEIVE_BUFFER = 8 << 20  # bytes
GAP = 0.5  # s between two samples of a stream: a link drop
MISSING_AFTER = 3.0  # s of heartbeats without a stream before saying which one is missing
DRAIN_EVERY = 0.2  # s at most between handing samples to the estimator and the recording
READ_BUDGET = 0.005  # s of reading datagrams before the samples they completed go to the estimator


@dataclass
class LiveOptions:
    url: str
    vehicle: object
    config: object
    calibration: object = None
    system: int | None = None
    send_wind: bool = False
    foxglove_port: int | None = None
    foxglove_host: str = "127.0.0.1"
    record: str | None = None
    history: float = 1.5
    status_interval: float = 1.0
    idle_exit: float | None = None  # stop after this many s without a packet (once packets came)
    max_seconds: float | None = None
    metadata: dict = field(default_factory=dict)


class LiveSession:
    """Run with :meth:`run`; :meth:`stop` (e.g. from a signal handler) ends it cleanly."""

    def __init__(self, opts: LiveOptions, out=sys.stderr, on_ready=None):
        from factorwind.estimation import OnlineEstimator
        from factorwind.estimation.stream_warmup import warm_up

        self.opts, self.out, self.on_ready = opts, out, on_ready
        warm_up(opts.vehicle, opts.config, opts.calibration)  # the first estimates' one-off costs, paid now
        self.estimator = OnlineEstimator(opts.vehicle, opts.config, opts.calibration, history=opts.history)
        self.assembler = Assembler(opts.vehicle.n_rotors, esc_order(opts.vehicle), opts.system)
        self.latency: list[float] = []
        self.update_seconds: list[float] = []
        self.estimates: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.errors: Counter = Counter()
        self._stopping = False
        self._seq: dict[tuple[int, int], int] = {}
        self.link = Counter()  # seq_lost, seq_other (duplicates / reordered), datagrams
        self._esc_recent: deque = deque(maxlen=256)
        self.port = None  # the Foxglove server's port
        self._first = self._last = None  # (monotonic, CPU s) at the first and the last packet
        self._udp_port, self._udp_drops0 = None, 0
        self._stream_last: dict[str, float] = {}
        self._after_gap: dict[str, int] = {}  # stream → samples since it came back from a gap

    def stop(self, *_args) -> None:
        self._stopping = True

    # -- the loop --------------------------------------------------------------------------------------

    def run(self) -> dict:
        from pymavlink import mavutil

        from factorwind.live.recorder import Recorder
        from factorwind.live.sender import WindCovSender

        o = self.opts
        conn = connect(o.url)
        udp = isinstance(conn, mavutil.mavudp)
        self._decoder = FrameDecoder(mavlink())
        if udp:
            # room for a few seconds of the stream while an update runs (capped by net.core.rmem_max)
            conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
            self._udp_port = conn.port.getsockname()[1]
            self._udp_drops0 = udp_socket_drops(self._udp_port) or 0
        sender = WindCovSender(conn) if o.send_wind else None
        view = recorder = None
        try:
            if o.foxglove_port is not None:
                from factorwind.live.view import FoxgloveView

                view = FoxgloveView(o.vehicle, o.foxglove_port, o.foxglove_host)
                self.port = view.port
            if o.record:
                recorder = Recorder(o.record, o.vehicle, o.config.noise, {"mavlink_url": o.url, **o.metadata},
                                    background=True)
            if self.out is not None:
                where = f"; Foxglove ws://{o.foxglove_host}:{self.port}" if view is not None else ""
                print(f"live: listening on {o.url}{where}", file=self.out, flush=True)
            if self.on_ready is not None:
                self.on_ready(self)
            return self._loop(conn, udp, sender, view, recorder)
        finally:
            if recorder is not None:
                recorder.close()  # what was recorded is complete, however the loop ended
            if view is not None:
                view.close()
            conn.close()

    def _read(self, conn, udp: bool) -> tuple[list, float | None]:
        """The messages waiting on the link, with the arrival time of the last datagram: at most
        ``READ_BUDGET`` s of reading, so that a backlog is worked off in steps that each end in an update."""
        msgs, last = [], None
        until = time.monotonic() + READ_BUDGET
        for _ in range(2000):
            if udp:
                data = conn.recv()
                if not data:
                    break
                last = time.monotonic()
                self.link["datagrams"] += 1
                address = conn.last_address
                for m in self._decoder.parse(data, conn.mav):
                    msgs.append((m, address))
                if last > until:
                    break
            else:
                m = conn.recv_msg()
                if m is None:
                    break
                last = time.monotonic()
                msgs.append((m, None))
        return msgs, last

    def _sequence(self, msg) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        prev = self._seq.get(key)
        if prev is not None:
            gap = (seq - prev - 1) % 256
            if gap < 128:
                self.link["seq_lost"] += gap
            else:
                self.link["seq_repeated"] += 1  # a duplicate or a reordered packet
                return
        self._seq[key] = seq

    def _loop(self, conn, udp, sender, view, recorder) -> dict:
        o, asm, est = self.opts, self.assembler, self.estimator
        wall0 = time.monotonic()
        cpu0 = _cpu()
        interval = o.status_interval if o.status_interval > 0 else 1.0  # the Foxglove rates come at least so often
        next_status = wall0 + interval
        last_packet = None
        status_counts: Counter = Counter()
        heartbeat_since = None
        last_drain = wall0
        warned: dict[str, float] = {}
        while not self._stopping:
            now = time.monotonic()
            if o.max_seconds is not None and now - wall0 >= o.max_seconds:
                break
            fd = conn.port.fileno() if udp else getattr(conn, "fd", None)  # a TCP server's changes on accept
            if fd is not None:
                try:
                    select.select([fd], [], [], 0.05)
                except (OSError, ValueError):
                    time.sleep(0.05)
            msgs, arrived = self._read(conn, udp)
            if arrived is not None:
                if last_packet is None:
                    self._first = (arrived, _cpu())
                last_packet = arrived
                self._last = (arrived, _cpu())
            elif o.idle_exit is not None and last_packet is not None and now - last_packet >= o.idle_exit:
                break
            for m, address in msgs:
                asm.feed(m, address)
                if asm.system is not None and m.get_srcSystem() == asm.system:
                    self._sequence(m)
                    if heartbeat_since is None:  # the first message of the target system
                        heartbeat_since = time.monotonic()
                        conn.mav.srcSystem = asm.system  # a companion computer speaks as its vehicle's system
            # the samples wait in the assembler until they complete an interval (or DRAIN_EVERY s):
            # pushed a few at a time they would cost their checks and joins a hundred times a second
            need = est.waiting_for()
            due = not need or all((getattr(asm, s).last or -np.inf) > v for s, v in need.items())
            batch = asm.drain() if due or time.monotonic() - last_drain >= DRAIN_EVERY else {}
            if batch:
                last_drain = time.monotonic()
                self._push(batch)
                if not self._ready_after_gap(batch):
                    if recorder is not None:
                        recorder.samples(batch)
                    continue
                tic = time.monotonic()
                try:
                    out = est.update()
                except FactorwindError as exc:
                    self.errors[str(exc)] += 1
                    if self.errors[str(exc)] == 1:
                        self._say(f"factorwind live: estimator: {exc}")
                    out = []
                self.update_seconds.append(time.monotonic() - tic)
                for e in out:
                    if sender is not None:
                        sender.send(e.t, e.wind, e.covariance, asm.address)
                    if arrived is not None or last_packet is not None:
                        self.latency.append(time.monotonic() - (arrived if arrived is not None else last_packet))
                    if recorder is not None:
                        recorder.estimate(e.t, e.wind, e.covariance)
                    if view is not None:
                        view.estimate(e.t, e.wind, e.covariance, self._esc_of(e.t))
                    self.estimates.append((e.t, e.wind, e.covariance))
                if recorder is not None:  # after the WIND_COV: writing is off the latency's path
                    recorder.samples(batch)
            now = time.monotonic()
            if heartbeat_since is not None and now - heartbeat_since > MISSING_AFTER:
                for stream in ("imu", "pose", "esc"):
                    if getattr(asm, stream).last is None and now - warned.get(stream, -1e9) > 10.0:
                        warned[stream] = now
                        self._say(f"factorwind live: no {stream} samples from system {asm.system} after "
                                  f"{now - heartbeat_since:.0f} s: enable {ENABLE_HINT[stream]}")
            if now >= next_status:
                line, rates = self._status(status_counts, now - next_status + interval)
                status_counts = Counter(asm.counts)
                next_status = now + interval
                if o.status_interval > 0:
                    self._say(line)
                if view is not None:
                    view.status(rates, self._drops(), asm.clock.now)
        wall = time.monotonic() - wall0
        return self.stats(wall, _cpu() - cpu0, sender.sent if sender is not None else 0,
                          recorder.counts if recorder is not None else None)

    def _ready_after_gap(self, batch) -> bool:
        """False while a stream back from a gap has fewer than two new samples: the estimator would build the
        intervals of the gap from one sample and refuse (and lose the estimates of that update)."""
        for stream, b in batch.items():
            t = b["t"]
            last = self._stream_last.get(stream)
            if last is not None and t[0] - last > GAP:
                self._after_gap[stream] = 0
            if stream in self._after_gap:
                self._after_gap[stream] += len(t)
                if self._after_gap[stream] >= 2:
                    del self._after_gap[stream]
            self._stream_last[stream] = float(t[-1])
        return not self._after_gap

    def _say(self, line: str) -> None:
        if self.out is not None:
            print(line, file=self.out, flush=True)

    def _push(self, batch) -> None:
        est = self.estimator
        # the estimator's streams must start together: its t0 is the first pose / ESC sample it holds
        if "imu" in batch:
            b = batch["imu"]
            est.add_imu(b["t"], b["accel"], b["gyro"])
        if "esc" in batch:
            b = batch["esc"]
            est.add_esc(b["t"], b["rotor_speed"], b["current"])
            self._esc_recent.append(b)
        if "pose" in batch:
            b = batch["pose"]
            est.add_pose(b["t"], b["position"], b["velocity"], b["orientation"], b.get("angular_velocity"))

    def _esc_of(self, t: float) -> dict | None:
        half = 0.5 * self.estimator.dt
        parts = [b for b in self._esc_recent if b["t"][-1] >= t - half and b["t"][0] < t + half]
        if not parts:
            return None
        tt = np.concatenate([b["t"] for b in parts])
        keep = (tt >= t - half) & (tt < t + half)
        return {"t": tt[keep], "rotor_speed": np.concatenate([b["rotor_speed"] for b in parts])[keep],
                "current": np.concatenate([b["current"] for b in parts])[keep]}

    # -- reporting -------------------------------------------------------------------------------------

    def _drops(self) -> dict:
        c = self.assembler.counts
        drops = {k: v for k, v in c.items() if ":" in k and not k.endswith(":samples")}
        drops.update({k: c[k] for k in ("other_system", "before_heartbeat", "bad_data",
                                        "unix_time_before_system_time") if c.get(k)})
        drops.update({k: v for k, v in self.link.items() if k.startswith("seq_")})
        if self._udp_port is not None:
            overflow = udp_socket_drops(self._udp_port)
            if overflow:
                drops["socket_overflow"] = overflow - self._udp_drops0
        return drops

    def _status(self, before: Counter, span: float) -> tuple[str, dict]:
        asm = self.assembler
        rates = {k: (v - before.get(k, 0)) / max(span, 1e-6) for k, v in asm.counts.items()
                 if k.isupper() and ":" not in k}
        t = asm.clock.now
        parts = [f"t {t:.1f} s" if t is not None else "waiting for a heartbeat" if asm.system is None else "t -"]
        if asm.system is not None:
            parts[0] += f" sys {asm.system}"
        parts.append(" ".join(f"{k} {v:.0f}/s" if v >= 10 else f"{k} {v:.1f}/s" for k, v in sorted(rates.items())
                              if v > 0) or "no messages")
        drops = self._drops()
        parts.append("drops " + (", ".join(f"{k} {v}" for k, v in sorted(drops.items())) or "0"))
        if self.latency:
            recent = np.array(self.latency[-50:]) * 1e3
            parts.append(f"latency {np.median(recent):.1f} ms (+{self.estimator.latency * 1e3:.0f} ms filter)")
        if self.estimates:
            t_e, w, cov = self.estimates[-1]
            s = np.sqrt(np.diag(cov))
            parts.append(f"wind N {w[0]:+.2f} E {w[1]:+.2f} D {w[2]:+.2f} m/s "
                         f"σ {s[0]:.2f}/{s[1]:.2f}/{s[2]:.2f}")
        return " | ".join(parts), rates

    def stats(self, wall: float, cpu: float, sent: int, recorded) -> dict:
        lat = np.array(self.latency) * 1e3
        streaming = None
        if self._first is not None and self._last[0] > self._first[0]:
            span = self._last[0] - self._first[0]
            streaming = {"seconds": span, "cpu_fraction": (self._last[1] - self._first[1]) / span}
        return {
            "wall_seconds": wall, "cpu_seconds": cpu, "cpu_fraction": cpu / max(wall, 1e-9), "streaming": streaming,
            "estimates": len(self.estimates), "wind_cov_sent": sent,
            "latency_ms": {"p50": float(np.percentile(lat, 50)) if lat.size else None,
                           "p99": float(np.percentile(lat, 99)) if lat.size else None,
                           "max": float(lat.max()) if lat.size else None, "n": int(lat.size)},
            "update_ms_p50": float(np.median(self.update_seconds) * 1e3) if self.update_seconds else None,
            "messages": {k: v for k, v in self.assembler.counts.items() if k.isupper()},
            "drops": self._drops(), "system": self.assembler.system, "recorded": recorded,
            "estimator_errors": dict(self.errors),
        }


def udp_socket_drops(port: int) -> int | None:
    """Datagrams the kernel dropped on the UDP socket bound to ``port`` (its receive buffer was full), from
    Linux's /proc/net/udp; None where that is not available."""
    total, found = 0, False
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(table) as fh:
                rows = fh.read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            cols = row.split()
            if len(cols) > 12 and int(cols[1].rsplit(":", 1)[1], 16) == port:
                total += int(cols[-1])
                found = True
    return total if found else None


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime
