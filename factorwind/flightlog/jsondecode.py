"""Decode one topic's JSON messages (flight-log encoding ``json``) into arrays, in bulk.

:func:`decode_json_topic` takes a topic's payloads joined as
``b"\\nmsg\\nmsg..."`` (what :class:`~factorwind.flightlog.records.Piece`
holds) and returns field name -> (N, k) float64.  The compact layout the
writer produces (no whitespace, the keys and array lengths of the first
message in every message) is checked with a few whole-buffer byte operations
and its numbers parsed at once by ``msgspec`` (strict JSON numbers, correctly
rounded: bit-identical to Python's ``json``); any other layout goes through
``json.loads`` with errors naming the first bad sample.
"""

from __future__ import annotations

import json

import msgspec
import numpy as np

from factorwind.errors import FlightLogError
from factorwind.flightlog.schema import FRAME_ID, Topic

_NUMBER_BYTES = b"0123456789+-.eE"
_FLOATS = msgspec.json.Decoder(list[float])


def decode_json_topic(
    where: str, topic: Topic, joined: bytes, lengths: np.ndarray, first: int = 0
) -> dict[str, np.ndarray]:
    """Field name -> (N, k) float64 of N messages ``joined`` as b"\\nmsg\\nmsg..." (``lengths`` (N,) each).

    ``first`` is the sample index of the first message in its topic (for error messages).
    """
    arrays = _decode_compact(joined, len(lengths))
    if arrays is None:
        arrays = _decode_general(where, topic, split(joined, lengths), first)
    return arrays


def split(joined: bytes, lengths: np.ndarray) -> list[bytes]:
    """The N payloads of b"\\nmsg\\nmsg..." as a list."""
    ends = np.cumsum(lengths + 1)
    return [joined[e - n : e] for e, n in zip(ends.tolist(), lengths.tolist(), strict=True)]


def _decode_compact(joined: bytes, n: int) -> dict[str, np.ndarray] | None:
    """Fast path for messages in the compact layout the writer produces, else None.

    Applies when every message is ``{"a":[x,...],"b":[...]}`` with no
    whitespace and the keys, key order and array lengths of the first
    message.  Proof of that: deleting number characters from the joined
    messages leaves the first message's skeleton once per message; the keys
    differ in their other characters, and each key occurs exactly once per
    message.  The numbers left are then one JSON array for ``msgspec``; a
    token that is not a JSON number (``1e``, ``--1``, ``+1``) makes it fail
    and the general path reports the sample.
    """
    end = joined.find(b"\n", 1)
    first_text = joined[1 : end if end > 0 else len(joined)]
    try:
        head = json.loads(first_text)
    except ValueError:
        return None
    if not isinstance(head, dict) or not head:
        return None
    lengths = {}
    for name, value in head.items():
        if not isinstance(value, list) or not value:
            return None
        if not all(type(v) is float or type(v) is int for v in value):
            return None
        lengths[name] = len(value)
    keys = [json.dumps(name).encode() + b":" for name in lengths]
    if len({k.translate(None, _NUMBER_BYTES) for k in keys}) != len(keys):
        return None
    slots = [k + b"[" + b"," * (m - 1) + b"]" for k, m in zip(keys, lengths.values(), strict=True)]
    skeleton = b"\n{" + b",".join(slots) + b"}"
    if joined.translate(None, _NUMBER_BYTES) != skeleton.translate(None, _NUMBER_BYTES) * n:
        return None
    if any(joined.count(k) != n for k in keys):
        return None
    try:
        values = np.array(_FLOATS.decode(_numbers_only(joined, keys)), dtype=np.float64)
    except msgspec.DecodeError:
        return None
    width = sum(lengths.values())
    if values.shape != (n * width,):
        return None
    values = values.reshape(n, width)
    columns = np.cumsum([0, *lengths.values()])
    return {name: values[:, a:b] for name, a, b in zip(lengths, columns[:-1], columns[1:], strict=True)}


def _numbers_only(joined: bytes, keys: list[bytes]) -> bytes:
    """``[x,y,...]``: the numbers of messages already checked to be in the compact layout, in order."""
    for k in keys:
        joined = joined.replace(k, b"")
    return b"[" + joined.translate(None, b"{}[]").replace(b"\n", b",")[1:] + b"]"


def _decode_general(where: str, topic: Topic, datas: list[bytes], first: int) -> dict[str, np.ndarray]:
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
                raise FlightLogError(f"{where}, sample {first + i}: not valid JSON: {exc}") from None
        raise FlightLogError(f"{where}: messages are not one JSON value each")
    for i, message in enumerate(messages):
        if type(message) is not dict:
            raise FlightLogError(f"{where}, sample {first + i}: expected a JSON object, got {_short(message)}")
    known = {f.name for f in topic.fields}
    names = set().union(*messages)
    for name in names - known - set(topic.labels) - {FRAME_ID}:
        i = next(i for i, m in enumerate(messages) if name in m)
        fields = ", ".join(sorted(known))
        raise FlightLogError(f"{where}, sample {first + i}: unknown field {name!r} (fields: {fields})")
    if FRAME_ID in names:
        for i, m in enumerate(messages):
            if FRAME_ID in m and type(m[FRAME_ID]) is not str:
                raise FlightLogError(f"{where}, sample {first + i}: field 'frame_id' must be a string")
    arrays = {}
    for f in topic.fields:
        if f.name not in names:
            continue
        try:
            values = [m[f.name] for m in messages]
        except KeyError:
            i = next(i for i, m in enumerate(messages) if f.name not in m)
            what = "required field" if f.required else "field (present in other samples)"
            raise FlightLogError(f"{where}, sample {first + i}: {what} {f.name!r} missing") from None
        arrays[f.name] = _number_rows(where, f.name, values, f.size, first)
    for name in set(topic.labels) & names:
        arrays[name] = label_rows(where, name, [m.get(name, []) for m in messages], first)
    return arrays


def no_labels(n: int) -> np.ndarray:
    """(n,) object array of empty tuples: a label field for n messages that hold none."""
    out = np.empty(n, dtype=object)
    out[:] = [()] * n
    return out


def label_rows(where: str, name: str, values: list, first: int = 0) -> np.ndarray:
    """(N,) object array of tuples of strings from N JSON arrays of strings (a label field such as ``flags``)."""
    out = np.empty(len(values), dtype=object)
    for i, v in enumerate(values):
        if not isinstance(v, list | tuple) or not all(type(x) is str for x in v):
            raise FlightLogError(f"{where}, sample {first + i}: field {name!r}: expected an array of strings, "
                                 f"got {_short(v)}")
        out[i] = tuple(v)
    return out


def _number_rows(where: str, name: str, values: list, size: int | None, first: int) -> np.ndarray:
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
                f"{where}, sample {first + i}: field {name!r}: expected an array of "
                f"{expected or 'one or more'} numbers{'' if size else ' (as in sample 0)'}, "
                f"got {_short(v)}"
            )
    raise FlightLogError(f"{where}: field {name!r}: numbers out of range")


def _short(value: object) -> str:
    text = json.dumps(value)
    return text if len(text) <= 80 else text[:77] + "..."
