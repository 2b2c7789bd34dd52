"""A recorded flight log sent as an autopilot's MAVLink stream, at recorded or X-times pace, with link faults.

The demo without hardware and the live path's test harness.  Per sample of the log: ``/imu`` → HIGHRES_IMU,
``/pose`` → ATTITUDE_QUATERNION then LOCAL_POSITION_NED (one ``time_boot_ms``), ``/esc`` → ESC_STATUS (four
ESCs a message; ``esc="status"``) and/or ArduPilot's ESC_TELEMETRY_1_TO_4 / 5_TO_8 … (``esc="telemetry"``,
sent with the ESC sample's pace, as they carry no time), plus a HEARTBEAT (MAV_AUTOPILOT_PX4) each wall-clock
second.  The autopilot's boot clock is the log's time since its first sample.  Unit conversions are
:mod:`factorwind.live.units`.

:class:`LinkFaults` simulates a bad link, reproducibly from ``seed``: a fraction of messages lost,
duplicated, or swapped with the next one (reordered), and a window with nothing sent (a link drop).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from factorwind.errors import FactorwindError
from factorwind.live import units
from factorwind.live.receiver import esc_order

MAV_TYPE = {4: 2, 6: 13, 8: 14}  # rotors → MAV_TYPE_QUADROTOR / HEXAROTOR / OCTOROTOR
MAV_AUTOPILOT_PX4, MAV_STATE_ACTIVE, MAV_MODE_FLAG_SAFETY_ARMED = 12, 4, 128
HIGHRES_FIELDS = 0x3F  # x/y/z acc and gyro updated


@dataclass(frozen=True)
class LinkFaults:
    """Simulated link faults: ``loss``, ``duplicate`` and ``reorder`` fractions of messages (each 0..1),
    ``drop`` = (start, duration) s of log time from the replay's start with nothing sent, ``seed``."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    drop: tuple[float, float] | None = None
    seed: int = 0

    def __post_init__(self):
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise FactorwindError(f"--{name}: expected a fraction in [0, 1), got {value!r}")
        if self.drop is not None and not (self.drop[1] > 0 and self.drop[0] >= 0):
            raise FactorwindError(f"--drop: expected START,DURATION in s (START >= 0, DURATION > 0), got {self.drop}")


def _events(flight, start: float, end: float, esc_mode: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, kind, index) of every message to send, in time order; kind 0 IMU, 1 pose, 2 ESC."""
    parts = []
    for kind, series in enumerate((flight.imu, flight.pose, flight.esc)):
        if series is None:
            continue
        keep = np.flatnonzero((series.t >= start) & (series.t < end))
        parts.append((series.t[keep], np.full(len(keep), kind), keep))
    if not parts:
        raise FactorwindError(f"{flight.path}: nothing to replay between {start:g} and {end:g} s")
    t = np.concatenate([p[0] for p in parts])
    kind = np.concatenate([p[1] for p in parts])
    index = np.concatenate([p[2] for p in parts])
    order = np.lexsort((kind, t))
    return t[order], kind[order], index[order]


class Replayer:
    """Builds the MAVLink messages of one flight log for a connection's ``mav`` (see the module docstring)."""

    def __init__(self, flight, mav, esc_mode: str = "status"):
        if esc_mode not in ("status", "telemetry", "both"):
            raise FactorwindError(f"--esc: expected status, telemetry or both, got {esc_mode!r}")
        missing = [s for s in ("imu", "pose", "esc") if getattr(flight, s, None) is None]
        if missing:
            raise FactorwindError(f"{flight.path}: no {', '.join('/' + m for m in missing)} topic to replay")
        self.flight, self.mav, self.esc_mode = flight, mav, esc_mode
        self.vehicle = flight.vehicle
        n = flight.esc.rotor_speed.shape[1]
        self.esc_of_rotor = esc_order(self.vehicle) if self.vehicle is not None else list(range(n))
        self.n_slots = 4 * math.ceil((max(self.esc_of_rotor) + 1) / 4)
        self.mav_type = MAV_TYPE.get(n, 2)
        self.boot0 = min(s.t[0] for s in (flight.imu, flight.pose, flight.esc))

    def heartbeat(self):
        return self.mav.heartbeat_encode(self.mav_type, MAV_AUTOPILOT_PX4, MAV_MODE_FLAG_SAFETY_ARMED, 0,
                                         MAV_STATE_ACTIVE)

    def messages(self, kind: int, i: int) -> list:
        """The MAVLink messages of sample ``i`` of stream ``kind`` (0 IMU, 1 pose, 2 ESC)."""
        f, mav = self.flight, self.mav
        if kind == 0:
            a, g = f.imu.accel[i], f.imu.gyro[i]
            us = int(round((f.imu.t[i] - self.boot0) * 1e6))
            return [mav.highres_imu_encode(us, *map(float, a), *map(float, g), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                           float("nan"), HIGHRES_FIELDS)]
        if kind == 1:
            p = f.pose
            ms = int(round((p.t[i] - self.boot0) * 1e3))
            q = p.orientation[i]
            w = p.angular_velocity[i] if p.angular_velocity is not None else (math.nan,) * 3
            return [mav.attitude_quaternion_encode(ms, *map(float, q), *map(float, w)),
                    mav.local_position_ned_encode(ms, *map(float, p.position[i]), *map(float, p.velocity[i]))]
        e = f.esc
        us = int(round((e.t[i] - self.boot0) * 1e6))
        rpm = [0] * self.n_slots
        amps = [0.0] * self.n_slots
        volts = [math.nan] * self.n_slots
        speed_rpm = units.rpm_from_rotor_speed(e.rotor_speed[i])
        for k, slot in enumerate(self.esc_of_rotor):
            rpm[slot], amps[slot] = speed_rpm[k], float(e.current[i, k])
            if e.voltage is not None:
                volts[slot] = float(e.voltage[i, k])
        out = []
        for first in range(0, self.n_slots, 4):
            block = slice(first, first + 4)
            if self.esc_mode in ("status", "both"):
                out.append(mav.esc_status_encode(first, us, rpm[block], volts[block], amps[block]))
            if self.esc_mode in ("telemetry", "both"):
                name = f"esc_telemetry_{first + 1}_to_{first + 4}_encode"
                cv = units.to_centi_u16([0.0 if math.isnan(v) else v for v in volts[block]])
                ca = units.to_centi_u16(amps[block])
                u16 = [min(max(r, 0), 65535) for r in rpm[block]]
                out.append(getattr(mav, name)([0] * 4, cv, ca, [0] * 4, u16, [0] * 4))
        return out


MAX_DATAGRAM = 1400  # bytes: messages due together share a UDP datagram, as autopilots bundle them


def schedule(flight, mav, *, speed: float = 1.0, faults: LinkFaults | None = None, start: float = 0.0,
             duration: float | None = None, esc_mode: str = "status") -> tuple[np.ndarray, list[bytes], dict]:
    """Every packet to send, packed in advance (so the send loop only paces and writes): (log time s (K,),
    packets, fault counts).  A HEARTBEAT every ``speed`` s of log time (one a wall-clock second)."""
    faults = faults or LinkFaults()
    rep = Replayer(flight, mav, esc_mode)
    t0 = max(start, 0.0) + rep.boot0
    end = t0 + duration if duration is not None else np.inf
    t, kind, index = _events(flight, t0, end, esc_mode)
    rng = np.random.default_rng(faults.seed)
    counts = {"lost": 0, "duplicated": 0, "reordered": 0, "dropped": 0}
    times, packets = [], []
    next_beat = t0
    held = None  # a packet held back to go after the next one (reordering)
    for j in range(len(t)):
        tj = float(t[j])
        in_drop = faults.drop is not None and faults.drop[0] <= tj - t0 < faults.drop[0] + faults.drop[1]
        if tj >= next_beat and not in_drop:
            times.append(tj)
            packets.append(_pack(mav, rep.heartbeat()))
            next_beat = tj + speed
        for msg in rep.messages(int(kind[j]), int(index[j])):
            if in_drop:
                counts["dropped"] += 1
                continue
            buf = _pack(mav, msg)  # packed even when lost: the sequence number shows the loss, as on a real link
            if faults.loss and rng.random() < faults.loss:
                counts["lost"] += 1
                continue
            if held is not None:
                times += [tj, tj]
                packets += [buf, held]
                held = None
                continue
            if faults.reorder and rng.random() < faults.reorder:
                held = buf
                counts["reordered"] += 1
                continue
            times.append(tj)
            packets.append(buf)
            if faults.duplicate and rng.random() < faults.duplicate:
                times.append(tj)
                packets.append(buf)
                counts["duplicated"] += 1
    if held is not None:
        times.append(times[-1] if times else t0)
        packets.append(held)
    return np.array(times) - t0, packets, counts


def _pack(mav, msg) -> bytes:
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256  # what MAVLink.send does after packing
    return buf


def replay(flight, conn, *, speed: float = 1.0, faults: LinkFaults | None = None, start: float = 0.0,
           duration: float | None = None, esc_mode: str = "status", stop=None, on_send=None) -> dict:
    """Send ``flight`` (from ``start`` s for ``duration`` s) on ``conn`` at ``speed`` × recorded pace.

    Packets due by the time the loop wakes go out together, up to :data:`MAX_DATAGRAM` bytes a write.
    ``stop``: a callable polled between writes (return True to end early); ``on_send(t, wall)``: called
    with the log time (s from the start) and ``time.monotonic()`` of every write.  Returns counts: ``sent``
    packets, ``lost``, ``duplicated``, ``reordered``, ``dropped`` (in the drop window), ``seconds`` (wall).
    """
    if not speed > 0:
        raise FactorwindError(f"--speed: expected a positive factor, got {speed!r}")
    t, packets, counts = schedule(flight, conn.mav, speed=speed, faults=faults, start=start, duration=duration,
                                  esc_mode=esc_mode)
    counts["sent"] = 0
    server = getattr(conn, "listen", None) is not None  # tcpin: a client must connect first
    while server and conn.port is None and not (stop is not None and stop()):
        conn.recv()  # accepts a waiting client
        time.sleep(0.05)
    due = t / speed
    wall0 = time.monotonic()
    j, n = 0, len(packets)
    while j < n:
        if stop is not None and stop():
            break
        now = time.monotonic() - wall0
        if due[j] > now:
            time.sleep(due[j] - now)
            now = time.monotonic() - wall0
        k, size = j, 0
        while k < n and due[k] <= now and size + len(packets[k]) <= MAX_DATAGRAM:
            size += len(packets[k])
            k += 1
        k = max(k, j + 1)
        if server:
            conn.recv()  # what the listener sends back is not replayed; reading it keeps the connection served
        conn.write(b"".join(packets[j:k]))
        counts["sent"] += k - j
        if on_send is not None:
            on_send(float(t[k - 1]), wall0 + now)
        j = k
    counts["seconds"] = time.monotonic() - wall0
    return counts
