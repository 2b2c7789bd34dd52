"""Read a flight log (format v1) into a :class:`~factorwind.flightlog.Flight`.

One linear pass over the file groups the raw message bytes by topic (chunks
are decompressed here and their records split by the MCAP specification, which
is several times faster than materialising a ``mcap`` record per message);
each topic is then decoded at once and checked vectorised: schema, field
presence, array length, finiteness, strictly increasing ``log_time`` in file
order.  Every problem raises one :class:`~factorwind.errors.FlightLogError`
naming the file and, where it applies, the topic, sample index (0-based, in
file order) and field.  A gap is not an error: it gives one
:class:`~factorwind.errors.FlightLogWarning` per topic and an entry in
``Flight.gaps``.
"""

from __future__ import annotations

import io
import json
import struct
import warnings
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import lz4.frame
import numpy as np
import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import ReadDataStream, StreamReader

from factorwind.errors import FlightLogError, FlightLogWarning, VehicleError
from factorwind.flightlog.flight import SERIES_TYPES, Flight
from factorwind.flightlog.schema import (
    FORMAT,
    FRAME_ID,
    MESSAGE_ENCODING,
    METADATA_NAME,
    SCHEMA_ENCODING,
    SCHEMA_NAMES,
    TOPICS,
    VEHICLE_ATTACHMENT,
    Topic,
    check_values,
)

MAGIC = b"\x89MCAP0\r\n"
GAP_FACTOR = 5.0
"""A gap is a step in log_time longer than GAP_FACTOR median periods and GAP_MIN_S."""
GAP_MIN_S = 0.1

_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQ")  # channel id, sequence, log_time (publish_time follows)
_MESSAGE_HEADER = 2 + 4 + 8 + 8
# Errors the mcap package and the decompressors raise on a damaged file.
_CORRUPT = (
    McapError,
    ValueError,
    struct.error,
    EOFError,
    IndexError,
    RuntimeError,
    zstandard.ZstdError,
)


@dataclass
class _Bucket:
    """The raw messages of one topic, in file order."""

    datas: list[bytes] = field(default_factory=list)
    times: list[int] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)


@dataclass
class _RawLog:
    schemas: dict[int, Schema] = field(default_factory=dict)
    buckets: dict[str, _Bucket] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)

    def schema_name(self, channel: Channel) -> str:
        schema = self.schemas.get(channel.schema_id)
        return "" if schema is None else schema.name


def read_flight(path: str | Path, required: Iterable[str] = ("/imu", "/pose")) -> Flight:
    """Read and validate a flight log; every topic of :data:`TOPICS` present is loaded.

    ``required`` topics must hold at least one message.  Unknown topics are
    ignored.  Raises :class:`FlightLogError` on a bad file; an invalid attached
    ``vehicle.toml`` raises ``VehicleError`` only where ``flight.vehicle`` is
    used (``Flight.use_vehicle`` replaces it); warns :class:`FlightLogWarning`
    once per topic with gaps.
    """
    path = Path(path)
    required = tuple(required)
    for topic in required:
        if topic not in TOPICS:
            raise FlightLogError(f"unknown topic {topic!r} required (known: {', '.join(TOPICS)})")
    raw = _scan(path)
    missing = [t for t in required if not (t in raw.buckets and raw.buckets[t].times)]
    if missing:
        raise FlightLogError(
            f"{path}: required topic(s) {', '.join(missing)} missing; the file has "
            f"{_describe(_counts(raw))}"
        )
    fmt = raw.metadata.get("format")
    if fmt is not None and fmt != FORMAT:
        raise FlightLogError(
            f"{path}: metadata '{METADATA_NAME}' gives format {fmt!r}; this reader reads {FORMAT!r}"
        )
    flight = Flight(path=path, metadata=raw.metadata, vehicle_toml=_vehicle_toml(path, raw))
    present = [TOPICS[t] for t in TOPICS if t in raw.buckets and raw.buckets[t].times]
    for topic in present:
        _check_schema(path, topic, raw)
    times = {topic.name: _log_times(path, topic, raw.buckets[topic.name]) for topic in present}
    flight.t0_ns = min((int(t[0]) for t in times.values()), default=0)
    for topic in present:
        datas = raw.buckets[topic.name].datas
        arrays = _decode(f"{path}: topic {topic.name}", topic, datas, flight)
        datas.clear()  # the raw bytes are no longer needed; keep peak memory down
        t_ns = times[topic.name]
        series = SERIES_TYPES[topic.schema_name](t=(t_ns - flight.t0_ns) / 1e9, t_ns=t_ns, **arrays)
        if topic.attribute == "estimates":
            flight.estimates[topic.name] = series
        else:
            setattr(flight, topic.attribute, series)
    for topic in present:
        flight.gaps[topic.name] = _gaps(path, topic.name, flight.series(topic.name).t)
    return flight


def topic_summary(path: str | Path) -> dict[str, tuple[int, str]]:
    """Every topic in an MCAP file -> (message count, schema name), without decoding messages.

    Uses the file's statistics record when it has one; raises
    :class:`FlightLogError` when the file is missing, not MCAP or truncated.
    """
    path = Path(path)
    with _open(path) as f:
        try:
            summary = make_reader(f).get_summary()
        except _CORRUPT:
            summary = None
        if summary is not None and summary.statistics is not None:
            result: dict[str, tuple[int, str]] = {}
            for cid, channel in summary.channels.items():
                count = summary.statistics.channel_message_counts.get(cid, 0)
                schema = summary.schemas.get(channel.schema_id)
                old = result.get(channel.topic, (0, ""))
                result[channel.topic] = (old[0] + count, old[1] or (schema.name if schema else ""))
            return dict(sorted(result.items()))
    return _counts(_scan(path))


def _open(path: Path) -> BinaryIO:
    """Open a flight log after checking that it is a whole MCAP file."""
    if not path.exists():
        raise FlightLogError(f"{path}: flight log not found")
    if not path.is_file():
        raise FlightLogError(f"{path}: not a file (a flight log is one .mcap file)")
    try:
        f = open(path, "rb")  # noqa: SIM115 - returned to the caller's with-block
    except OSError as exc:
        raise FlightLogError(f"{path}: cannot open flight log: {exc.strerror}") from None
    size = path.stat().st_size
    if f.read(len(MAGIC)) != MAGIC:
        f.close()
        raise FlightLogError(f"{path}: not an MCAP file (it does not start with the MCAP magic)")
    f.seek(max(size - len(MAGIC), len(MAGIC)))
    if f.read(len(MAGIC)) != MAGIC:
        f.close()
        raise FlightLogError(
            f"{path}: truncated MCAP file: it ends at byte offset {size} without the MCAP footer "
            "(the recording was interrupted or the copy is incomplete)"
        )
    f.seek(0)
    return f


def _scan(path: Path) -> _RawLog:
    """One pass over the file: schemas, raw messages per topic, attachments, metadata."""
    raw = _RawLog()
    by_channel: dict[int, _Bucket] = {}

    def add_channel(channel: Channel) -> None:
        if channel.id not in by_channel:
            bucket = raw.buckets.setdefault(channel.topic, _Bucket())
            bucket.channels.append(channel)
            by_channel[channel.id] = bucket

    def add_message(cid: int, log_time: int, data: bytes) -> None:
        bucket = by_channel.get(cid)
        if bucket is None:
            raise FlightLogError(f"{path}: corrupt MCAP file: a message on unknown channel {cid}")
        bucket.datas.append(data)
        bucket.times.append(log_time)

    with _open(path) as f:
        try:
            for record in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
                if isinstance(record, Chunk):
                    _split_chunk(path, record, raw.schemas, add_channel, by_channel)
                elif isinstance(record, Message):
                    add_message(record.channel_id, record.log_time, record.data)
                elif isinstance(record, Schema):
                    raw.schemas[record.id] = record
                elif isinstance(record, Channel):
                    add_channel(record)
                elif isinstance(record, Attachment):
                    raw.attachments.append(record)
                elif isinstance(record, Metadata) and record.name == METADATA_NAME:
                    raw.metadata.update(record.metadata)
        except _CORRUPT as exc:
            detail = "a record runs past the end of the file" if isinstance(exc, EndOfFile) else exc
            raise FlightLogError(
                f"{path}: corrupt MCAP file near byte offset {f.tell()}: {detail}"
            ) from exc
    return raw


def _split_chunk(path, chunk: Chunk, schemas, add_channel, by_channel) -> None:
    """Decompress a chunk and file its records (MCAP spec: opcode u8, length u64, body)."""
    if chunk.compression == "zstd":
        data = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise FlightLogError(f"{path}: unsupported MCAP chunk compression {chunk.compression!r}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise FlightLogError(f"{path}: corrupt MCAP file: a chunk fails its CRC check")
    end, offset = len(data), 0
    while offset < end:
        opcode, length = _RECORD.unpack_from(data, offset)
        body = offset + _RECORD.size
        offset = body + length
        if opcode == _OP_MESSAGE:
            cid, _, log_time = _MESSAGE.unpack_from(data, body)
            bucket = by_channel.get(cid)
            if bucket is None:
                raise FlightLogError(
                    f"{path}: corrupt MCAP file: a message on unknown channel {cid}"
                )
            bucket.datas.append(data[body + _MESSAGE_HEADER : offset])
            bucket.times.append(log_time)
        elif opcode == _OP_SCHEMA:
            schema = Schema.read(ReadDataStream(io.BytesIO(data[body:offset])))
            schemas[schema.id] = schema
        elif opcode == _OP_CHANNEL:
            add_channel(Channel.read(ReadDataStream(io.BytesIO(data[body:offset]))))
    if offset != end:
        raise FlightLogError(f"{path}: corrupt MCAP file: a chunk's last record is cut short")


def _counts(raw: _RawLog) -> dict[str, tuple[int, str]]:
    return {
        topic: (len(b.times), raw.schema_name(b.channels[0]))
        for topic, b in sorted(raw.buckets.items())
    }


def _describe(counts: dict[str, tuple[int, str]]) -> str:
    listed = [f"{t} ({n} x {s or 'no schema'})" for t, (n, s) in counts.items() if n]
    return ", ".join(listed) if listed else "no messages"


def _vehicle_toml(path: Path, raw: _RawLog) -> str | None:
    found = [a for a in raw.attachments if a.name == VEHICLE_ATTACHMENT]
    if not found:
        return None
    if len(found) > 1:
        raise FlightLogError(
            f"{path}: {len(found)} attachments named {VEHICLE_ATTACHMENT}; expected one"
        )
    try:
        return found[0].data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FlightLogError(
            f"{path}: attachment {VEHICLE_ATTACHMENT} is not UTF-8 text: {exc}"
        ) from None


def _check_schema(path: Path, topic: Topic, raw: _RawLog) -> None:
    for channel in raw.buckets[topic.name].channels:
        where = f"{path}: topic {topic.name}"
        schema = raw.schemas.get(channel.schema_id)
        if schema is None:
            raise FlightLogError(f"{where} has no schema; expected {topic.schema_name!r}")
        if schema.name != topic.schema_name:
            other = SCHEMA_NAMES.get(schema.name)
            hint = f" (the schema of {other.name})" if other else " (not a factorwind schema)"
            raise FlightLogError(
                f"{where} has schema {schema.name!r}{hint}; expected {topic.schema_name!r}"
            )
        if schema.encoding != SCHEMA_ENCODING:
            raise FlightLogError(
                f"{where}: schema encoding {schema.encoding!r}; expected {SCHEMA_ENCODING!r}"
            )
        if channel.message_encoding != MESSAGE_ENCODING:
            raise FlightLogError(
                f"{where}: message encoding {channel.message_encoding!r}; "
                f"expected {MESSAGE_ENCODING!r}"
            )


def _log_times(path: Path, topic: Topic, bucket: _Bucket) -> np.ndarray:
    """(N,) int64 log_time, checked strictly increasing in file order."""
    try:
        t_ns = np.array(bucket.times, dtype=np.int64)
    except OverflowError:
        raise FlightLogError(f"{path}: topic {topic.name}: log_time beyond 2^63 ns") from None
    steps = np.diff(t_ns)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        what = (
            "duplicate timestamp: the same" if steps[i - 1] == 0 else "time goes backwards: before"
        )
        raise FlightLogError(
            f"{path}: topic {topic.name}, sample {i}: {what} log_time as sample {i - 1} "
            f"({t_ns[i]} ns vs {t_ns[i - 1]} ns); a topic's samples must have strictly "
            "increasing log_time in file order"
        )
    return t_ns


def _gaps(path: Path, topic: str, t: np.ndarray) -> list[tuple[float, float]]:
    """Gaps in ``t`` (s): steps longer than GAP_FACTOR median periods and GAP_MIN_S."""
    if len(t) < 2:
        return []
    steps = np.diff(t)
    at = np.flatnonzero((steps > GAP_FACTOR * np.median(steps)) & (steps > GAP_MIN_S))
    gaps = [(float(t[i]), float(t[i + 1])) for i in at]
    if gaps:
        k = int(at[np.argmax(steps[at])])
        warnings.warn(
            f"{path}: topic {topic}: {len(gaps)} gap(s) in the data, the longest "
            f"{steps[k]:.3g} s from t = {t[k]:.3f} s; estimators treat a gap as missing data",
            FlightLogWarning,
            stacklevel=3,
        )
    return gaps


# ---------------------------------------------------------------- decoding


def _decode(where: str, topic: Topic, datas: list[bytes], flight: Flight) -> dict[str, np.ndarray]:
    """Decode and check a topic's messages -> field name -> (N, *shape) float64 array."""
    arrays = _decode_compact(datas)
    if arrays is None:
        arrays = _decode_json(where, topic, datas)
    known = {f.name for f in topic.fields}
    for name in arrays:
        if name not in known:
            raise FlightLogError(
                f"{where}, sample 0: unknown field {name!r} (fields: {', '.join(sorted(known))})"
            )
    rotors = None
    out = {}
    for f in topic.fields:
        values = arrays.get(f.name)
        if values is None:
            if f.required:
                raise FlightLogError(f"{where}, sample 0: required field {f.name!r} missing")
            continue
        if f.size is None:
            if rotors is None:
                rotors = _rotor_count(flight, values.shape[1])
            expected, why = rotors
        else:
            expected, why = f.size, ""
        if values.shape[1] != expected:
            raise FlightLogError(
                f"{where}, sample 0: field {f.name!r}: expected {expected} numbers{why}, "
                f"got {values.shape[1]}"
            )
        check_values(where, f.name, values)
        shape = (values.shape[1],) if f.size is None else f.shape
        out[f.name] = values.reshape((len(values), *shape))
    return out


def _rotor_count(flight: Flight, got: int) -> tuple[int, str]:
    """The rotor count a per-rotor field must have, and why."""
    try:
        vehicle = flight.vehicle
    except VehicleError:  # reported where the vehicle is used: --vehicle may replace the attachment
        vehicle = None
    if vehicle is None:
        return got, " (one per rotor, as in rotor_speed)"
    return vehicle.n_rotors, f" (one per rotor of the attached {VEHICLE_ATTACHMENT})"


_NUMBER_BYTES = b"0123456789+-.eE"


def _decode_compact(datas: list[bytes]) -> dict[str, np.ndarray] | None:
    """Fast path for messages in the compact layout the writer produces, else None.

    Applies when every message is ``{"a":[x,...],"b":[...]}`` with no
    whitespace and the keys, key order and array lengths of the first
    message.  Proof of that: deleting number characters from the joined
    messages leaves the first message's skeleton once per message; the keys
    differ in their other characters, and each key occurs exactly once per
    message.  The numbers are then parsed as CSV rows; a token that is not a
    number (``1e``, ``--1``) makes the parse fail, and the general JSON path
    reports it.  (The CSV parse also takes ``+1`` and ``.5``, which JSON does not.)
    """
    try:
        first = json.loads(datas[0])
    except ValueError:
        return None
    if not isinstance(first, dict) or not first:
        return None
    lengths = {}
    for name, value in first.items():
        if not isinstance(value, list) or not value:
            return None
        if not all(type(v) is float or type(v) is int for v in value):
            return None
        lengths[name] = len(value)
    keys = [json.dumps(name).encode() + b":" for name in lengths]
    if len({k.translate(None, _NUMBER_BYTES) for k in keys}) != len(keys):
        return None
    slots = [k + b"[" + b"," * (n - 1) + b"]" for k, n in zip(keys, lengths.values(), strict=True)]
    skeleton = (b"{" + b",".join(slots) + b"}").translate(None, _NUMBER_BYTES)
    joined = b"\n".join(datas)
    if joined.translate(None, _NUMBER_BYTES) != b"\n".join([skeleton] * len(datas)):
        return None
    if any(joined.count(k) != len(datas) for k in keys):
        return None
    for k in keys:
        joined = joined.replace(k, b"")
    try:
        values = np.loadtxt(
            io.BytesIO(joined.translate(None, b"{}[]")),
            delimiter=",",
            dtype=np.float64,
            comments=None,
            ndmin=2,
        )
    except ValueError:
        return None
    if values.shape != (len(datas), sum(lengths.values())):
        return None
    columns = np.cumsum([0, *lengths.values()])
    return {
        name: values[:, a:b] for name, a, b in zip(lengths, columns[:-1], columns[1:], strict=True)
    }


def _decode_json(where: str, topic: Topic, datas: list[bytes]) -> dict[str, np.ndarray]:
    """General path: any JSON layout; errors name the first bad sample."""
    try:
        messages = json.loads(b"[" + b",".join(datas) + b"]")
    except ValueError:
        messages = None
    if messages is None or len(messages) != len(datas):
        for i, data in enumerate(datas):
            try:
                json.loads(data)
            except ValueError as exc:
                raise FlightLogError(f"{where}, sample {i}: not valid JSON: {exc}") from None
        raise FlightLogError(f"{where}: messages are not one JSON value each")
    for i, message in enumerate(messages):
        if type(message) is not dict:
            raise FlightLogError(
                f"{where}, sample {i}: expected a JSON object, got {_short(message)}"
            )
    known = {f.name for f in topic.fields}
    names = set().union(*messages)
    for name in names - known - {FRAME_ID}:
        i = next(i for i, m in enumerate(messages) if name in m)
        raise FlightLogError(
            f"{where}, sample {i}: unknown field {name!r} (fields: {', '.join(sorted(known))})"
        )
    if FRAME_ID in names:
        for i, m in enumerate(messages):
            if FRAME_ID in m and type(m[FRAME_ID]) is not str:
                raise FlightLogError(f"{where}, sample {i}: field 'frame_id' must be a string")
    arrays = {}
    for f in topic.fields:
        if f.name not in names:
            continue
        try:
            values = [m[f.name] for m in messages]
        except KeyError:
            i = next(i for i, m in enumerate(messages) if f.name not in m)
            what = "required field" if f.required else "field (present in other samples)"
            raise FlightLogError(f"{where}, sample {i}: {what} {f.name!r} missing") from None
        arrays[f.name] = _number_rows(where, f.name, values, f.size)
    return arrays


def _number_rows(where: str, name: str, values: list, size: int | None) -> np.ndarray:
    """(N, k) float64 from N JSON arrays of k numbers (k = size, or the first sample's length)."""
    try:
        rows = np.array(values)
    except (ValueError, TypeError, OverflowError):
        rows = None
    if rows is not None and rows.dtype.kind in "iuf" and rows.ndim == 2 and rows.shape[1] > 0:
        return rows.astype(np.float64)
    expected = size if size is not None else len(values[0]) if isinstance(values[0], list) else 0
    for i, v in enumerate(values):
        numbers = isinstance(v, list) and all(type(x) in (int, float) for x in v)
        if not numbers or not v or len(v) != expected:
            raise FlightLogError(
                f"{where}, sample {i}: field {name!r}: expected an array of "
                f"{expected or 'one or more'} numbers{'' if size else ' (as in sample 0)'}, "
                f"got {_short(v)}"
            )
    raise FlightLogError(f"{where}: field {name!r}: numbers out of range")


def _short(value: object) -> str:
    text = json.dumps(value)
    return text if len(text) <= 80 else text[:77] + "..."
