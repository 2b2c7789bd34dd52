"""MAVLink ↔ factorwind conversions, and factorwind's dialect as pymavlink's generator compiles it."""

import math

import numpy as np
import pytest

from factorwind.live import units

pytest.importorskip("pymavlink")


def test_rpm_round_trip_loses_at_most_half_an_rpm():
    w = np.array([0.0, 100.0, 412.345, 1000.0])
    back = units.rotor_speed_from_rpm(units.rpm_from_rotor_speed(w))
    assert np.all(np.abs(back - w) <= 0.5 * units.RPM_TO_RAD_S + 1e-12)
    assert units.rotor_speed_from_rpm([-600])[0] == pytest.approx(20 * math.pi)  # reverse: the magnitude


def test_centi_units_and_scaled_imu():
    assert units.from_centi([1234])[0] == pytest.approx(12.34)
    assert units.to_centi_u16([12.34, -1.0, 1e6]) == [1234, 0, 65535]
    accel, gyro = units.scaled_imu(0, 0, -1000, 10, 0, 0)
    assert accel[2] == pytest.approx(-9.80665) and gyro[0] == pytest.approx(0.01)


def test_body_to_ned_rotation_and_odometry_velocity():
    yaw90 = np.array([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])  # nose east
    np.testing.assert_allclose(units.rotate_body_to_ned(yaw90, [1.0, 0, 0]), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(units.odometry_velocity_ned(yaw90, [2.0, 0, 0], units.MAV_FRAME_BODY_FRD), [0, 2, 0],
                               atol=1e-12)
    assert units.odometry_velocity_ned(yaw90, [2.0, 0, 0], 99) is None
    np.testing.assert_allclose(units.unit_quaternion([2.0, 0, 0, 0]), [1, 0, 0, 0])


def test_wind_cov_fields_from_the_covariance():
    cov = np.diag([0.04, 0.09, 0.25])
    f = units.wind_cov_fields([1.0, -2.0, 0.5], cov)
    assert (f["wind_x"], f["wind_y"], f["wind_z"]) == (1.0, -2.0, 0.5)
    assert f["var_horiz"] == pytest.approx(0.13) and f["var_vert"] == pytest.approx(0.25)
    assert f["horiz_accuracy"] == pytest.approx(math.sqrt(0.13)) and f["vert_accuracy"] == pytest.approx(0.5)


def test_unix_and_boot_time():
    assert units.is_unix_time(1_765_000_000_000_000) and not units.is_unix_time(3_600_000_000)
    assert units.boot_seconds(time_usec=1_500_000) == 1.5 and units.boot_seconds(time_boot_ms=250) == 0.25


def test_the_dialect_defines_px4s_esc_messages_as_mavlink_does(tmp_path, monkeypatch):
    from factorwind.live.dialect import mavlink

    m = mavlink()
    # CRC extras of the MAVLink common definitions (mavlink/c_library_v2): ESC_INFO 251, ESC_STATUS 10
    assert m.MAVLink_esc_status_message.crc_extra == 10 and m.MAVLink_esc_info_message.crc_extra == 251
    assert m.MAVLINK_MSG_ID_ESC_STATUS == 291 and m.MAVLINK_MSG_ID_WIND_COV == 231
    mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
    buf = m.MAVLink_esc_status_message(4, 123456, [1, -2, 3, 4], [15.0] * 4, [1.5, 2.5, 3.5, 4.5]).pack(mav)
    assert len(buf) - 12 <= 57  # MAVLink 2 header 10 + CRC 2; trailing zeros are truncated
    (msg,) = m.MAVLink(None).parse_buffer(buf)
    assert msg.get_type() == "ESC_STATUS" and msg.index == 4 and list(msg.rpm) == [1, -2, 3, 4]
    assert hasattr(m, "MAVLink_esc_telemetry_1_to_4_message")  # ArduPilot's, from the included dialect
