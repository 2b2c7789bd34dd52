"""Tabular research logs (CSV) → flight-log v1, column by column as a map file declares.

A map file (TOML, ``format = "factorwind.table-map/1"``) names, for each flight-log topic, the
columns that hold its fields, their units, the frames they are given in and the quaternion
convention; ``docs/importers.md`` describes it and ``docs/examples/table-map.toml`` is a complete
example.  Conversions, all to flight-log v1 (world NED, body FRD, SI units, int64 ns):

* world vectors (position, velocity, wind) from NED or ENU (:data:`~factorwind.importers.frames.ENU_TO_NED`);
* body vectors (specific force, rates, thrust, force, torque) from FRD or FLU
  (:data:`~factorwind.importers.frames.FLU_TO_FRD`); a velocity may be given in the body frame;
* the attitude quaternion from ``wxyz`` or ``xyzw`` order, rotating body → world or world → body;
* units per field (``<field>_unit``): rpm, deg/s, g, mA, ms, ... (:data:`UNITS`);
* a one-column thrust is the collective thrust magnitude along the body's thrust direction (up).

Rows are samples; a row whose cells for a topic are all empty carries no sample of that topic
(one CSV may mix rates), and a row with some of them empty or non-finite is dropped and reported.
"""

from __future__ import annotations

import csv
import difflib
import tomllib
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from factorwind.errors import FlightLogError
from factorwind.flightlog import Flight
from factorwind.importers.frames import ENU_TO_NED, FLU_TO_FRD, reframe_orientation, to_frame
from factorwind.importers.report import ImportReport, assemble_flight, vehicle_of, write_import
from factorwind.importers.samples import Stream, check_specific_force
from factorwind.vehicle import STANDARD_GRAVITY, Vehicle

FORMAT = "factorwind.table-map/1"

WORLD_FRAMES = {"NED": np.eye(3), "ENU": ENU_TO_NED}
BODY_FRAMES = {"FRD": np.eye(3), "FLU": FLU_TO_FRD}

UNITS = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "speed": {"m/s": 1.0, "cm/s": 1e-2, "km/h": 1 / 3.6},
    "rate": {"rad/s": 1.0, "deg/s": np.pi / 180.0},
    "accel": {"m/s^2": 1.0, "m/s2": 1.0, "g": STANDARD_GRAVITY},
    "force": {"N": 1.0},
    "torque": {"N m": 1.0, "Nm": 1.0},
    "rotor_speed": {"rad/s": 1.0, "rpm": 2.0 * np.pi / 60.0, "rev/s": 2.0 * np.pi},
    "current": {"A": 1.0, "mA": 1e-3},
    "voltage": {"V": 1.0, "mV": 1e-3},
}
"""Unit names per kind of quantity, with the factor to the SI unit flight-log v1 stores."""

# topic section -> {field: (kind of unit, columns it takes (None: any count), frame: world/body/None, required)}
SECTIONS = {
    "pose": {
        "position": ("length", 3, "world", True),
        "velocity": ("speed", 3, "world", True),
        "orientation": (None, 4, None, True),
        "angular_velocity": ("rate", 3, "body", False),
    },
    "imu": {"accel": ("accel", 3, "body", True), "gyro": ("rate", 3, "body", True)},
    "esc": {
        "rotor_speed": ("rotor_speed", None, None, True),
        "current": ("current", None, None, False),
        "voltage": ("voltage", None, None, False),
    },
    "collective_thrust": {"thrust": ("force", (1, 3), "body", True)},
    "external_wrench": {"force": ("force", 3, "body", True), "torque": ("torque", 3, "body", False)},
    "wind_truth": {"wind": ("speed", 3, "world", True)},
}
TOPIC_OF = {"pose": "/pose", "imu": "/imu", "esc": "/esc", "collective_thrust": "/collective_thrust",
            "external_wrench": "/external_wrench", "wind_truth": "/wind/truth"}
_SECTION_OPTIONS = {"world_frame", "body_frame", "quaternion", "quaternion_rotates", "velocity_frame"}
_TOP_KEYS = {"format", "table", "time", "frames", *SECTIONS}


def import_table(path: str | Path, output: str | Path, map_path: str | Path,
                 vehicle: str | Path | Vehicle | None = None) -> ImportReport:
    """Convert the CSV log at ``path`` into a flight log at ``output`` as the map file says; returns the report."""
    flight, report = read_table(path, map_path, vehicle)
    return write_import(output, flight, report)


def _suggest(word: str, known) -> str:
    close = difflib.get_close_matches(word, sorted(known), n=1)
    return f"; did you mean {close[0]!r}?" if close else f" (known: {', '.join(sorted(known))})"


class _Map:
    """The map file, checked: every error names the file and the key."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise FlightLogError(f"{path}: map file not found") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise FlightLogError(f"{path}: not a readable TOML map file: {exc}") from None
        if self.doc.get("format") != FORMAT:
            raise self.fail("format", f"'{FORMAT}'", self.doc.get("format"))
        for key in self.doc:
            if key not in _TOP_KEYS:
                raise FlightLogError(f"{path}: '{key}': unknown table{_suggest(key, _TOP_KEYS)}")
        for section in SECTIONS:
            table = self.doc.get(section)
            if table is None:
                continue
            if not isinstance(table, dict):
                raise self.fail(section, "a table")
            allowed = set(SECTIONS[section]) | {f"{f}_unit" for f in SECTIONS[section]} | _SECTION_OPTIONS
            for key in table:
                if key not in allowed:
                    raise FlightLogError(f"{path}: '{section}.{key}': unknown field{_suggest(key, allowed)}")
        if not any(s in self.doc for s in SECTIONS):
            raise FlightLogError(f"{path}: no topic table: expected some of [{'], ['.join(SECTIONS)}]")

    def fail(self, key: str, expected: str, got: object = None) -> FlightLogError:
        tail = "" if got is None else f", got {got!r}"
        return FlightLogError(f"{self.path}: '{key}': expected {expected}{tail}")

    def choice(self, key: str, table: dict, name: str, options, default: str) -> str:
        value = table.get(name, default)
        if value not in options:
            raise self.fail(f"{key}.{name}" if key else name, f"one of {', '.join(options)}", value)
        return value

    def frame_names(self, section: str) -> tuple[str, str]:
        """(world, body) frame names of ``section``: its own world_frame / body_frame, else [frames]."""
        top = self.doc.get("frames", {})
        table = self.doc[section]
        world = self.choice("frames", top, "world", WORLD_FRAMES, "NED")
        body = self.choice("frames", top, "body", BODY_FRAMES, "FRD")
        return (self.choice(section, table, "world_frame", WORLD_FRAMES, world),
                self.choice(section, table, "body_frame", BODY_FRAMES, body))

    def unit(self, section: str, field: str, kind: str) -> float:
        table = self.doc[section]
        default = next(iter(UNITS[kind]))
        name = table.get(f"{field}_unit", default)
        if name not in UNITS[kind]:
            raise self.fail(f"{section}.{field}_unit", f"one of {', '.join(UNITS[kind])}", name)
        return UNITS[kind][name]

    def columns(self, section: str, field: str, count) -> list[str] | None:
        table = self.doc[section]
        value = table.get(field)
        if value is None:
            return None
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not value or not all(isinstance(c, str) and c for c in value):
            raise self.fail(f"{section}.{field}", "a column name or a list of column names", value)
        counts = (count,) if isinstance(count, int) else count
        if counts is not None and len(value) not in counts:
            raise self.fail(f"{section}.{field}", f"{' or '.join(map(str, counts))} column names", value)
        return value


class _Table:
    """The CSV's columns as strings, converted to numbers on request (errors name file, column, row)."""

    def __init__(self, path: Path, delimiter: str, comment: str | None):
        self.path = path
        if not path.is_file():
            raise FlightLogError(f"{path}: {'not a file' if path.exists() else 'file not found'}")
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                lines = [line for line in fh if line.strip() and not (comment and line.lstrip().startswith(comment))]
        except (OSError, UnicodeDecodeError) as exc:
            raise FlightLogError(f"{path}: cannot read the table: {exc}") from None
        rows = list(csv.reader(lines, delimiter=delimiter))
        if len(rows) < 2:
            raise FlightLogError(f"{path}: expected a header row and at least one data row, got {len(rows)} rows")
        self.header = [h.strip() for h in rows[0]]
        width = len(self.header)
        short = next((k for k, r in enumerate(rows[1:]) if len(r) != width), None)
        if short is not None:
            raise FlightLogError(f"{path}: row {short + 2}: {len(rows[short + 1])} cells, the header has {width} "
                                 f"(delimiter {delimiter!r})")
        self.cells = np.array(rows[1:], dtype=object)
        self.n = len(rows) - 1

    def raw(self, name: str, key: str) -> np.ndarray:
        if name not in self.header:
            raise FlightLogError(f"{self.path}: column {name!r} (map '{key}') not in the header"
                                 f"{_suggest(name, self.header)}")
        return self.cells[:, self.header.index(name)]

    def numbers(self, name: str, key: str) -> np.ndarray:
        """(N,) float64; an empty cell is NaN (no sample)."""
        text = np.char.strip(self.raw(name, key).astype(str))
        text = np.where(text == "", "nan", text)
        try:
            return text.astype(np.float64)
        except ValueError:
            for k, cell in enumerate(text):
                try:
                    float(cell)
                except ValueError:
                    raise FlightLogError(
                        f"{self.path}: row {k + 2}, column {name!r}: {str(cell)!r} is not a number") from None
            raise


def read_table(path: str | Path, map_path: str | Path,
               vehicle: str | Path | Vehicle | None = None) -> tuple[Flight, ImportReport]:
    """The flight of a CSV log, in memory, with its report (see :func:`import_table`)."""
    path, map_path = Path(path), Path(map_path)
    spec = _Map(map_path)
    vehicle = vehicle_of(vehicle)
    report = ImportReport("table", path, vehicle=None if vehicle is None else vehicle.name,
                          n_rotors=None if vehicle is None else vehicle.n_rotors)
    options = spec.doc.get("table", {})
    delimiter = options.get("delimiter", ",")
    if not isinstance(delimiter, str) or len(delimiter) != 1:
        raise spec.fail("table.delimiter", "one character", delimiter)
    comment = options.get("comment")
    table = _Table(path, delimiter, comment if isinstance(comment, str) and comment else None)
    time = spec.doc.get("time")
    if not isinstance(time, dict) or not isinstance(time.get("column"), str):
        raise spec.fail("time.column", "the name of the time column")
    unit = time.get("unit", "s")
    if unit not in UNITS["time"]:
        raise spec.fail("time.unit", f"one of {', '.join(UNITS['time'])}", unit)
    t_raw = table.numbers(time["column"], "time.column")
    has_time = np.isfinite(t_raw)
    if unit == "ns":  # integer nanoseconds stay exact (a float64 holds Unix ns only to ~256 ns)
        cells = np.char.strip(table.raw(time["column"], "time.column").astype(str))
        t_ns = np.array([int(c) if ok and c.lstrip("-").isdigit() else round(v) if ok else 0
                         for c, v, ok in zip(cells, t_raw, has_time, strict=True)], dtype=np.int64)
    else:
        t_ns = np.round(np.nan_to_num(t_raw) * UNITS["time"][unit] * 1e9).astype(np.int64)

    topics, sources = {}, {}
    for section, fields in SECTIONS.items():
        if section not in spec.doc:
            continue
        world_name, body_name = spec.frame_names(section)
        world, body = WORLD_FRAMES[world_name], BODY_FRAMES[body_name]
        arrays, names = {}, {}
        for field, (kind, count, _, required) in fields.items():
            cols = spec.columns(section, field, count)
            if cols is None:
                if required:
                    raise spec.fail(f"{section}.{field}", "the column name(s) of this field (the field is required)")
                continue
            values = np.stack([table.numbers(c, f"{section}.{field}") for c in cols], axis=1)
            if kind is not None:
                values = values * spec.unit(section, field, kind)
            arrays[field], names[field] = values, cols
        if section == "esc":
            widths = {f: v.shape[1] for f, v in arrays.items()}
            if len(set(widths.values())) > 1:
                raise spec.fail("esc", "as many current and voltage columns as rotor_speed columns", widths)
            if vehicle is not None and widths["rotor_speed"] != vehicle.n_rotors:
                raise spec.fail("esc.rotor_speed", f"{vehicle.n_rotors} columns (vehicle {vehicle.name!r})",
                                len(names["rotor_speed"]))
        present = np.any([np.any(np.isfinite(v), axis=1) for v in arrays.values()], axis=0) & has_time
        stream = Stream(section, f"{path}: [{section}]", t_ns[present],
                        **{f: v[present] for f, v in arrays.items()})
        if not len(stream):
            raise FlightLogError(f"{path}: [{section}]: no row has a value in its columns "
                                 f"{', '.join(c for cols in names.values() for c in cols)}")
        stream.clean()
        report.notes.extend(stream.notes)
        if np.count_nonzero(~present):
            report.notes.append(f"{TOPIC_OF[section]}: {int(present.sum())} of {table.n} rows carry a sample")
        topics[section] = _convert(spec, section, stream, world, body, report)
        sources[section] = "; ".join(f"{f}: {', '.join(c)}" for f, c in names.items()) + (
            f" (world {world_name}, body {body_name} -> NED, FRD)")
    if "pose" not in topics:
        raise FlightLogError(f"{map_path}: no [pose] table: every flight log needs /pose (position, velocity, "
                             "orientation)")
    pose = topics["pose"]
    if "velocity" in pose[2]:  # velocity given in the body frame: to the world frame with the attitude
        rot = Rotation.from_quat(pose[1]["orientation"], scalar_first=True)
        pose[1]["velocity"] = rot.apply(pose[1]["velocity"])
        report.notes.append("/pose: velocity given in the body frame, rotated to the world frame (NED)")
    if "imu" in topics:
        check_specific_force(f"{path}: [imu] accel", topics["imu"][1]["accel"])
    out = {}
    for section, (ts, fields, _) in topics.items():
        out[TOPIC_OF[section]] = (ts, fields)
        report.sources[TOPIC_OF[section]] = sources[section]
    if "esc" in topics:
        esc = topics["esc"][1]
        if "current" not in esc:
            esc["current"] = np.zeros_like(esc["rotor_speed"])
            report.missing.append("[esc] current: no column: power-based estimation unavailable; /esc holds zeros")
        report.esc_current = bool(np.any(esc["current"] != 0))
    else:
        report.missing.append("no [esc] table: no rotor speeds or currents (power-based estimation unavailable)")
    metadata = {"generator": "factorwind import table", "source": path.name, "map": map_path.name,
                "time": f"column {time['column']!r} in {unit}"}
    return assemble_flight(out, vehicle, metadata, report), report


def _convert(spec: _Map, section: str, s: Stream, world, body, report: ImportReport):
    """(t_ns, fields in NED / FRD, flags) of one cleaned stream."""
    table = spec.doc[section]
    fields, flags = {}, set()
    if "orientation" in s.arrays:
        s.keep(np.abs(np.linalg.norm(s["orientation"], axis=1) - 1.0) < 0.1, "orientation is not a unit quaternion")
        report.notes.extend(n for n in s.notes if n not in report.notes)
        if not len(s):
            raise FlightLogError(f"{spec.path}: [pose] orientation: no unit quaternion in the table")
    for field, (_, _, frame, _) in SECTIONS[section].items():
        if field not in s.arrays:
            continue
        v = s[field]
        if field == "orientation":
            order = spec.choice(section, table, "quaternion", ("wxyz", "xyzw"), "wxyz")
            rotates = spec.choice(section, table, "quaternion_rotates", ("body_to_world", "world_to_body"),
                                  "body_to_world")
            q = v if order == "xyzw" else v[:, [1, 2, 3, 0]]
            if rotates == "world_to_body":
                q = Rotation.from_quat(q).inv().as_quat()
            fields[field] = reframe_orientation(q, world, body)
            continue
        if section == "pose" and field == "velocity":
            where = spec.choice(section, table, "velocity_frame", ("world", "body"), "world")
            if where == "body":
                flags.add("velocity")
                frame = "body"
        if section == "collective_thrust" and v.shape[1] == 1:
            # one column: the magnitude along the body's thrust direction, up (FRD −z)
            fields[field] = np.column_stack([np.zeros(len(v)), np.zeros(len(v)), -v[:, 0]])
            continue
        matrix = world if frame == "world" else body if frame == "body" else None
        fields[field] = v if matrix is None else to_frame(matrix, v)
    if section == "external_wrench" and "torque" not in fields:
        fields["torque"] = np.zeros_like(fields["force"])
        report.notes.append("/external_wrench: no torque columns: torque written as zeros")
    return s.t_ns, fields, flags


def write_example_table(flight, path: str | Path) -> Path:
    """Write ``flight`` as the CSV that ``docs/examples/table-map.toml`` describes (world ENU, body FLU,
    quaternion x, y, z, w, rates in deg/s, one thrust column, a residual force), at the pose's rate."""
    path = Path(path)
    pose = flight.pose
    t = pose.t

    def at(series, values):
        return np.stack([np.interp(t, series.t, values[:, j]) for j in range(values.shape[1])], axis=1)

    rot = Rotation.from_quat(pose.orientation, scalar_first=True)
    q_enu_flu = Rotation.from_matrix(ENU_TO_NED.T @ rot.as_matrix() @ FLU_TO_FRD).as_quat()
    columns = {
        "time_s": t + flight.t0_ns / 1e9,
        **dict(zip(("pos_e", "pos_n", "pos_u"), to_frame(ENU_TO_NED.T, pose.position).T, strict=True)),
        **dict(zip(("vel_e", "vel_n", "vel_u"), to_frame(ENU_TO_NED.T, pose.velocity).T, strict=True)),
        **dict(zip(("qx", "qy", "qz", "qw"), q_enu_flu.T, strict=True)),
    }
    if pose.angular_velocity is not None:
        rates = np.degrees(to_frame(FLU_TO_FRD.T, pose.angular_velocity))
        columns.update(zip(("rate_roll", "rate_pitch", "rate_yaw"), rates.T, strict=True))
    if flight.collective_thrust is not None:
        columns["thrust_n"] = -at(flight.collective_thrust, flight.collective_thrust.thrust)[:, 2]
    if flight.external_wrench is not None:
        force = to_frame(FLU_TO_FRD.T, at(flight.external_wrench, flight.external_wrench.force))
        columns.update(zip(("res_fx", "res_fy", "res_fz"), force.T, strict=True))
    if flight.imu is not None:
        imu = to_frame(FLU_TO_FRD.T, at(flight.imu, flight.imu.accel))
        columns.update(zip(("acc_x", "acc_y", "acc_z"), imu.T, strict=True))
        gyro = to_frame(FLU_TO_FRD.T, at(flight.imu, flight.imu.gyro))
        columns.update(zip(("gyro_x", "gyro_y", "gyro_z"), gyro.T, strict=True))
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt=["%.9f"] + ["%.10g"] * (len(names) - 1))
    return path
