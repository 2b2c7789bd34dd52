"""The topics of flight-log format v1 and their JSON Schemas.

:data:`TOPICS` is the one description of the format: each topic's schema
name, its fields, their shapes, units and frames.  The reader and the writer
check messages against it, and the JSON Schemas embedded in every file (and
shipped in ``factorwind/schemas/``) are generated from it; after changing it,
regenerate the shipped files with :func:`write_schema_files` (a test checks
that they match).

Frames follow ``physics.md``: world NED, body FRD.  Units are SI.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from factorwind.errors import FlightLogError

FORMAT = "factorwind.flightlog/1"
FORMAT_V2 = "factorwind.flightlog/2"
"""Version 1 plus the compact (protobuf) encoding of /imu, /pose and /esc; written only by files that use it."""
FORMATS = (FORMAT, FORMAT_V2)
METADATA_NAME = "factorwind"
VEHICLE_ATTACHMENT = "vehicle.toml"
VEHICLE_MEDIA_TYPE = "application/toml"
MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
FRAME_ID = "frame_id"

UNIT_QUATERNION_TOLERANCE = 1e-3
"""An orientation quaternion's norm may differ from 1 by at most this much."""

ROTORS = -1
"""Stands for "one value per rotor" in a :attr:`Field.shape`."""

SCHEMA_DIR = Path(__file__).resolve().parent.parent / "schemas"


@dataclass(frozen=True)
class Field:
    """One array field of a message.

    ``shape`` is the per-sample shape in a :class:`~factorwind.flightlog.Flight`
    (``(3,)``, ``(4,)``, ``(3, 3)`` or ``(ROTORS,)``); the message holds the
    ``prod(shape)`` numbers row-major as one flat JSON array.
    """

    name: str
    shape: tuple[int, ...]
    unit: str
    description: str
    required: bool = True

    @property
    def size(self) -> int | None:
        """Numbers per message, or None for a per-rotor field (one per rotor)."""
        return None if ROTORS in self.shape else math.prod(self.shape)


@dataclass(frozen=True)
class Topic:
    """One topic: its schema name, its fields and where a Flight keeps it.

    ``attribute`` is the :class:`~factorwind.flightlog.Flight` attribute that
    holds the topic's samples; ``"estimates"`` means the ``Flight.estimates``
    dict, keyed by topic.
    """

    name: str
    schema_name: str
    attribute: str
    description: str
    fields: tuple[Field, ...]
    labels: tuple[str, ...] = ()
    """Optional per-message fields holding a list of strings (``flags``); a message without one holds none."""

    def field(self, name: str) -> Field:
        return next(f for f in self.fields if f.name == name)


def _vector(name, unit, description, required=True):
    return Field(name, (3,), unit, description, required)


def _covariance(name, unit, description, required=True):
    return Field(name, (3, 3), unit, f"{description}; 9 numbers, row-major", required)


FLAGS = "flags"
"""The wind-estimate topics' optional list of strings: what the consistency tests found at that estimate."""


def _wind_estimate(name, attribute, description):
    # the covariance is optional: the paper's baselines give none; flags only where a test found something
    return Topic(
        name,
        "factorwind.WindEstimate",
        attribute,
        description,
        (
            _vector("wind", "m/s", "wind: the air's velocity at the vehicle, world NED"),
            _covariance("covariance", "(m/s)^2", "covariance of wind, world NED", False),
        ),
        (FLAGS,),
    )


def _contact(name, description):
    return Topic(
        name,
        "factorwind.Contact",
        "contacts",
        description,
        (
            _vector("force", "N", "contact force at the centre of gravity, body FRD (0 where none was held)"),
            _covariance("covariance", "N^2", "covariance of force, body FRD (zeros where none was held)"),
            Field("probability", (), "1", "probability that a contact acts, 0 to 1 (one number)"),
        ),
    )


BASELINE_METHODS = ("drag-linear", "drag-rbf", "power-nls", "combined", "combined-rbf", "px4-ekf")
"""The paper's methods (and PX4's) that ``factorwind estimate`` can also run; topic ``/wind/baseline/<name>``."""


TOPICS: dict[str, Topic] = {
    t.name: t
    for t in (
        Topic(
            "/imu",
            "factorwind.Imu",
            "imu",
            "Inertial measurement unit sample.",
            (
                _vector("accel", "m/s^2", "specific force (accelerometer reading), body FRD"),
                _vector("gyro", "rad/s", "angular velocity of the body, body FRD"),
            ),
        ),
        Topic(
            "/pose",
            "factorwind.Pose",
            "pose",
            "Navigation solution: position, velocity and attitude of the body.",
            (
                _vector("position", "m", "position of the centre of gravity, world NED"),
                _vector("velocity", "m/s", "velocity of the centre of gravity, world NED"),
                Field(
                    "orientation",
                    (4,),
                    "dimensionless",
                    "attitude as the unit quaternion [w, x, y, z] rotating body FRD to world NED",
                ),
                _vector(
                    "angular_velocity", "rad/s", "angular velocity of the body, body FRD", False
                ),
                _covariance("position_covariance", "m^2", "covariance of position, NED", False),
                _covariance("velocity_covariance", "(m/s)^2", "covariance of velocity, NED", False),
            ),
        ),
        Topic(
            "/esc",
            "factorwind.Esc",
            "esc",
            "Electronic speed controller telemetry of all rotors, in the vehicle file's "
            "rotor order.",
            (
                Field("rotor_speed", (ROTORS,), "rad/s", "rotor speed, one per rotor"),
                Field("current", (ROTORS,), "A", "motor (phase-equivalent) current, one per rotor"),
                Field("voltage", (ROTORS,), "V", "motor supply voltage, one per rotor", False),
            ),
        ),
        Topic(
            "/external_wrench",
            "factorwind.Wrench",
            "external_wrench",
            "External wrench on the vehicle (everything but gravity and the rotors' thrust and "
            "drag torque), for example aerodynamic drag, about the centre of gravity.",
            (
                _vector("force", "N", "external force, body FRD"),
                _vector("torque", "N m", "external torque about the centre of gravity, body FRD"),
            ),
        ),
        Topic(
            "/wind/truth",
            "factorwind.Wind",
            "wind_truth",
            "True wind at the vehicle (simulation or an independent reference).",
            (_vector("wind", "m/s", "wind: the air's velocity at the vehicle, world NED"),),
        ),
        _wind_estimate(
            "/wind/reference", "estimates", "Another estimator's wind (for example PX4's)."
        ),
        _wind_estimate("/wind/estimate", "estimates", "factorwind's online (filtered) wind."),
        _wind_estimate("/wind/smoothed", "estimates", "factorwind's smoothed (offline) wind."),
        *(
            _wind_estimate(f"/wind/baseline/{m}", "estimates", f"The {m} baseline's wind (horizontal-only "
                           "baselines write a vertical of 0; those without a covariance omit it).")
            for m in BASELINE_METHODS
        ),
        _contact("/contact", "factorwind's online contact force on the airframe (a push, a tether, a collision), "
                 "per wind estimate."),
        _contact("/contact/smoothed", "factorwind's smoothed contact force on the airframe, per wind estimate."),
        Topic(
            "/collective_thrust",
            "factorwind.CollectiveThrust",
            "collective_thrust",
            "Total rotor thrust, for logs without per-rotor data.",
            (_vector("thrust", "N", "sum of the rotors' thrust forces, body FRD"),),
        ),
    )
}

SCHEMA_NAMES: dict[str, Topic] = {t.schema_name: t for t in TOPICS.values()}
"""Schema name -> one topic that uses it (the fields are the same for all)."""


def json_schema(topic: Topic) -> dict:
    """The JSON Schema (draft 2020-12) of a topic's messages."""
    properties = {}
    for f in topic.fields:
        prop = {
            "type": "array",
            "items": {"type": "number"},
            "description": f"{f.description}; {f.unit}",
        }
        if f.size is None:
            prop["minItems"] = 1
        else:
            prop["minItems"] = prop["maxItems"] = f.size
        properties[f.name] = prop
    for name in topic.labels:
        properties[name] = {"type": "array", "items": {"type": "string"},
                            "description": "optional: what factorwind's consistency tests found at this estimate "
                                           "(e.g. \"contact\", \"rotor 3 inconsistent\"); absent: none"}
    properties[FRAME_ID] = {"type": "string", "description": "optional, ignored by factorwind"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": topic.schema_name,
        "description": f"{topic.description} Format {FORMAT}; numbers must be finite.",
        "type": "object",
        "properties": properties,
        "required": [f.name for f in topic.fields if f.required],
        "additionalProperties": False,
    }


def schema_bytes(topic: Topic) -> bytes:
    """The schema as embedded in a flight log and shipped in ``factorwind/schemas``."""
    return (json.dumps(json_schema(topic), indent=2, ensure_ascii=False) + "\n").encode()


def write_schema_files(folder: Path = SCHEMA_DIR) -> list[Path]:
    """Write one ``<schema name>.json`` per schema into ``folder``; returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for topic in SCHEMA_NAMES.values():
        path = folder / f"{topic.schema_name}.json"
        path.write_bytes(schema_bytes(topic))
        paths.append(path)
    return paths


def check_values(where: str, name: str, values: np.ndarray, first: int = 0) -> None:
    """One field's samples (N, k): finite, and unit quaternions for ``orientation``.

    Raises FlightLogError naming ``where``, the sample (``first`` + row) and the field;
    the reader and the writer share it, so a file that writes is a file that reads.
    """
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise FlightLogError(f"{where}, sample {first + i}: field {name!r}: NaN or inf in {values[i].tolist()}")
    if name == "orientation":
        norm = np.linalg.norm(values, axis=1)
        off = np.flatnonzero(np.abs(norm - 1.0) > UNIT_QUATERNION_TOLERANCE)
        if off.size:
            i = int(off[0])
            raise FlightLogError(
                f"{where}, sample {first + i}: field 'orientation': expected a unit quaternion [w, x, y, z], "
                f"got norm {norm[i]:.6g}"
            )
