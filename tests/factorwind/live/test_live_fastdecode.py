"""The frame decoder gives what pymavlink gives, message for message, and leaves the unusual frames to it."""

import math

import numpy as np
import pytest

pytest.importorskip("pymavlink")

from factorwind.live.dialect import mavlink  # noqa: E402
from factorwind.live.fastdecode import FrameDecoder  # noqa: E402

M = mavlink()


def packed(msg, system=1, component=1, seq=0, mavlink1=False):
    mav = M.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.seq = seq
    return msg.pack(mav, force_mavlink1=mavlink1)


def parser():
    """A receiving parser as the live connection has it (robust: a bad frame is BAD_DATA, not an exception)."""
    mav = M.MAVLink(None)
    mav.robust_parsing = True
    return mav


def same(a, b) -> bool:
    if (a.get_type(), a.get_srcSystem(), a.get_srcComponent(), a.get_seq()) != \
            (b.get_type(), b.get_srcSystem(), b.get_srcComponent(), b.get_seq()):
        return False
    for name in a.get_fieldnames():
        u, v = getattr(a, name), getattr(b, name)
        if type(u) is not type(v):
            return False
        if isinstance(u, list):
            if not np.array_equal(np.array(u, dtype=float), np.array(v, dtype=float), equal_nan=True):
                return False
        elif isinstance(u, float):
            if not (u == v or (math.isnan(u) and math.isnan(v))):
                return False
        elif u != v:
            return False
    return True


def used_messages():
    return [
        M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3),
        M.MAVLink_highres_imu_message(123456, 0.1, -0.2, -9.8, 0.01, 0.02, -0.03, 0.0, 0.0, 0.0, 0.0, 0.0,
                                      0.0, float("nan"), 0b111111, 0),  # trailing zeros: MAVLink 2 truncates them
        M.MAVLink_esc_status_message(4, 2_000_000, [1000, -2000, 3000, 0], [16.0, 15.5, float("nan"), 0.0],
                                     [1.5, 2.5, 0.0, 4.0]),
        M.MAVLink_attitude_quaternion_message(1500, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, [0.0] * 4),
        M.MAVLink_local_position_ned_message(1510, 1.0, 2.0, -3.0, 0.1, 0.2, -0.3),
    ]


def test_used_types_decode_as_pymavlink_decodes_them():
    msgs = used_messages()
    data = b"".join(packed(m, system=3, component=1, seq=10 + i) for i, m in enumerate(msgs))
    reference = parser().parse_buffer(data)
    dec = FrameDecoder(M)
    if not dec.layouts:
        pytest.skip("fastcrc is not installed: every frame goes to pymavlink")
    out = dec.parse(data, parser())
    assert dec.fast == len(msgs) and dec.passed == 0
    assert len(out) == len(reference) == len(msgs)
    assert all(same(a, b) for a, b in zip(reference, out, strict=True))


def test_other_frames_go_to_pymavlink_and_the_rest_still_decodes():
    imu, esc = used_messages()[1:3]
    other = M.MAVLink_sys_status_message(0, 0, 0, 500, 11000, -1, 80, 0, 0, 0, 0, 0, 0)
    v1 = packed(M.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3), mavlink1=True)
    bad = bytearray(packed(imu, seq=3))
    bad[-1] ^= 0xFF  # a broken CRC
    for data, kinds in [(packed(other) + packed(esc), ["SYS_STATUS", "ESC_STATUS"]),
                        (packed(esc) + v1, ["ESC_STATUS", "HEARTBEAT"]),
                        (packed(esc) + bytes(bad), ["ESC_STATUS", "BAD_DATA"])]:
        dec = FrameDecoder(M)
        ref = parser().parse_buffer(data)
        out = dec.parse(data, parser())
        assert [m.get_type() for m in out] == [m.get_type() for m in ref] == kinds
        assert dec.passed >= 1
        assert all(same(a, b) for a, b in zip(ref, out, strict=True) if a.get_type() != "BAD_DATA")
