"""The compact encoding of the high-rate topics: protobuf messages of packed doubles.

Each of ``/imu``, ``/pose`` and ``/esc`` may be written as protobuf (channel
``message_encoding = "protobuf"``, schema ``encoding = "protobuf"``, the
schema data a binary ``FileDescriptorSet``), which Foxglove decodes and plots
with no plug-in.  The messages are proto3 with one ``repeated double`` per
field of :data:`~factorwind.flightlog.schema.TOPICS`, numbered in table order
from 1::

    syntax = "proto3";
    package factorwind;
    message Imu { repeated double accel = 1; repeated double gyro = 2; }

Packed repeated doubles are 8 raw little-endian bytes each, so a message is
``tag, byte count, doubles`` per field: a round trip is bit-exact and, since
every message of a topic in a file has the same fields and lengths, a whole
topic is encoded and decoded as one (N, L) byte array.  Messages in any other
valid protobuf layout (fields out of order, unpacked doubles) take a slower
general path; the ``.proto`` text of each message ships in
``factorwind/schemas/`` (generated from TOPICS, like the JSON Schemas).
"""

from __future__ import annotations

import struct

import numpy as np

from factorwind.errors import FlightLogError
from factorwind.flightlog.schema import SCHEMA_DIR, Topic

ENCODING = "protobuf"
"""Both the channel's message encoding and its schema encoding."""
PACKAGE = "factorwind"
COMPACT_TOPICS = ("/imu", "/pose", "/esc")
"""The topics the compact encoding applies to; the others are always JSON."""

_LEN, _I64 = 2, 1  # wire types: length-delimited, 64-bit
_LABEL_REPEATED, _TYPE_DOUBLE = 3, 1


def message_name(topic: Topic) -> str:
    """``Imu`` for ``factorwind.Imu``."""
    return topic.schema_name.removeprefix(PACKAGE + ".")


def proto_text(topic: Topic) -> str:
    """The ``.proto`` file of a topic's message, with the fields' frames and units as comments."""
    lines = [
        'syntax = "proto3";',
        "",
        f"package {PACKAGE};",
        "",
        f"// {topic.description}",
        f"message {message_name(topic)} {{",
    ]
    for number, f in enumerate(topic.fields, start=1):
        optional = "" if f.required else " (optional: in every message of a topic or in none)"
        lines.append(f"  // {f.description}; {f.unit}{optional}")
        lines.append(f"  repeated double {f.name} = {number};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def write_proto_files(topics: list[Topic], folder=SCHEMA_DIR) -> list:
    """Write ``<schema name>.proto`` per topic into ``folder``; returns the paths."""
    paths = []
    for topic in topics:
        path = folder / f"{topic.schema_name}.proto"
        path.write_text(proto_text(topic))
        paths.append(path)
    return paths


# ---------------------------------------------------------------- descriptors


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        low, value = value & 0x7F, value >> 7
        out.append(low | (0x80 if value else 0))
        if not value:
            return bytes(out)


def _key(number: int, wire: int) -> bytes:
    return _varint(number << 3 | wire)


def _bytes_field(number: int, payload: bytes) -> bytes:
    return _key(number, _LEN) + _varint(len(payload)) + payload


def _int_field(number: int, value: int) -> bytes:
    return _key(number, 0) + _varint(value)


def _json_name(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(part[:1].upper() + part[1:] for part in rest)


def file_descriptor_set(topic: Topic) -> bytes:
    """The schema data of a protobuf channel: a serialized ``google.protobuf.FileDescriptorSet``.

    Written by hand (the format is small and stable) so that writing and
    reading need no protobuf library.
    """
    fields = b""
    for number, f in enumerate(topic.fields, start=1):
        fields += _bytes_field(
            2,  # DescriptorProto.field
            _bytes_field(1, f.name.encode())  # FieldDescriptorProto.name
            + _int_field(3, number)  # .number
            + _int_field(4, _LABEL_REPEATED)  # .label
            + _int_field(5, _TYPE_DOUBLE)  # .type
            + _bytes_field(10, _json_name(f.name).encode()),  # .json_name
        )
    message = _bytes_field(1, message_name(topic).encode()) + fields
    file = (
        _bytes_field(1, f"{topic.schema_name}.proto".encode())  # FileDescriptorProto.name
        + _bytes_field(2, PACKAGE.encode())  # .package
        + _bytes_field(4, message)  # .message_type
        + _bytes_field(12, b"proto3")  # .syntax
    )
    return _bytes_field(1, file)  # FileDescriptorSet.file


# ---------------------------------------------------------------- encoding


def encode(topic: Topic, columns: dict[str, np.ndarray], n: int) -> list[bytes]:
    """N messages from field name -> (N, k) float64 (the fields present): tag, byte count, k doubles each."""
    if not n:
        return []
    parts = []
    for number, f in enumerate(topic.fields, start=1):
        rows = columns.get(f.name)
        if rows is None:
            continue
        head = np.frombuffer(_key(number, _LEN) + _varint(8 * rows.shape[1]), dtype=np.uint8)
        parts.append(np.broadcast_to(head, (n, len(head))))
        parts.append(np.ascontiguousarray(rows, dtype="<f8").view(np.uint8).reshape(n, -1))
    table = np.concatenate(parts, axis=1)
    width = table.shape[1]
    data = table.tobytes()
    return [data[i : i + width] for i in range(0, len(data), width)]


# ---------------------------------------------------------------- decoding


def decode_protobuf_topic(
    where: str, topic: Topic, joined: np.ndarray, lengths: np.ndarray, first: int = 0
) -> dict[str, np.ndarray]:
    """Field name -> (N, k) float64 of N messages (``joined``: each payload after one separator byte)."""
    n = len(lengths)
    if n and (lengths == lengths[0]).all():
        table = joined.reshape(n, int(lengths[0]) + 1)[:, 1:]
        arrays = _decode_fixed(where, topic, table, first)
        if arrays is not None:
            return arrays
    return _decode_general(where, topic, joined.tobytes(), lengths, first)


def _decode_fixed(where: str, topic: Topic, table: np.ndarray, first: int) -> dict[str, np.ndarray] | None:
    """Fast path: every row has the first row's layout of packed fields (checked), else None."""
    layout = []  # (field, header start, header end, count)
    at, end = 0, table.shape[1]
    row = table[0].tobytes()
    by_number = dict(enumerate(topic.fields, start=1))
    while at < end:
        try:
            key, body = _read_varint(row, at)
            size, body = _read_varint(row, body)
        except IndexError:
            return None
        field = by_number.get(key >> 3)
        if key & 7 != _LEN or field is None or size % 8 or not size or body + size > end:
            return None
        if any(f is field for f, *_ in layout):
            return None
        layout.append((field, at, body, size // 8))
        at = body + size
    headers = np.concatenate([np.arange(a, b) for _, a, b, _ in layout]) if layout else np.arange(0)
    if (table[:, headers] != table[0, headers]).any():
        return None
    arrays = {}
    for f, _, body, count in layout:
        values = np.ascontiguousarray(table[:, body : body + 8 * count]).view("<f8")
        arrays[f.name] = values.astype(np.float64)
    return arrays


def _read_varint(data: bytes, at: int) -> tuple[int, int]:
    value, shift = 0, 0
    while True:
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, at
        shift += 7
        if shift > 63:
            raise IndexError("varint too long")


def _decode_general(where: str, topic: Topic, joined: bytes, lengths: np.ndarray, first: int) -> dict[str, np.ndarray]:
    """Any valid layout of the message (fields in any order, packed or not); errors name the sample."""
    by_number = dict(enumerate(topic.fields, start=1))
    messages = []
    ends = np.cumsum(lengths + 1).tolist()
    for i, (e, size) in enumerate(zip(ends, lengths.tolist(), strict=True)):
        data, at, values = joined[e - size : e], 0, {}
        try:
            while at < size:
                key, at = _read_varint(data, at)
                field = by_number.get(key >> 3)
                if field is None:
                    raise FlightLogError(
                        f"{where}, sample {first + i}: unknown protobuf field number {key >> 3} "
                        f"(fields: {', '.join(f'{f.name} = {k}' for k, f in by_number.items())})"
                    )
                if key & 7 == _LEN:
                    count, at = _read_varint(data, at)
                    if count % 8 or at + count > size:
                        raise IndexError
                    chunk = struct.unpack_from(f"<{count // 8}d", data, at)
                    at += count
                elif key & 7 == _I64:
                    chunk = struct.unpack_from("<d", data, at)
                    at += 8
                else:
                    raise FlightLogError(
                        f"{where}, sample {first + i}: field {field.name!r}: expected repeated double "
                        f"(protobuf wire type 1 or 2), got wire type {key & 7}"
                    )
                values.setdefault(field.name, []).extend(chunk)
        except (IndexError, struct.error):
            raise FlightLogError(f"{where}, sample {first + i}: not a valid protobuf message") from None
        messages.append(values)
    arrays = {}
    for f in topic.fields:
        present = [f.name in m for m in messages]
        if not any(present):
            continue
        if not all(present):
            i = present.index(False)
            what = "required field" if f.required else "field (present in other samples)"
            raise FlightLogError(f"{where}, sample {first + i}: {what} {f.name!r} missing")
        rows = [m[f.name] for m in messages]
        expected = f.size if f.size is not None else len(rows[0])
        for i, r in enumerate(rows):
            if len(r) != expected:
                raise FlightLogError(
                    f"{where}, sample {first + i}: field {f.name!r}: expected {expected} numbers"
                    f"{'' if f.size else ' (as in sample 0)'}, got {len(r)}"
                )
        arrays[f.name] = np.array(rows, dtype=np.float64).reshape(len(rows), expected)
    return arrays
