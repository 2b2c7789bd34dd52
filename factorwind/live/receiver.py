"""MAVLink messages in, time-ordered IMU, ESC and pose samples out (SI, NED / FRD), with counters.

:class:`Assembler` takes decoded messages one at a time (``feed``) and hands out what became complete since
the last call (``drain``) as arrays ready for :class:`~factorwind.estimation.OnlineEstimator`:

* the **target system** is ``system`` or, if None, the first one whose HEARTBEAT comes from an autopilot
  component; messages of other systems are counted (``other_system``) and ignored, as is everything before
  the target is known;
* **IMU**: HIGHRES_IMU (or SCALED_IMU when no HIGHRES_IMU has come);
* **pose**: LOCAL_POSITION_NED with the attitude of ATTITUDE_QUATERNION interpolated to its time (slerp
  between the two bracketing attitudes, at most :data:`MAX_ATTITUDE_GAP` s apart), or ODOMETRY when no
  LOCAL_POSITION_NED has come;
* **ESC**: ESC_STATUS (PX4; four ESCs a message, ``index`` the first) grouped by ``time_usec`` until every
  rotor's ESC has reported, or ArduPilot's ESC_TELEMETRY_1_TO_4 / 5_TO_8 / … (no timestamp: stamped with the
  newest autopilot time seen on the link, so their timing is as good as the other streams' message period)
  when no ESC_STATUS has come; ``esc_of_rotor[k]`` is the ESC index of the vehicle's rotor k.

A sample not after the last one handed out of its stream is dropped and counted: ``duplicate`` (same time)
or ``late`` (older: reordered on the link).  An incomplete ESC set (a part lost) is dropped when a newer one
completes (``incomplete``).  Conversions are :mod:`factorwind.live.units`.
"""

from __future__ import annotations

import math
from collections import Counter, deque

import numpy as np

from factorwind.errors import VehicleError
from factorwind.live import units

MAX_ATTITUDE_GAP = 0.1  # s: wider attitude gaps are not interpolated over (the pose sample is dropped)
AUTOPILOT_COMPONENT = 1  # MAV_COMP_ID_AUTOPILOT1
MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER = 6, 18
ESC_TELEMETRY_FIRST = {"ESC_TELEMETRY_1_TO_4": 0, "ESC_TELEMETRY_5_TO_8": 4, "ESC_TELEMETRY_9_TO_12": 8,
                       "ESC_TELEMETRY_13_TO_16": 12, "ESC_TELEMETRY_17_TO_20": 16, "ESC_TELEMETRY_21_TO_24": 20,
                       "ESC_TELEMETRY_25_TO_28": 24, "ESC_TELEMETRY_29_TO_32": 28}
USED = ("HEARTBEAT", "SYSTEM_TIME", "HIGHRES_IMU", "SCALED_IMU", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
        "ODOMETRY", "ESC_STATUS", "ESC_INFO", *ESC_TELEMETRY_FIRST)


_UNSET = object()


def esc_order(vehicle) -> list[int]:
    """ESC index of each rotor, from the optional ``esc = N`` (0-based) of the vehicle file's ``[[rotor]]``
    tables (range-checked when the file is read); rotors without it take their position in the file.
    :class:`VehicleError` when two rotors share an ESC."""
    order = [k if r.esc is None else r.esc for k, r in enumerate(vehicle.rotors)]
    if len(set(order)) != len(order):
        raise VehicleError(f"{vehicle.source}: rotor esc indices {order}: expected one ESC per rotor")
    return order


class Clock:
    """The autopilot's boot clock in s; UNIX-time stamps are moved onto it with SYSTEM_TIME's pair."""

    def __init__(self):
        self.unix_minus_boot_us: int | None = None
        self.now: float | None = None  # newest autopilot time seen

    def system_time(self, msg) -> None:
        if msg.time_unix_usec and msg.time_boot_ms:
            self.unix_minus_boot_us = int(msg.time_unix_usec) - int(msg.time_boot_ms) * 1000

    def usec(self, time_usec: int) -> float | None:
        """s on the boot clock, or None for a UNIX stamp before any SYSTEM_TIME."""
        if units.is_unix_time(time_usec):
            if self.unix_minus_boot_us is None:
                return None
            time_usec -= self.unix_minus_boot_us
        return self._seen(time_usec * 1e-6)

    def ms(self, time_boot_ms: int) -> float:
        return self._seen(time_boot_ms * 1e-3)

    def _seen(self, t: float) -> float:
        if self.now is None or t > self.now:
            self.now = t
        return t


class _Stream:
    """Samples of one estimator stream, handed out in strictly increasing time."""

    def __init__(self, name: str, counts: Counter):
        self.name, self.counts = name, counts
        self._samples = f"{name}:samples"
        self.last: float | None = None
        self.rows: list[tuple] = []

    def put(self, t: float, *fields) -> bool:
        if self.last is not None and t <= self.last:
            self.counts[f"{self.name}:{'duplicate' if t == self.last else 'late'}"] += 1
            return False
        self.last = t
        self.rows.append((t, *fields))
        self.counts[self._samples] += 1
        return True

    def take(self) -> list[tuple]:
        rows, self.rows = self.rows, []
        return rows


class Assembler:
    """Decoded MAVLink messages → IMU, ESC and pose samples of one system (see the module docstring)."""

    def __init__(self, n_rotors: int, esc_of_rotor: list[int] | None = None, system: int | None = None):
        self.n = n_rotors
        self.esc_of_rotor = list(range(n_rotors)) if esc_of_rotor is None else list(esc_of_rotor)
        self.system = system
        self.clock = Clock()
        self.counts: Counter = Counter()  # per message type received from the target, and the drops
        self.address = None  # where the target's last packet came from (UDP), for replies
        self.imu, self.esc, self.pose = (_Stream(s, self.counts) for s in ("imu", "esc", "pose"))
        self._attitude: deque = deque(maxlen=64)  # (t, q, rates)
        self._positions: deque = deque(maxlen=64)  # (t, position, velocity) waiting for their attitude
        self._esc_parts: dict[float, dict[int, tuple]] = {}  # time → first ESC index → (rpm, current, voltage)
        self._telemetry: dict[int, tuple] = {}
        self._angular_velocity: bool | None = None
        self.source: dict[str, str] = {}  # stream → the message type feeding it
        self._handlers: dict = {}

    # -- input -----------------------------------------------------------------------------------------

    def feed(self, msg, address=None) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counts["bad_data"] += 1
            return
        sysid = msg.get_srcSystem()
        if self.system is None:
            if kind == "HEARTBEAT" and msg.get_srcComponent() == AUTOPILOT_COMPONENT and \
                    msg.type not in (MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER):
                self.system = sysid
            else:
                self.counts["before_heartbeat"] += 1
                return
        if sysid != self.system:
            self.counts["other_system"] += 1
            return
        self.address = address if address is not None else self.address
        self.counts[kind] += 1
        handler = self._handlers.get(kind, _UNSET)
        if handler is _UNSET:  # looked up once per message type
            handler = self._handlers[kind] = getattr(self, "_" + kind.lower(), None)
        if handler is not None:
            handler(msg)
        elif kind.startswith("ESC_TELEMETRY_"):
            self._esc_telemetry(msg, kind)

    def _system_time(self, msg) -> None:
        self.clock.system_time(msg)

    def _uses(self, stream: str, kind: str, preferred: str) -> bool:
        """Whether ``kind`` feeds ``stream``: the preferred type once it has come, else the first one seen."""
        current = self.source.get(stream)
        if current == kind:
            return True
        if current is None or kind == preferred:
            self.source[stream] = kind
            return True
        return False

    def _usec(self, msg) -> float | None:
        t = self.clock.usec(int(msg.time_usec))
        if t is None:
            self.counts["unix_time_before_system_time"] += 1
        return t

    def _highres_imu(self, msg) -> None:
        if self._uses("imu", "HIGHRES_IMU", "HIGHRES_IMU") and (t := self._usec(msg)) is not None:
            self.imu.put(t, (msg.xacc, msg.yacc, msg.zacc), (msg.xgyro, msg.ygyro, msg.zgyro))

    def _scaled_imu(self, msg) -> None:
        if self._uses("imu", "SCALED_IMU", "HIGHRES_IMU"):
            accel, gyro = units.scaled_imu(msg.xacc, msg.yacc, msg.zacc, msg.xgyro, msg.ygyro, msg.zgyro)
            self.imu.put(self.clock.ms(msg.time_boot_ms), accel, gyro)

    def _attitude_quaternion(self, msg) -> None:
        t = self.clock.ms(msg.time_boot_ms)
        if self._attitude and t <= self._attitude[-1][0]:
            self.counts["attitude:" + ("duplicate" if t == self._attitude[-1][0] else "late")] += 1
            return
        rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=np.float64)
        self._attitude.append((t, units.unit_quaternion([msg.q1, msg.q2, msg.q3, msg.q4]), rates))
        self._match_positions()

    def _local_position_ned(self, msg) -> None:
        if self._uses("pose", "LOCAL_POSITION_NED", "LOCAL_POSITION_NED"):
            t = self.clock.ms(msg.time_boot_ms)
            self._positions.append((t, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)))
            self._match_positions()

    def _odometry(self, msg) -> None:
        if not self._uses("pose", "ODOMETRY", "LOCAL_POSITION_NED") or (t := self._usec(msg)) is None:
            return
        if msg.frame_id not in (units.MAV_FRAME_LOCAL_NED,):
            self.counts["odometry:frame_not_local_ned"] += 1
            return
        q = units.unit_quaternion(msg.q)
        v = units.odometry_velocity_ned(q, (msg.vx, msg.vy, msg.vz), msg.child_frame_id)
        if v is None:
            self.counts["odometry:child_frame_unsupported"] += 1
            return
        rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=np.float64)
        self._put_pose(t, np.array([msg.x, msg.y, msg.z], dtype=np.float64), v, q, rates)

    def _match_positions(self) -> None:
        """Hand out every waiting position whose attitude is now known (interpolated)."""
        att = self._attitude
        while self._positions and att:
            t, p, v = self._positions[0]
            if t > att[-1][0]:
                return  # its attitude has not come yet
            self._positions.popleft()
            later = len(att) - 1  # the first attitude not before t; they come in order, so search from the end
            while later > 0 and att[later - 1][0] >= t:
                later -= 1
            if att[later][0] == t:
                q, rates = att[later][1], att[later][2]
            elif later == 0 or att[later][0] - att[later - 1][0] > MAX_ATTITUDE_GAP:
                self.counts["pose:no_attitude"] += 1
                continue
            else:
                (t0, q0, r0), (t1, q1, r1) = att[later - 1], att[later]
                s = (t - t0) / (t1 - t0)
                q, rates = _slerp(q0, q1, s), r0 + s * (r1 - r0)
            self._put_pose(t, p, v, q, rates)

    def _put_pose(self, t, p, v, q, rates) -> None:
        if self._angular_velocity is None:  # all pose samples carry it or none do (the estimator's contract)
            self._angular_velocity = _finite(rates)
        if self._angular_velocity and not _finite(rates):
            self.counts["pose:no_angular_velocity"] += 1
            return
        if not (_finite(p) and _finite(v) and _finite(q)):
            self.counts["pose:not_finite"] += 1
            return
        self.pose.put(t, p, v, q, rates if self._angular_velocity else None)

    def _esc_status(self, msg) -> None:
        if not self._uses("esc", "ESC_STATUS", "ESC_STATUS") or (t := self._usec(msg)) is None:
            return
        if self.esc.last is not None and t <= self.esc.last:  # part of a set already handed out, or older
            self.counts["esc:" + ("duplicate" if t == self.esc.last else "late")] += 1
            return
        parts = self._esc_parts.setdefault(t, {})
        if msg.index in parts:
            self.counts["esc:duplicate"] += 1
            return
        parts[msg.index] = (msg.rpm, msg.current, msg.voltage)
        self._complete_esc(t, units.rotor_speed_from_rpm)

    def _esc_telemetry(self, msg, kind: str) -> None:
        if not self._uses("esc", "ESC_TELEMETRY", "ESC_STATUS"):
            return
        first = ESC_TELEMETRY_FIRST[kind]
        self._telemetry[first] = (msg.rpm, units.from_centi(msg.current), units.from_centi(msg.voltage))
        needed = {4 * (e // 4) for e in self.esc_of_rotor}
        if needed <= set(self._telemetry) and self.clock.now is not None:
            self._esc_parts = {self.clock.now: self._telemetry}
            self._telemetry = {}
            self._complete_esc(self.clock.now, units.rotor_speed_from_rpm)

    def _complete_esc(self, t: float, speed_of) -> None:
        parts = self._esc_parts[t]
        if not all(4 * (e // 4) in parts for e in self.esc_of_rotor):
            return
        del self._esc_parts[t]
        for old in [s for s in self._esc_parts if s < t]:  # older sets that never completed
            del self._esc_parts[old]
            self.counts["esc:incomplete"] += 1
        rpm = [parts[4 * (e // 4)][0][e % 4] for e in self.esc_of_rotor]
        current = np.array([parts[4 * (e // 4)][1][e % 4] for e in self.esc_of_rotor], dtype=np.float64)
        voltage = np.array([parts[4 * (e // 4)][2][e % 4] for e in self.esc_of_rotor], dtype=np.float64)
        speed = speed_of(rpm)
        if not (np.all(np.isfinite(speed)) and np.all(np.isfinite(current))):
            self.counts["esc:not_finite"] += 1
            return
        self.esc.put(t, speed, current, voltage if np.all(np.isfinite(voltage)) else None)

    # -- output ----------------------------------------------------------------------------------------

    def drain(self) -> dict[str, dict[str, np.ndarray]]:
        """The samples completed since the last call, per stream (``imu``, ``esc``, ``pose``), as arrays."""
        out = {}
        rows = self.imu.take()
        if rows:
            out["imu"] = {"t": np.array([r[0] for r in rows]), "accel": np.array([r[1] for r in rows], dtype=float),
                          "gyro": np.array([r[2] for r in rows], dtype=float)}
        rows = self.esc.take()
        if rows:
            out["esc"] = {"t": np.array([r[0] for r in rows]), "rotor_speed": np.array([r[1] for r in rows]),
                          "current": np.array([r[2] for r in rows])}
            if all(r[3] is not None for r in rows):
                out["esc"]["voltage"] = np.array([r[3] for r in rows])
        rows = self.pose.take()
        if rows:
            out["pose"] = {"t": np.array([r[0] for r in rows]), "position": np.array([r[1] for r in rows]),
                           "velocity": np.array([r[2] for r in rows]), "orientation": np.array([r[3] for r in rows])}
            if rows[0][4] is not None:
                out["pose"]["angular_velocity"] = np.array([r[4] for r in rows])
        return out


def _finite(x) -> bool:
    """Whether every element of a short vector is finite (per message: cheaper than numpy's call)."""
    return all(math.isfinite(c) for c in x)


def _slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions [w, x, y, z], s in [0, 1]."""
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + s * (q1 - q0)
    else:
        a = np.arccos(d)
        q = (np.sin((1 - s) * a) * q0 + np.sin(s * a) * q1) / np.sin(a)
    return q / np.linalg.norm(q)
