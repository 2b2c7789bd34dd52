"""Flight-log formats v1 and v2: MCAP files with JSON (and, in v2, protobuf) messages, one topic per sensor.

The contract (topics, fields, frames, units, times, encodings, attachment,
metadata, validation and gap handling) is ``docs/flight-log.md``;
:data:`TOPICS` is its machine-readable form.  Typical use::

    from factorwind.flightlog import read_flight, iter_chunks, FlightWriter

    flight = read_flight("flight.mcap", required=("/imu", "/pose", "/esc"))
    flight.imu.accel          # (N, 3) specific force, body FRD, m/s²
    for window in iter_chunks("flight.mcap", seconds=1.0):
        window.imu.accel      # the samples of one second

    with FlightWriter("out.mcap", vehicle_toml=text, metadata={"generator": "me"}, encoding="compact") as w:
        w.write_topic("/imu", t_ns, accel=accel, gyro=gyro)
"""

from factorwind.flightlog.flight import (
    CollectiveThrust,
    Esc,
    Flight,
    Imu,
    Pose,
    Series,
    Wind,
    WindEstimate,
    Wrench,
)
from factorwind.flightlog.reader import iter_chunks, read_flight, topic_summary
from factorwind.flightlog.schema import FORMAT, TOPICS, Field, Topic
from factorwind.flightlog.writer import ENCODINGS, FlightWriter, default_encoding, write_flight

__all__ = [
    "ENCODINGS",
    "FORMAT",
    "TOPICS",
    "CollectiveThrust",
    "Esc",
    "Field",
    "Flight",
    "default_encoding",
    "FlightWriter",
    "Imu",
    "Pose",
    "Series",
    "Topic",
    "Wind",
    "WindEstimate",
    "Wrench",
    "iter_chunks",
    "read_flight",
    "topic_summary",
    "write_flight",
]
