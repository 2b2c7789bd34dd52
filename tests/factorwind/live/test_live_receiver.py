"""The assembler: target system, ESC sets in rotor order, pose from two messages, drops counted."""

import numpy as np
import pytest

pytest.importorskip("pymavlink")

from factorwind.errors import VehicleError  # noqa: E402
from factorwind.live.dialect import mavlink  # noqa: E402
from factorwind.live.receiver import Assembler, esc_order  # noqa: E402
from factorwind.live.units import RPM_TO_RAD_S  # noqa: E402
from factorwind.vehicle import bundled_vehicle, vehicle_from_toml  # noqa: E402

M = mavlink()


def wire(msg, system=1, component=1):
    """``msg`` as it arrives: packed by a sender with that system / component, decoded again."""
    mav = M.MAVLink(None, srcSystem=system, srcComponent=component)
    (out,) = M.MAVLink(None).parse_buffer(msg.pack(mav))
    return out


def heartbeat(system=1, component=1, kind=13):
    return wire(M.MAVLink_heartbeat_message(kind, 12, 0, 0, 4, 3), system, component)


def esc(index, us, rpm, current):
    return wire(M.MAVLink_esc_status_message(index, us, rpm, [16.0] * 4, current))


def test_target_is_the_first_autopilot_heartbeat_and_others_are_ignored():
    a = Assembler(4)
    a.feed(esc(0, 1000, [1, 2, 3, 4], [1.0] * 4))
    a.feed(heartbeat(system=7, kind=6))  # a ground station is not the vehicle
    a.feed(heartbeat(system=3, component=191))  # nor an onboard computer
    a.feed(heartbeat(system=2))
    a.feed(heartbeat(system=5))
    a.feed(wire(M.MAVLink_esc_status_message(0, 2000, [5] * 4, [0.0] * 4, [1.0] * 4), system=5))
    assert a.system == 2 and a.counts["before_heartbeat"] == 3 and a.counts["other_system"] == 2
    assert a.drain() == {}


def test_esc_sets_across_messages_in_the_vehicle_files_esc_order():
    # six rotors, rotor k on ESC order[k]: two ESC_STATUS per sample (index 0 and 4)
    order = [5, 4, 3, 2, 1, 0]
    a = Assembler(6, order, system=1)
    a.feed(esc(0, 10_000, [100, 200, 300, 400], [1.0, 2.0, 3.0, 4.0]))
    assert "esc" not in a.drain()  # half a set
    a.feed(esc(4, 10_000, [500, 600, 0, 0], [5.0, 6.0, 0.0, 0.0]))
    a.feed(esc(0, 20_000, [100] * 4, [1.0] * 4))  # its partner lost: dropped when a newer set completes
    a.feed(esc(0, 30_000, [1] * 4, [1.0] * 4))
    a.feed(esc(4, 30_000, [1] * 4, [1.0] * 4))
    a.feed(esc(4, 30_000, [1] * 4, [1.0] * 4))  # duplicate
    b = a.drain()["esc"]
    np.testing.assert_allclose(b["t"], [0.01, 0.03])
    np.testing.assert_allclose(b["rotor_speed"][0], np.array([600, 500, 400, 300, 200, 100]) * RPM_TO_RAD_S)
    np.testing.assert_allclose(b["current"][0], [6, 5, 4, 3, 2, 1])
    assert a.counts["esc:incomplete"] == 1 and a.counts["esc:duplicate"] == 1


def test_pose_from_position_and_interpolated_attitude_and_late_samples_dropped():
    a = Assembler(4, system=1)
    q0, q1 = np.array([1.0, 0, 0, 0]), np.array([np.cos(0.05), 0, 0, np.sin(0.05)])  # 0.1 rad of yaw
    a.feed(wire(M.MAVLink_attitude_quaternion_message(100, *q0, 0, 0, 1.0, [0] * 4)))
    a.feed(wire(M.MAVLink_local_position_ned_message(105, 1, 2, -3, 0.5, 0, 0)))
    assert a.drain() == {}  # its attitude is not known yet
    a.feed(wire(M.MAVLink_attitude_quaternion_message(110, *q1, 0, 0, 1.0, [0] * 4)))
    a.feed(wire(M.MAVLink_local_position_ned_message(110, 1, 2, -3, 0.5, 0, 0)))
    a.feed(wire(M.MAVLink_local_position_ned_message(108, 1, 2, -3, 0.5, 0, 0)))  # reordered: late
    p = a.drain()["pose"]
    np.testing.assert_allclose(p["t"], [0.105, 0.110])
    yaw = 2 * np.arctan2(p["orientation"][:, 3], p["orientation"][:, 0])
    np.testing.assert_allclose(yaw, [0.05, 0.1], atol=1e-6)
    np.testing.assert_allclose(p["position"][0], [1, 2, -3]) and np.testing.assert_allclose(p["angular_velocity"][0],
                                                                                            [0, 0, 1])
    assert a.counts["pose:late"] == 1


def test_imu_and_unix_time_via_system_time():
    a = Assembler(4, system=1)
    unix0 = 1_765_000_000_000_000
    imu = M.MAVLink_highres_imu_message(unix0 + 2_000_000, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 0,
                                        0x3F, 0)
    a.feed(wire(imu))
    assert a.counts["unix_time_before_system_time"] == 1
    a.feed(wire(M.MAVLink_system_time_message(unix0 + 1_000_000, 1000)))  # boot 1 s = unix0 + 1 s
    a.feed(wire(M.MAVLink_highres_imu_message(unix0 + 2_500_000, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0,
                                              0, 0, 0x3F, 0)))
    b = a.drain()["imu"]
    np.testing.assert_allclose(b["t"], [2.5])
    np.testing.assert_allclose(b["accel"][0], [0.1, 0.2, -9.8], rtol=1e-6)


def test_ardupilot_esc_telemetry_in_centi_units_stamped_with_the_link_time():
    a = Assembler(4, system=1)
    a.feed(wire(M.MAVLink_attitude_quaternion_message(500, 1, 0, 0, 0, 0, 0, 0, [0] * 4)))
    a.feed(wire(M.MAVLink_esc_telemetry_1_to_4_message([30] * 4, [1600] * 4, [1234, 0, 1, 2], [0] * 4,
                                                        [6000, 6000, 6000, 6000], [0] * 4)))
    b = a.drain()["esc"]
    np.testing.assert_allclose(b["t"], [0.5])
    np.testing.assert_allclose(b["current"][0], [12.34, 0, 0.01, 0.02])
    np.testing.assert_allclose(b["rotor_speed"][0], [6000 * RPM_TO_RAD_S] * 4)
    assert a.source["esc"] == "ESC_TELEMETRY"


def test_esc_order_from_the_vehicle_file():
    hexa = bundled_vehicle("tomic2016-hexa")
    assert esc_order(hexa) == list(range(6))
    text = hexa.text.replace('name = "1u"', 'name = "1u"\nesc = 3', 1).replace('name = "2l"', 'name = "2l"\nesc = 0',
                                                                               1)
    assert esc_order(vehicle_from_toml(text, "v.toml")) == [3, 1, 2, 0, 4, 5]
    bad = hexa.text.replace('name = "1u"', 'name = "1u"\nesc = 1', 1)
    with pytest.raises(VehicleError, match="one ESC per rotor"):
        esc_order(vehicle_from_toml(bad, "v.toml"))


def test_odometry_and_scaled_imu_when_the_preferred_messages_are_absent():
    a = Assembler(4, system=1)
    yaw90 = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]  # nose east
    odo = M.MAVLink_odometry_message(2_000_000, 1, 12, 1.0, 2.0, -3.0, yaw90, 2.0, 0.0, 0.0, 0.0, 0.0, 0.3,
                                     [float("nan")] * 21, [float("nan")] * 21, 0, 0, 0)
    a.feed(wire(odo))
    a.feed(wire(M.MAVLink_odometry_message(2_010_000, 20, 12, 0, 0, 0, yaw90, 0, 0, 0, 0, 0, 0, [0.0] * 21,
                                           [0.0] * 21, 0, 0, 0)))  # not a local NED frame
    a.feed(wire(M.MAVLink_scaled_imu_message(2000, 0, 0, -1000, 0, 0, 100, 0, 0, 0, 0)))
    b = a.drain()
    np.testing.assert_allclose(b["pose"]["velocity"][0], [0, 2, 0], atol=1e-6)  # body forward = east
    np.testing.assert_allclose(b["pose"]["angular_velocity"][0], [0, 0, 0.3], atol=1e-6)
    np.testing.assert_allclose(b["imu"]["accel"][0], [0, 0, -9.80665]) and np.testing.assert_allclose(
        b["imu"]["gyro"][0], [0, 0, 0.1])
    assert a.counts["odometry:frame_not_local_ned"] == 1 and a.source == {"pose": "ODOMETRY", "imu": "SCALED_IMU"}
