"""Every conversion between MAVLink's fields and factorwind's frames and units, in one place.

factorwind works in SI units, world NED and body FRD (``physics.md``); MAVLink mostly does too, and where it
does not the conversion is here, in both directions (``live`` reads, ``replay`` writes):

======================== ============================== ==============================================
message                  MAVLink                        factorwind
======================== ============================== ==============================================
HIGHRES_IMU              x/y/zacc m/s², specific force, ``/imu`` accel (same), gyro rad/s (same)
                         body FRD; x/y/zgyro rad/s
SCALED_IMU               x/y/zacc mG, x/y/zgyro mrad/s  × g₀/1000 → m/s², ÷ 1000 → rad/s
ATTITUDE_QUATERNION      q1..q4 = w, x, y, z, body FRD  ``/pose`` orientation [w, x, y, z] (same, then
                         → NED; roll/pitch/yawspeed     normalised: float32 on the wire); angular
                         rad/s body                     velocity rad/s body FRD
LOCAL_POSITION_NED       x, y, z m; vx, vy, vz m/s NED  ``/pose`` position, velocity (same)
ODOMETRY                 frame_id LOCAL_NED; q w,x,y,z; position NED; velocity rotated from the child
                         velocity in child_frame_id     frame (BODY_FRD) to NED with q
ESC_STATUS (PX4)         rpm int32, signed (−: reverse) ``/esc`` rotor_speed rad/s = |rpm| · 2π/60
                         current A, voltage V           current A, voltage V (same)
ESC_TELEMETRY_1_TO_4 …   rpm uint16; current cA;        rad/s; A = cA / 100; V = cV / 100
(ArduPilot)              voltage cV
WIND_COV (sent)          wind_x/y/z m/s NED (air's      ``/wind/estimate`` wind (same); var_horiz =
                         velocity); var_horiz, var_vert Σ_NN + Σ_EE, var_vert = Σ_DD (m²/s²);
                         m²/s²; horiz/vert_accuracy m/s horiz/vert_accuracy = their square roots
======================== ============================== ==============================================

Times: ``time_usec`` (µs) and ``time_boot_ms`` (ms) since the autopilot booted are one clock, in seconds
(:func:`boot_seconds`); a ``time_usec`` at or above :data:`UNIX_EPOCH_THRESHOLD_US` is UNIX time (MAVLink
lets the receiver tell them apart by magnitude) and is moved onto the boot clock with ``SYSTEM_TIME``'s
pair (:class:`~factorwind.live.receiver.Clock`).  Over the wire rpm is an integer: the rotor speed is rounded
to 1 rpm = 0.105 rad/s (uniform error, σ 0.03 rad/s, against the ESCs' ~2 rad/s noise).
"""

from __future__ import annotations

import math

import numpy as np

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
STANDARD_GRAVITY = 9.80665
MILLI_G_TO_M_S2 = STANDARD_GRAVITY / 1000.0
CENTI = 0.01
UNIX_EPOCH_THRESHOLD_US = 10**15  # 2001-09-09 in UNIX µs; 31 years of uptime as boot time
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_FRD = 12
MAV_FRAME_LOCAL_FRD = 20


def boot_seconds(time_usec: int | None = None, time_boot_ms: int | None = None) -> float:
    """Autopilot boot time in s from a ``time_usec`` (µs) or a ``time_boot_ms`` (ms) field."""
    return time_usec * 1e-6 if time_usec is not None else time_boot_ms * 1e-3


def is_unix_time(time_usec: int) -> bool:
    """Whether a ``time_usec`` is UNIX time (µs since 1970) rather than time since boot."""
    return time_usec >= UNIX_EPOCH_THRESHOLD_US


def rotor_speed_from_rpm(rpm) -> np.ndarray:
    """Rotor speed magnitude, rad/s, from signed rpm (the spin sense is the vehicle file's)."""
    return np.abs(np.asarray(rpm, dtype=np.float64)) * RPM_TO_RAD_S


def rpm_from_rotor_speed(speed) -> list[int]:
    """int32 rpm (rounded) for ESC_STATUS from rotor speed in rad/s."""
    return [int(round(float(w) / RPM_TO_RAD_S)) for w in speed]


def from_centi(values) -> np.ndarray:
    """cA → A, cV → V (ArduPilot's ESC_TELEMETRY_* fields)."""
    return np.asarray(values, dtype=np.float64) * CENTI


def to_centi_u16(values) -> list[int]:
    """A → cA, V → cV as uint16 (clipped to 0..65535) for ESC_TELEMETRY_*."""
    return [int(min(max(round(float(v) / CENTI), 0), 65535)) for v in values]


def scaled_imu(xacc, yacc, zacc, xgyro, ygyro, zgyro) -> tuple[np.ndarray, np.ndarray]:
    """SCALED_IMU's mG and mrad/s → specific force m/s² and angular rate rad/s, body FRD."""
    accel = np.array([xacc, yacc, zacc], dtype=np.float64) * MILLI_G_TO_M_S2
    gyro = np.array([xgyro, ygyro, zgyro], dtype=np.float64) * 1e-3
    return accel, gyro


def unit_quaternion(q) -> np.ndarray:
    """MAVLink's (w, x, y, z), body FRD → NED, as float64 renormalised (float32 on the wire)."""
    q = np.asarray(q, dtype=np.float64)
    n = float(np.linalg.norm(q))
    return q / n if n > 0 else q


def rotate_body_to_ned(q: np.ndarray, v) -> np.ndarray:
    """Rotate body-FRD vector ``v`` to NED with unit quaternion ``q`` = [w, x, y, z] (body → NED)."""
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return R @ np.asarray(v, dtype=np.float64)


def odometry_velocity_ned(q: np.ndarray, velocity, child_frame_id: int) -> np.ndarray | None:
    """ODOMETRY's velocity in NED: rotated from body FRD, as is for a local NED child frame, None otherwise."""
    if child_frame_id == MAV_FRAME_BODY_FRD:
        return rotate_body_to_ned(q, velocity)
    if child_frame_id == MAV_FRAME_LOCAL_NED:
        return np.asarray(velocity, dtype=np.float64)
    return None


def wind_cov_fields(wind, covariance) -> dict[str, float]:
    """WIND_COV's wind and accuracy fields from the wind (3,) NED m/s and its 3×3 covariance (m/s)².

    ``var_horiz`` is the expected squared error of the horizontal wind vector (Σ_NN + Σ_EE, as PX4 fills it
    from its EKF's north and east variances), ``var_vert`` Σ_DD; the accuracies are their square roots (1σ).
    """
    cov = np.asarray(covariance, dtype=np.float64)
    var_h = float(cov[0, 0] + cov[1, 1])
    var_v = float(cov[2, 2])
    return {"wind_x": float(wind[0]), "wind_y": float(wind[1]), "wind_z": float(wind[2]),
            "var_horiz": var_h, "var_vert": var_v,
            "horiz_accuracy": math.sqrt(max(var_h, 0.0)), "vert_accuracy": math.sqrt(max(var_v, 0.0))}
