"""A cheaper decode of the MAVLink messages the live path uses, for whole frames in UDP datagrams.

pymavlink's parser costs ~30 µs a message (byte-wise framing, a message object with its header, field
scaling hooks); at 10× replay speed that is ~0.26 s of CPU a second for the ~870 messages of a flight second.
:class:`FrameDecoder` handles the common case itself: an unsigned MAVLink 2 frame of one of the types the
:class:`~factorwind.live.receiver.Assembler` reads (:data:`~factorwind.live.receiver.USED`), CRC-checked with
the dialect's ``crc_extra`` (the same C CRC pymavlink uses when ``fastcrc`` is installed), unpacked with the
dialect's own ``struct`` layout (zero-padded as MAVLink 2 truncates trailing zeros), and returned as a light
read-only message (a named tuple with pymavlink's ``get_type`` / ``get_srcSystem`` / ``get_srcComponent`` /
``get_seq``; array fields are lists, strings have their NULs stripped, as pymavlink gives them).  Every other
frame (MAVLink 1, signed, another type, a bad CRC or length, or bytes that are not a frame) goes to
pymavlink's parser unchanged, so what comes out is what pymavlink alone would give.
"""

from __future__ import annotations

import struct
from collections import namedtuple
from operator import itemgetter
from typing import Any

from factorwind.live.receiver import USED

MAGIC_V2 = 0xFD
HEADER = 10  # bytes of a MAVLink 2 header, magic included
SIGNED = 0x01  # incompat flag: a 13-byte signature follows the CRC
_CRC = struct.Struct("<H")

try:
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - fastcrc comes with pymavlink's recommended install
    _mcrf4xx = None


class _Light:
    """Methods the live path calls on a pymavlink message."""

    __slots__ = ()
    _type = ""

    def get_type(self) -> str:
        return self._type

    def get_srcSystem(self) -> int:  # noqa: N802 - pymavlink's name
        return self[0]  # type: ignore[index]

    def get_srcComponent(self) -> int:  # noqa: N802
        return self[1]  # type: ignore[index]

    def get_seq(self) -> int:
        return self[2]  # type: ignore[index]


class _Layout:
    """How one message type's payload becomes its fields (field order, arrays grouped, strings stripped)."""

    def __init__(self, msgtype: Any) -> None:
        self.name: str = msgtype.msgname
        self.crc_extra = bytes([msgtype.crc_extra])
        self.unpacker: struct.Struct = msgtype.unpacker
        lengths, orders = list(msgtype.lengths), list(msgtype.orders)
        tips = [sum(lengths[:o]) for o in orders]
        self.arrays = any(lengths[o] > 1 for o in orders)
        self.spans = [(tip, lengths[o]) for tip, o in zip(tips, orders, strict=True)]
        self.pick = itemgetter(*tips) if len(tips) > 1 else (lambda t, i=tips[0]: (t[i],))
        self.strings = any("char" in ft for ft in msgtype.fieldtypes)
        base = namedtuple(self.name, ["mav_src_system", "mav_src_component", "mav_seq", *msgtype.fieldnames])
        self.cls = type(self.name, (_Light, base), {"__slots__": (), "_type": self.name})
        self.make = self.cls._make

    def fields(self, t: tuple) -> tuple:
        if self.arrays:
            out = tuple(t[tip] if n == 1 or isinstance(t[tip], bytes) else list(t[tip:tip + n])
                        for tip, n in self.spans)
        else:
            out = self.pick(t)
        if self.strings:
            out = tuple(v.rstrip(b"\x00") if isinstance(v, bytes) else v for v in out)
        return out


class FrameDecoder:
    """Decodes a datagram's frames: the used types itself, anything else through ``mav`` (pymavlink's
    ``MAVLink`` object of the connection, whose ``parse_buffer`` it calls)."""

    def __init__(self, dialect: Any, used: tuple[str, ...] = USED) -> None:
        self.layouts: dict[int, _Layout] = {}
        if _mcrf4xx is None:
            return  # pymavlink's pure-Python CRC would be no faster here: everything goes to pymavlink
        wanted = set(used)
        for msgid, msgtype in dialect.mavlink_map.items():
            if getattr(msgtype, "msgname", None) in wanted:
                try:
                    self.layouts[msgid] = _Layout(msgtype)
                except (TypeError, ValueError):  # a field name a named tuple cannot take: pymavlink's then
                    continue
        self.fast = 0  # frames decoded here
        self.passed = 0  # datagrams (or their rest) handed to pymavlink

    def parse(self, data: bytes, mav: Any) -> list:
        """The messages of one datagram ``data``, in order."""
        out: list = []
        pos, n, layouts = 0, len(data), self.layouts
        while pos < n:
            if data[pos] != MAGIC_V2 or n - pos < HEADER + 2:
                break
            mlen, flags = data[pos + 1], data[pos + 2]
            end = pos + HEADER + mlen
            layout = layouts.get(data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16)
            if end + 2 > n:
                break
            if layout is None or flags & SIGNED:  # a whole frame of another type (or signed): pymavlink's
                frame_end = end + 2 + (13 if flags & SIGNED else 0)
                if frame_end > n:
                    break
                self.passed += 1
                out.extend(mav.parse_buffer(data[pos:frame_end]) or [])
                pos = frame_end
                continue
            crc = _mcrf4xx(layout.crc_extra, _mcrf4xx(data[pos + 1:end], 0xFFFF))
            if crc != _CRC.unpack_from(data, end)[0]:
                break
            size = layout.unpacker.size
            payload = data[pos + HEADER:end]
            if mlen < size:
                payload = payload + bytes(size - mlen)
            elif mlen > size:
                payload = payload[:size]
            values = layout.fields(layout.unpacker.unpack(payload))
            out.append(layout.make((data[pos + 5], data[pos + 6], data[pos + 4], *values)))
            self.fast += 1
            pos = end + 2
        if pos < n:  # the rest, as pymavlink parses it
            self.passed += 1
            out.extend(mav.parse_buffer(data[pos:]) or [])
        return out
