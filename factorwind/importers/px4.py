"""PX4 ULog (``.ulg``) → flight-log v1.

PX4 already works in factorwind's frames: world NED (the EKF's local frame),
body FRD, SI units.  What the importer converts is time (ULog µs since boot
→ ns), rotor speed (rpm → rad/s), the ESC slot order (→ the vehicle file's
rotor order) and the PX4 topics' layout (→ one ``/pose`` from attitude and
local position).  Topics read (instance 0 of each):

* ``sensor_combined`` → ``/imu`` (``accelerometer_m_s2``, ``gyro_rad``);
* ``vehicle_attitude`` (``q``, body FRD → NED, ``[w, x, y, z]``) and
  ``vehicle_local_position`` (``x, y, z``, ``vx, vy, vz``, NED) → ``/pose``,
  or ``vehicle_odometry`` (PX4 ≥ 1.14 layout) when either is absent;
  ``vehicle_angular_velocity`` (``xyz``) → ``/pose`` ``angular_velocity``;
* ``esc_status`` (``esc[i].esc_rpm``, ``esc_current``, ``esc_voltage``) → ``/esc``;
* ``wind`` / ``estimator_wind`` / ``wind_estimate`` (PX4's own horizontal
  wind estimate) → ``/wind/reference``, vertical wind 0 with variance
  :data:`REFERENCE_VERTICAL_VARIANCE`.

``docs/importers.md`` describes every conversion and what a missing topic
means for the estimators.
"""

from __future__ import annotations

import contextlib
import io
import mmap
import struct
from pathlib import Path

import numpy as np
from pyulog import ULog
from pyulog.core import ULogException
from scipy.spatial.transform import Rotation

from factorwind.errors import FlightLogError
from factorwind.flightlog import Flight
from factorwind.importers.esc import MOTOR1_FUNCTION, motor_order, rotor_speed_from_rpm
from factorwind.importers.report import ImportReport, assemble_flight, vehicle_of, write_import
from factorwind.importers.samples import Stream, check_specific_force, resample
from factorwind.vehicle import Vehicle

REFERENCE_VERTICAL_VARIANCE = 100.0
"""(m/s)²: variance given to the vertical component (0) of PX4's wind, which PX4 does not
estimate (σ = 10 m/s: "unknown" on the scale of multicopter winds)."""

WIND_TOPICS = ("wind", "estimator_wind", "wind_estimate")
"""PX4's wind estimate, newest name first: the selected EKF (≥ 1.13), EKF instance 0, ≤ 1.11."""

ULOG_TOPICS = (
    "sensor_combined",
    "vehicle_attitude",
    "vehicle_local_position",
    "vehicle_odometry",
    "vehicle_angular_velocity",
    "esc_status",
    *WIND_TOPICS,
)

_ODOMETRY_POSE_FRAMES = {1: "NED", 2: "FRD"}
_ODOMETRY_VELOCITY_FRAMES = {1: "NED", 2: "FRD", 3: "BODY_FRD"}
_LOCAL_POSITION_FLAGS = ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid")


def import_px4(
    path: str | Path,
    output: str | Path,
    vehicle: str | Path | Vehicle | None = None,
    *,
    salvage: bool = False,
) -> ImportReport:
    """Convert a PX4 ULog file into a flight log at ``output``; returns the report.

    ``vehicle`` (file, bundled name or :class:`Vehicle`) is attached and sets
    the rotor count the ESC data must have.  ``salvage=True`` imports the
    readable messages of a ULog that was cut short or is damaged instead of
    refusing it.  A bad input raises :class:`~factorwind.errors.FlightLogError`.
    """
    flight, report = read_px4(path, vehicle, salvage=salvage)
    return write_import(output, flight, report)


def read_px4(
    path: str | Path,
    vehicle: str | Path | Vehicle | None = None,
    *,
    salvage: bool = False,
) -> tuple[Flight, ImportReport]:
    """The flight of a PX4 ULog file, in memory, with its report (see :func:`import_px4`)."""
    path = Path(path)
    vehicle = vehicle_of(vehicle)
    report = ImportReport(
        "px4",
        path,
        vehicle=None if vehicle is None else vehicle.name,
        n_rotors=None if vehicle is None else vehicle.n_rotors,
    )
    log = _Log(path, salvage, report)
    topics = {"/imu": _imu(log, report), "/pose": _pose(log, report)}
    esc = _esc(log, vehicle, report)
    if esc is not None:
        topics["/esc"] = esc
    wind = _wind(log, report)
    if wind is not None:
        topics["/wind/reference"] = wind
    metadata = {
        "generator": "factorwind import px4",
        "source": path.name,
        "time": "PX4 boot time (ULog timestamp, µs → ns)",
    }
    metadata.update(log.versions)
    if esc is not None and not report.esc_current:
        metadata["esc_current"] = "not measured (zeros)"
    return assemble_flight(topics, vehicle, metadata, report), report


class _Log:
    """The topics of one ULog file (instance 0 each), with errors that name file and field."""

    def __init__(self, path: Path, salvage: bool, report: ImportReport):
        self.path = path
        ulog = _parse(path, salvage, report)
        self.topics = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
        self.versions = {}
        with contextlib.suppress(KeyError, TypeError, ValueError):
            version = ulog.get_version_info_str()
            if version:
                self.versions["px4_version"] = version
        sys_name = ulog.msg_info_dict.get("sys_name")
        if isinstance(sys_name, str) and sys_name:
            self.versions["px4_sys_name"] = sys_name

    def has(self, topic: str) -> bool:
        return topic in self.topics

    def where(self, topic: str) -> str:
        return f"{self.path}: topic {topic}"

    def column(self, topic: str, field: str) -> np.ndarray:
        data = self.topics[topic]
        if field not in data:
            names = sorted({k.split("[")[0] for k in data})
            raise FlightLogError(
                f"{self.where(topic)}: field {field!r} missing (the topic has {', '.join(names)})"
            )
        return np.asarray(data[field])

    def stream(self, topic: str, **fields: list[str]) -> Stream:
        """One stream of ``topic``: each keyword names a (N, k) array made of k ULog fields.

        Time is ``timestamp_sample`` (when the data were measured) where the
        topic has it, else ``timestamp`` (when they were published); µs → ns.
        """
        sample = self.topics[topic].get("timestamp_sample")
        stamp = "timestamp_sample" if sample is not None and np.all(sample > 0) else "timestamp"
        t_ns = self.column(topic, stamp).astype(np.int64) * 1000
        arrays = {
            key: np.stack([self.column(topic, f).astype(np.float64) for f in names], axis=1)
            for key, names in fields.items()
        }
        return Stream(topic, self.where(topic), t_ns, **arrays)

    def missing(self, topic: str, why: str) -> FlightLogError:
        have = ", ".join(t for t in ULOG_TOPICS if t in self.topics) or "none of them"
        return FlightLogError(
            f"{self.where(topic)} missing: {why} (of the topics the importer reads, the log has "
            f"{have})"
        )


def _vec(name: str, n: int) -> list[str]:
    return [f"{name}[{i}]" for i in range(n)]


def _parse(path: Path, salvage: bool, report: ImportReport) -> ULog:
    """Parse with pyulog; refuse a non-ULog, truncated or damaged file unless ``salvage``."""
    if not path.exists():
        raise FlightLogError(f"{path}: file not found")
    if not path.is_file():
        raise FlightLogError(f"{path}: not a file")
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(16)
    if head[:7] != ULog.HEADER_BYTES:
        raise FlightLogError(
            f"{path}: not a PX4 ULog file (it does not start with the ULog magic bytes); "
            "expected a .ulg log"
        )
    if len(head) < 16:
        raise FlightLogError(
            f"{path}: truncated: {size} bytes, shorter than the 16-byte ULog header"
        )
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints its warnings
            ulog = ULog(str(path), list(ULOG_TOPICS))
    except (
        ULogException,
        struct.error,
        ValueError,
        IndexError,
        KeyError,
        OverflowError,
        UnicodeDecodeError,
    ) as exc:
        raise FlightLogError(f"{path}: cannot read the ULog file: {exc}") from None
    except OSError as exc:
        raise FlightLogError(f"{path}: cannot read: {exc.strerror}") from None
    damage = []
    if not ulog.has_data_appended:
        end = _last_message_end(path, size)
        if end != size:
            damage.append(
                f"truncated: the file ends inside a message (the last complete message ends at "
                f"byte {end} of {size}; the log was cut short)"
            )
    if ulog.file_corruption:
        damage.append("damaged: pyulog found corrupt data and skipped it")
    if damage:
        if not salvage:
            raise FlightLogError(
                f"{path}: {'; '.join(damage)}; pass --salvage to import the complete messages"
            )
        report.notes.append(f"salvaged: {'; '.join(damage)}")
    return ulog


def _last_message_end(path: Path, size: int) -> int:
    """Byte offset where the last complete ULog message ends (``size`` when none is cut)."""
    length = struct.Struct("<H").unpack_from
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        pos = 16
        while pos + 3 <= size:
            end = pos + 3 + length(buf, pos)[0]
            if end > size:
                break
            pos = end
    return pos


def _imu(log: _Log, report: ImportReport):
    topic = "sensor_combined"
    if not log.has(topic):
        raise log.missing(topic, "the IMU (/imu) comes from sensor_combined")
    s = log.stream(topic, accel=_vec("accelerometer_m_s2", 3), gyro=_vec("gyro_rad", 3)).clean()
    check_specific_force(f"{log.where(topic)}: field accelerometer_m_s2", s["accel"])
    report.notes.extend(s.notes)
    report.sources["/imu"] = f"{topic} (gyro time stamp; accelerometer_m_s2, gyro_rad: body FRD)"
    return s.t_ns, {"accel": s["accel"], "gyro": s["gyro"]}


def _attitude(log: _Log, topic: str, field: str, s: Stream) -> Stream:
    """Normalise ``s["orientation"]`` in place, dropping quaternions far from unit norm."""
    norm = np.linalg.norm(s["orientation"], axis=1)
    s.keep(np.abs(norm - 1.0) < 0.1, f"{field} is not a unit quaternion")
    if not len(s):
        raise FlightLogError(f"{log.where(topic)}: field {field!r}: no unit quaternion")
    s.arrays["orientation"] = s["orientation"] / np.linalg.norm(s["orientation"], axis=1)[:, None]
    return s


def _pose(log: _Log, report: ImportReport):
    if log.has("vehicle_attitude") and log.has("vehicle_local_position"):
        sources = _pose_streams(log)
    elif log.has("vehicle_odometry"):
        sources = [_odometry(log, report)]
    else:
        absent = next(t for t in ("vehicle_attitude", "vehicle_local_position") if not log.has(t))
        raise log.missing(
            absent,
            "/pose needs vehicle_attitude (orientation) and vehicle_local_position (position, "
            "velocity), or vehicle_odometry, which is absent too",
        )
    base = max(sources, key=len)
    if log.has("vehicle_angular_velocity"):
        sources.append(
            log.stream("vehicle_angular_velocity", angular_velocity=_vec("xyz", 3)).clean()
        )
    t_ns, fields, valid = base.t_ns, {}, np.ones(len(base), dtype=bool)
    for s in sources:
        report.notes.extend(s.notes)
        for key in s.arrays:
            fields[key], ok = resample(s, key, t_ns, quaternion=key == "orientation")
        if not ok.all():
            report.notes.append(
                f"/pose: left out {np.count_nonzero(~ok)} of {len(ok)} {base.name} times "
                f"with no {s.name} sample within {s.max_gap:.3g} s"
            )
        valid &= ok
    if not valid.any():
        names = " and ".join(s.name for s in sources)
        raise FlightLogError(f"{log.path}: {names} do not overlap in time: no /pose sample")
    names = " + ".join(s.name for s in sources)
    report.sources["/pose"] = f"{names} (at {base.name} times; NED / body FRD)"
    return t_ns[valid], {k: v[valid] for k, v in fields.items()}


def _pose_streams(log: _Log) -> list[Stream]:
    attitude = log.stream("vehicle_attitude", orientation=_vec("q", 4)).clean()
    _attitude(log, "vehicle_attitude", "q", attitude)
    topic = "vehicle_local_position"
    local = log.stream(topic, position=["x", "y", "z"], velocity=["vx", "vy", "vz"])
    flags = [f for f in _LOCAL_POSITION_FLAGS if f in log.topics[topic]]
    if flags:
        valid = {f: log.column(topic, f) != 0 for f in flags}
        ok = np.all(list(valid.values()), axis=0)
        if len(ok) and not ok.any():
            counts = ", ".join(f"{f} {np.count_nonzero(v)}" for f, v in valid.items())
            horizontal = not any(valid.get(f, np.ones(1, bool)).any() for f in ("xy_valid", "v_xy_valid"))
            cause = (
                ": PX4's estimator had no horizontal position or velocity (no GPS or other horizontal "
                "aiding; a bench or indoor log)"
                if horizontal
                else ""
            )
            raise FlightLogError(
                f"{log.where(topic)}: no sample with a valid position and velocity (valid samples of "
                f"{len(ok)}: {counts}){cause}; /pose needs NED position and velocity, so the log "
                "cannot feed the estimators"
            )
        local.keep(ok, f"flagged invalid by the estimator ({', '.join(flags)})")
    return [attitude, local.clean()]


def _odometry(log: _Log, report: ImportReport) -> Stream:
    """``vehicle_odometry`` (PX4 ≥ 1.14): position, q, velocity in the frames it names."""
    topic = "vehicle_odometry"
    s = log.stream(
        topic,
        position=_vec("position", 3),
        orientation=_vec("q", 4),
        velocity=_vec("velocity", 3),
        pose_frame=["pose_frame"],
        velocity_frame=["velocity_frame"],
    ).clean()
    _attitude(log, topic, "q", s)
    frames = {}
    for field, known in (
        ("pose_frame", _ODOMETRY_POSE_FRAMES),
        ("velocity_frame", _ODOMETRY_VELOCITY_FRAMES),
    ):
        frames[field] = s.arrays.pop(field)[:, 0].astype(int)
        unknown = sorted(set(np.unique(frames[field]).tolist()) - set(known))
        if unknown:
            raise FlightLogError(
                f"{log.where(topic)}: field {field!r}: frame {unknown} unknown; expected "
                f"{', '.join(f'{k} ({v})' for k, v in known.items())}"
            )
    if np.any(frames["pose_frame"] == 2):
        report.notes.append(
            "vehicle_odometry: pose_frame FRD (a world frame with arbitrary heading, not north): "
            "/pose and the wind are in that frame"
        )
    body = frames["velocity_frame"] == 3
    if body.any():
        rot = Rotation.from_quat(s["orientation"][body], scalar_first=True)
        s.arrays["velocity"][body] = rot.apply(s["velocity"][body])
        report.notes.append(
            f"vehicle_odometry: {np.count_nonzero(body)} velocities given in body FRD, "
            "rotated to the world frame"
        )
    return s


def _esc(log: _Log, vehicle: Vehicle | None, report: ImportReport):
    topic = "esc_status"
    consequence = (
        "no rotor speed or motor current: power-based estimation unavailable, and the drag "
        "model has no rotor speeds either"
    )
    if not log.has(topic):
        report.missing.append(f"esc_status: no ESC telemetry: {consequence}")
        return None
    data = log.topics[topic]
    slots = sum(1 for k in data if k.startswith("esc[") and k.endswith("].esc_rpm"))
    count = int(np.max(log.column(topic, "esc_count"))) if "esc_count" in data else slots
    if count == 0:
        report.missing.append(f"esc_status: esc_count is 0 throughout: {consequence}")
        return None
    slot_keys = [f"esc[{i}].actuator_function" for i in range(min(count, slots))]
    if count <= slots and all(k in data for k in slot_keys):  # PX4 >= 1.14 names each slot's output
        functions = [int(log.column(topic, k)[-1]) for k in slot_keys]
        motor_slots = [i for i, f in enumerate(functions) if MOTOR1_FUNCTION <= f < MOTOR1_FUNCTION + 16]
        if motor_slots and len(motor_slots) < count:
            others = [i for i in range(count) if i not in motor_slots]
            report.notes.append(
                f"esc_status: ESC slots {', '.join(str(i) for i in others)} (actuator_function "
                f"{', '.join(str(functions[i]) for i in others)}: not motors) left out; /esc holds the "
                f"{len(motor_slots)} motors"
            )
        if not motor_slots:
            motor_slots = list(range(count))
    else:
        functions, motor_slots = None, list(range(count))
    n = vehicle.n_rotors if vehicle is not None else len(motor_slots)
    if len(motor_slots) != n:
        what = f"{count} ESCs reported" if len(motor_slots) == count else (
            f"{len(motor_slots)} of the {count} ESCs drive motors (actuator_function)")
        raise FlightLogError(
            f"{log.where(topic)}: field 'esc_count': {what}, but the vehicle {vehicle.name!r} has {n} rotors"
        )
    if not 0 < n <= slots:
        raise FlightLogError(
            f"{log.where(topic)}: {n} ESCs expected, the topic has {slots} esc[i] entries"
        )
    slot_functions = None if functions is None else [functions[i] for i in motor_slots]
    order = [motor_slots[k] for k in motor_order(topic, n, slot_functions, report.notes)]
    fields = {
        "rpm": [f"esc[{i}].esc_rpm" for i in order],
        "current": [f"esc[{i}].esc_current" for i in order],
    }
    if all(f"esc[{i}].esc_voltage" in data for i in order):
        fields["voltage"] = [f"esc[{i}].esc_voltage" for i in order]
    s = log.stream(topic, **fields)
    if "esc_online_flags" in data:
        flags = log.column(topic, "esc_online_flags").astype(np.int64)
        online = np.all([(flags >> i) & 1 for i in order], axis=0)
        s.keep(online, "an ESC flagged offline in esc_online_flags")
    s.clean()
    report.notes.extend(s.notes)
    esc = {"rotor_speed": rotor_speed_from_rpm(s["rpm"]), "current": s["current"]}
    if "voltage" in s.arrays and np.all(s["voltage"] > 0):
        esc["voltage"] = s["voltage"]
    else:
        report.notes.append("esc_status: esc_voltage not measured: /esc has no voltage")
    report.esc_current = bool(np.any(s["current"] != 0))
    if not report.esc_current:
        report.missing.append(
            "esc_status: esc_current is zero throughout (no ESC current): power-based "
            "estimation unavailable, drag only; /esc holds zeros for the current"
        )
    report.sources["/esc"] = f"{topic} (|esc_rpm| rpm → rad/s; esc_current A)"
    return s.t_ns, esc


def _wind(log: _Log, report: ImportReport):
    topic = next((t for t in WIND_TOPICS if log.has(t)), None)
    if topic is None:
        report.missing.append(
            f"no PX4 wind estimate ({' / '.join(WIND_TOPICS)}): no /wind/reference to compare with"
        )
        return None
    s = log.stream(
        topic,
        wind=["windspeed_north", "windspeed_east"],
        variance=["variance_north", "variance_east"],
    )
    s.keep(np.all(s["variance"] >= 0, axis=1), "negative variance").clean()
    report.notes.extend(s.notes)
    wind = np.column_stack([s["wind"], np.zeros(len(s))])
    covariance = np.zeros((len(s), 3, 3))
    covariance[:, 0, 0], covariance[:, 1, 1] = s["variance"][:, 0], s["variance"][:, 1]
    covariance[:, 2, 2] = REFERENCE_VERTICAL_VARIANCE
    report.sources["/wind/reference"] = (
        f"{topic} (horizontal; vertical 0 with variance {REFERENCE_VERTICAL_VARIANCE:g} (m/s)²)"
    )
    return s.t_ns, {"wind": wind, "covariance": covariance}
