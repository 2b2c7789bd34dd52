"""The MCAP record layer of the flight-log reader: locate every message without a Python call per message.

An MCAP file (https://mcap.dev/spec) is a sequence of records (opcode u8,
length u64, body).  Messages usually live in compressed Chunk records, each
followed by one MessageIndex record per channel that lists the (log_time,
offset) of that channel's messages inside the chunk.  :func:`scan_records`
walks the top-level records one file read at a time; for every chunk it uses
the message indexes to find the messages with numpy (checking each indexed
record's opcode, channel and log_time, and walking in Python only the bytes
the indexes do not cover, such as Schema and Channel records).  A chunk whose
indexes are missing or do not match is walked record by record instead, so
the result never depends on trusting an index.

The messages of one channel in one chunk come out as a :class:`Piece`: their
times and their payloads concatenated, each payload preceded by one
separator byte, which is what both decoders want (a JSON decoder splits on a
newline there, a fixed-length binary decoder reshapes to (N, 1 + L)).
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import lz4.frame
import numpy as np
import zstandard
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Metadata, Schema
from mcap.stream_reader import ReadDataStream
from numpy.lib.stride_tricks import sliding_window_view

from factorwind.errors import FlightLogError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_ATTACHMENT, OP_METADATA, OP_DATA_END = 0x06, 0x07, 0x09, 0x0C, 0x0F

_RECORD = struct.Struct("<BQ")  # opcode, body length
_MESSAGE = struct.Struct("<HIQ")  # channel id, sequence, log_time (publish_time follows)
_MESSAGE_HEADER = 2 + 4 + 8 + 8  # bytes of a Message body before its data
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, uncompressed crc, compression length
_SEPARATOR = 0x0A  # b"\n": the byte written before each payload of a Piece
CORRUPT = (McapError, ValueError, struct.error, EOFError, IndexError, RuntimeError, zstandard.ZstdError)


@dataclass
class Piece:
    """The messages of one channel from one chunk (or from the data section), in file order.

    ``times`` (N,) int64 log_time in ns; ``data`` the payloads concatenated,
    each preceded by one separator byte (``b"\\n"``); ``lengths`` (N,) int64
    payload lengths (without the separator).
    """

    times: np.ndarray
    data: np.ndarray
    lengths: np.ndarray

    def __len__(self) -> int:
        return len(self.times)


@dataclass
class Scan:
    """What :func:`scan_records` found besides the messages."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    """channel id -> messages seen (of every channel, wanted or not)."""
    first_ns: dict[int, int] = field(default_factory=dict)
    """channel id -> log_time of its first message in file order."""


def open_mcap(path: Path) -> BinaryIO:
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
    f.seek(len(MAGIC))
    return f


def scan_records(
    path: Path,
    f: BinaryIO,
    scan: Scan,
    key_of: Callable[[Channel], str | None],
) -> Iterator[tuple[str, Piece]]:
    """Walk the data section of an open MCAP file; yield (key, Piece) for the channels with a key.

    ``key_of(channel)`` (asked once per channel) names the group a channel's
    messages go to (its topic, say), or None to skip them; the messages of
    several channels with one key stay in file order.  Schemas, channels,
    attachments, metadata, per-channel message counts and first log_times go
    into ``scan`` as they are met.  Pieces come in file order, one per key per
    chunk.  Raises FlightLogError naming the byte offset when the file is damaged.
    """
    keys: dict[int, str | None] = {}

    def key(cid: int) -> str | None:
        if cid not in keys:
            channel = scan.channels.get(cid)
            if channel is None:
                raise FlightLogError(f"{path}: corrupt MCAP file: a message on unknown channel {cid}")
            keys[cid] = key_of(channel)
        return keys[cid]

    loose: list[tuple[str, int, bytes]] = []  # messages outside chunks: (key, log_time, data)
    chunk: tuple[bytes, int] | None = None  # decompressed records and the chunk's file offset
    indexes: dict[int, bytes] = {}
    offset = f.tell()
    try:
        while True:
            head = f.read(_RECORD.size)
            if not head:
                break
            if len(head) < _RECORD.size:
                raise FlightLogError(f"{path}: corrupt MCAP file near byte offset {offset}: a record is cut short")
            opcode, length = _RECORD.unpack(head)
            if opcode == OP_MESSAGE_INDEX and chunk is not None:
                body = _read_body(path, f, offset, length)
                (cid,) = struct.unpack_from("<H", body)
                indexes[cid] = body
                offset += _RECORD.size + length
                continue
            if chunk is not None:
                yield from _chunk_pieces(path, chunk, indexes, scan, key)
                chunk, indexes = None, {}
            if opcode in (OP_DATA_END, OP_FOOTER):
                break
            if opcode == 0:
                raise FlightLogError(f"{path}: corrupt MCAP file near byte offset {offset}: opcode 0 is not a record")
            body = _read_body(path, f, offset, length)
            if opcode == OP_CHUNK:
                chunk = (_decompress(path, offset, body), offset)
            elif opcode == OP_MESSAGE:
                cid, _, log_time = _MESSAGE.unpack_from(body)
                scan.counts[cid] = scan.counts.get(cid, 0) + 1
                scan.first_ns.setdefault(cid, log_time)
                if (name := key(cid)) is not None:
                    loose.append((name, log_time, body[_MESSAGE_HEADER:]))
            else:
                _other_record(path, offset, opcode, body, scan)
            offset += _RECORD.size + length
        if chunk is not None:
            yield from _chunk_pieces(path, chunk, indexes, scan, key)
    except CORRUPT as exc:
        raise FlightLogError(f"{path}: corrupt MCAP file near byte offset {offset}: {exc}") from exc
    for name in dict.fromkeys(k for k, _, _ in loose):
        mine = [(t, d) for k, t, d in loose if k == name]
        lengths = np.array([len(d) for _, d in mine], dtype=np.int64)
        data = np.frombuffer(b"".join(b"\n" + d for _, d in mine), dtype=np.uint8)
        yield name, Piece(np.array([t for t, _ in mine], dtype=np.uint64).astype(np.int64), data, lengths)


def _read_body(path: Path, f: BinaryIO, offset: int, length: int) -> bytes:
    body = f.read(length)
    if len(body) != length:
        raise FlightLogError(
            f"{path}: corrupt MCAP file near byte offset {offset}: a record runs past the end of the file"
        )
    return body


def _decompress(path: Path, offset: int, body: bytes) -> bytes:
    """The records of a Chunk body, decompressed and checked against the chunk's CRC."""
    _, _, size, crc, n = _CHUNK_HEAD.unpack_from(body)
    compression = body[_CHUNK_HEAD.size : _CHUNK_HEAD.size + n].decode()
    at = _CHUNK_HEAD.size + n
    (records_length,) = struct.unpack_from("<Q", body, at)
    records = body[at + 8 : at + 8 + records_length]
    if len(records) != records_length:
        raise FlightLogError(f"{path}: corrupt MCAP file near byte offset {offset}: a chunk is cut short")
    if compression == "zstd":
        data = zstandard.decompress(records, max_output_size=size)
    elif compression == "lz4":
        data = lz4.frame.decompress(records)
    elif compression == "":
        data = records
    else:
        raise FlightLogError(f"{path}: unsupported MCAP chunk compression {compression!r}")
    if len(data) != size or (crc and zlib.crc32(data) != crc):
        raise FlightLogError(f"{path}: corrupt MCAP file near byte offset {offset}: a chunk fails its CRC check")
    return data


def _other_record(path: Path, offset: int, opcode: int, body: bytes, scan: Scan) -> None:
    """Schema, Channel, Attachment and Metadata records; any other record is skipped."""
    if opcode == OP_SCHEMA:
        schema = Schema.read(ReadDataStream(io.BytesIO(body)))
        scan.schemas[schema.id] = schema
    elif opcode == OP_CHANNEL:
        channel = Channel.read(ReadDataStream(io.BytesIO(body)))
        scan.channels.setdefault(channel.id, channel)
    elif opcode == OP_ATTACHMENT:
        (crc,) = struct.unpack_from("<I", body, len(body) - 4)
        if crc and zlib.crc32(body[:-4]) != crc:
            raise FlightLogError(f"{path}: corrupt MCAP file near byte offset {offset}: an attachment fails its CRC")
        scan.attachments.append(Attachment.read(ReadDataStream(io.BytesIO(body))))
    elif opcode == OP_METADATA:
        record = Metadata.read(ReadDataStream(io.BytesIO(body)))
        scan.metadata.setdefault(record.name, {}).update(record.metadata)


def _chunk_pieces(path, chunk, indexes, scan, key) -> Iterator[tuple[str, Piece]]:
    data, offset = chunk
    located = _located_by_index(path, offset, data, indexes, scan)
    if located is None:
        located = _located_by_walk(path, offset, data, scan)
    cids, times, starts, ends = located
    groups: dict[str, list[int]] = {}
    for cid in np.unique(cids).tolist():
        mine = cids == cid
        scan.counts[cid] = scan.counts.get(cid, 0) + int(mine.sum())
        scan.first_ns.setdefault(cid, int(times[np.argmax(mine)]))
        if (name := key(cid)) is not None:
            groups.setdefault(name, []).append(cid)
    buffer = np.frombuffer(data, dtype=np.uint8)
    for name, members in groups.items():
        mine = cids == members[0] if len(members) == 1 else np.isin(cids, members)
        s, e = starts[mine], ends[mine]
        lengths = e - s
        if len(lengths) and (lengths == lengths[0]).all():
            # equal lengths (a binary encoding): one gather of the payloads and the byte before each
            gathered = sliding_window_view(buffer, int(lengths[0]) + 1)[s - 1]  # a row copy per message
            gathered[:, 0] = _SEPARATOR
            joined = gathered.reshape(-1)
        else:  # one slice per message is cheaper than a numpy gather of every byte (measured)
            text = b"\n" + b"\n".join([data[a:b] for a, b in zip(s.tolist(), e.tolist(), strict=True)])
            joined = np.frombuffer(text, dtype=np.uint8)
        yield name, Piece(times[mine], joined, lengths)


def _located_by_walk(path, offset, data: bytes, scan: Scan):
    """Every message record of a chunk by walking it: (channel ids, times, payload starts, payload ends)."""
    cids, times, starts, ends = [], [], [], []
    at, end = 0, len(data)
    unpack, message = _RECORD.unpack_from, _MESSAGE.unpack_from
    while at < end:
        opcode, length = unpack(data, at)
        body = at + _RECORD.size
        at = body + length
        if opcode == OP_MESSAGE:
            cid, _, log_time = message(data, body)
            cids.append(cid)
            times.append(log_time)
            starts.append(body + _MESSAGE_HEADER)
            ends.append(at)
        else:
            _other_record(path, offset, opcode, data[body:at], scan)
    if at != end:
        raise FlightLogError(f"{path}: corrupt MCAP file near byte offset {offset}: a chunk's last record is cut short")
    return (
        np.array(cids, dtype=np.int64),
        np.array(times, dtype=np.uint64).astype(np.int64),
        np.array(starts, dtype=np.int64),
        np.array(ends, dtype=np.int64),
    )


def _located_by_index(path, offset, data: bytes, indexes: dict[int, bytes], scan: Scan):
    """Like :func:`_located_by_walk` but from the message indexes, or None when they do not cover the chunk."""
    if not indexes:
        return None
    tables, owners = [], []
    for cid, body in indexes.items():
        (n,) = struct.unpack_from("<I", body, 2)
        if n % 16 or len(body) < 6 + n:
            return None
        table = np.frombuffer(body, dtype="<u8", count=n // 8, offset=6).reshape(-1, 2)
        tables.append(table)
        owners.append(np.full(len(table), cid, dtype=np.int64))
    table = np.concatenate(tables)
    cids = np.concatenate(owners)
    if not len(table):
        return None
    order = np.argsort(table[:, 1], kind="stable")
    table, cids = table[order], cids[order]
    at = table[:, 1].astype(np.int64)
    buffer = np.frombuffer(data, dtype=np.uint8)
    header = _RECORD.size + _MESSAGE_HEADER
    if at[0] < 0 or at[-1] + header > len(data) or (np.diff(at) < header).any():
        return None
    head = sliding_window_view(buffer, header)[at]  # per message: opcode, length, channel, sequence, log_time
    if (head[:, 0] != OP_MESSAGE).any():
        return None
    ends = at + _RECORD.size + np.ascontiguousarray(head[:, 1:9]).view("<u8")[:, 0].astype(np.int64)
    if (ends[:-1] > at[1:]).any() or ends[-1] > len(data) or (ends < at + header).any():
        return None
    if (np.ascontiguousarray(head[:, 9:11]).view("<u2")[:, 0] != cids).any():
        return None
    times = np.ascontiguousarray(head[:, 15:23]).view("<u8")[:, 0]
    if (times != table[:, 0]).any():
        return None
    # the bytes no index covers must hold no message: walk them (Schema and Channel records)
    gap_starts = np.concatenate([[0], ends])
    gap_ends = np.concatenate([at, [len(data)]])
    for a, b in zip(gap_starts[gap_starts < gap_ends].tolist(), gap_ends[gap_starts < gap_ends].tolist(), strict=True):
        while a < b:
            opcode, length = _RECORD.unpack_from(data, a)
            body = a + _RECORD.size
            if opcode == OP_MESSAGE or body + length > b:
                return None
            _other_record(path, offset, opcode, data[body : body + length], scan)
            a = body + length
    return cids, times.astype(np.int64), at + header, ends
