"""Flight-log format v1: exact round trips, the writer's checks, one clear error per bad file."""

from __future__ import annotations

import json
import warnings

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from factorwind.errors import FlightLogError, FlightLogWarning
from factorwind.flightlog import (
    FORMAT,
    TOPICS,
    Flight,
    FlightWriter,
    Imu,
    read_flight,
    topic_summary,
    write_flight,
)
from factorwind.flightlog.schema import BASELINE_METHODS, SCHEMA_DIR, SCHEMA_NAMES, schema_bytes, write_schema_files
from factorwind.vehicle import bundled_vehicle_path

QUAD_TOML = bundled_vehicle_path("generic-quad-x").read_text()  # 4 rotors
T0 = 1_700_000_000_000_000_000
# Floats whose text form is easy to get wrong: signed zero, subnormal, extremes, long reprs.
TRICKY = np.array([-0.0, 5e-324, 1.7976931348623157e308, -2.2250738585072014e-308, 0.1, 1 / 3])


def _values(rng, n, *shape):
    """(n, *shape) normal values spanning many magnitudes, with TRICKY values mixed in."""
    a = rng.normal(size=(n, *shape)) * 10.0 ** rng.integers(-8, 8, size=(n, *shape))
    flat = a.reshape(-1)
    flat[: min(len(TRICKY), flat.size)] = TRICKY[: flat.size]
    return a


def _quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _times(rng, n, period_ns):
    return T0 + np.cumsum(rng.integers(period_ns - 100, period_ns + 100, size=n))


def _all_topics(seed=0, n=40, rotors=4):
    """topic -> (t_ns, fields) covering every topic and every optional field."""
    rng = np.random.default_rng(seed)
    cov = _values(rng, n, 3, 3)
    return {
        "/imu": (
            _times(rng, n, 2_000_000),
            {"accel": _values(rng, n, 3), "gyro": _values(rng, n, 3)},
        ),
        "/pose": (
            _times(rng, n, 10_000_000),
            {
                "position": _values(rng, n, 3),
                "velocity": _values(rng, n, 3),
                "orientation": _quaternions(rng, n),
                "angular_velocity": _values(rng, n, 3),
                "position_covariance": cov,
                "velocity_covariance": cov * 0.5,
            },
        ),
        "/esc": (
            _times(rng, n, 12_000_000),
            {
                "rotor_speed": _values(rng, n, rotors),
                "current": _values(rng, n, rotors),
                "voltage": _values(rng, n, rotors),
            },
        ),
        "/external_wrench": (
            _times(rng, n, 5_000_000),
            {"force": _values(rng, n, 3), "torque": _values(rng, n, 3)},
        ),
        "/wind/truth": (_times(rng, n, 10_000_000), {"wind": _values(rng, n, 3)}),
        "/collective_thrust": (_times(rng, n, 5_000_000), {"thrust": _values(rng, n, 3)}),
        **{
            topic: (_times(rng, n, 20_000_000), {"force": _values(rng, n, 3), "covariance": _values(rng, n, 3, 3),
                                                 "probability": rng.uniform(size=n)})
            for topic in ("/contact", "/contact/smoothed")
        },
        **{
            topic: (
                _times(rng, n, 20_000_000),
                {"wind": _values(rng, n, 3), "covariance": _values(rng, n, 3, 3)},
            )
            for topic in ("/wind/reference", "/wind/estimate", "/wind/smoothed")
        },
        # baselines: the covariance is optional (most of the paper's methods give none)
        **{
            f"/wind/baseline/{m}": (_times(rng, n, 20_000_000), {"wind": _values(rng, n, 3)})
            for m in BASELINE_METHODS
        },
    }


def _write_batched(path, data, **kwargs):
    with FlightWriter(path, **kwargs) as w:
        for topic, (t_ns, fields) in data.items():
            w.write_topic(topic, t_ns, **fields)


def _same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _assert_matches(flight, data):
    for topic, (t_ns, fields) in data.items():
        series = flight.series(topic)
        assert series is not None, topic
        assert series.t_ns.dtype == np.int64 and np.array_equal(series.t_ns, t_ns)
        assert _same_bits(series.t, (t_ns - flight.t0_ns) / 1e9)
        for name, value in fields.items():
            assert _same_bits(getattr(series, name), np.asarray(value, dtype=np.float64)), (
                topic,
                name,
            )


def test_round_trip_is_bit_exact_for_every_topic_attachment_and_metadata(tmp_path):
    data = _all_topics()
    path = tmp_path / "flight.mcap"
    _write_batched(path, data, vehicle_toml=QUAD_TOML, metadata={"generator": "test", "seed": 42})
    flight = read_flight(path, required=tuple(data))
    _assert_matches(flight, data)
    assert flight.t0_ns == min(int(t[0]) for t, _ in data.values())
    assert flight.metadata == {"format": FORMAT, "generator": "test", "seed": "42"}
    assert flight.vehicle_toml == QUAD_TOML
    assert flight.vehicle.n_rotors == 4 and flight.vehicle.source == f"{path}:vehicle.toml"
    assert set(flight.estimates) == {"/wind/reference", "/wind/estimate", "/wind/smoothed"} | {
        f"/wind/baseline/{m}" for m in BASELINE_METHODS}
    assert flight.estimates["/wind/baseline/drag-linear"].covariance is None
    assert flight.topics == tuple(TOPICS)
    assert flight.gaps == {topic: [] for topic in TOPICS}
    assert flight.pose.position_covariance.shape == (40, 3, 3)


def test_optional_fields_and_topics_absent_read_as_none(tmp_path):
    data = _all_topics()
    path = tmp_path / "minimal.mcap"
    with FlightWriter(path) as w:
        t, f = data["/pose"]
        w.write_topic(
            "/pose", t, position=f["position"], velocity=f["velocity"], orientation=f["orientation"]
        )
        w.write_topic("/imu", *data["/imu"][:1], **data["/imu"][1])
    flight = read_flight(path)
    assert flight.pose.angular_velocity is None and flight.pose.velocity_covariance is None
    assert flight.esc is None and flight.estimates == {} and flight.vehicle is None
    assert flight.metadata == {"format": FORMAT}


def test_per_sample_writing_gives_the_same_file_as_batched(tmp_path):
    data = _all_topics(n=5)
    batched, single = tmp_path / "batched.mcap", tmp_path / "single.mcap"
    _write_batched(batched, data)
    writers = {
        "/imu": "write_imu",
        "/pose": "write_pose",
        "/esc": "write_esc",
        "/external_wrench": "write_wrench",
        "/wind/truth": "write_wind_truth",
        "/collective_thrust": "write_collective_thrust",
    }
    with FlightWriter(single) as w:
        for topic, (t_ns, fields) in data.items():
            for i, t in enumerate(t_ns):
                sample = {name: value[i] for name, value in fields.items()}
                if topic in writers:
                    getattr(w, writers[topic])(int(t), **sample)
                elif topic.startswith("/contact"):
                    w.write_contact(topic, int(t), **sample)
                else:
                    w.write_wind_estimate(topic, int(t), **sample)
    assert single.read_bytes() == batched.read_bytes()
    _assert_matches(read_flight(single), data)


def test_write_flight_round_trips_and_interleaves_topics_by_time(tmp_path):
    data = _all_topics()
    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    _write_batched(first, data, vehicle_toml=QUAD_TOML, metadata={"scenario": "hover"})
    write_flight(second, read_flight(first))
    flight = read_flight(second)
    _assert_matches(flight, data)
    assert flight.metadata["scenario"] == "hover" and flight.vehicle_toml == QUAD_TOML
    with open(second, "rb") as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert times == sorted(times)


def test_write_flight_takes_a_hand_built_flight_without_t_ns(tmp_path):
    t = np.array([0.0, 0.002, 0.004])
    accel, gyro = np.ones((3, 3)), np.zeros((3, 3))
    path = tmp_path / "hand.mcap"
    write_flight(path, Flight(t0_ns=T0, imu=Imu(t, accel, gyro)))
    flight = read_flight(path, required=("/imu",))
    assert flight.imu.t_ns.tolist() == [T0, T0 + 2_000_000, T0 + 4_000_000]
    assert np.array_equal(flight.imu.accel, accel)


# ------------------------------------------------------------ the writer's checks


@pytest.mark.parametrize(
    ("topic", "t_ns", "fields", "words"),
    [
        ("/camera", [1], {}, ["unknown topic '/camera'"]),
        (
            "/imu",
            [1, 2],
            {"accel": np.ones((2, 4)), "gyro": np.ones((2, 3))},
            ["/imu", "sample 0", "'accel'", "(2, 3)"],
        ),
        (
            "/imu",
            [1, 2, 3],
            {"accel": [[0, 0, 0], [0, 0, 0], [0, np.nan, 0]], "gyro": np.ones((3, 3))},
            ["/imu", "sample 2", "'accel'", "NaN"],
        ),
        ("/imu", [1, 2], {"accel": np.ones((2, 3))}, ["/imu", "'gyro'", "missing"]),
        (
            "/imu",
            [1, 2],
            {"accel": np.ones((2, 3)), "gyro": np.ones((2, 3)), "mag": np.ones((2, 3))},
            ["unknown field 'mag'"],
        ),
        (
            "/imu",
            [2, 2],
            {"accel": np.ones((2, 3)), "gyro": np.ones((2, 3))},
            ["/imu", "sample 1", "increasing"],
        ),
        (
            "/imu",
            [1.0, 2.0],
            {"accel": np.ones((2, 3)), "gyro": np.ones((2, 3))},
            ["integer nanoseconds"],
        ),
        (
            "/esc",
            [1],
            {"rotor_speed": np.ones((1, 6)), "current": np.ones((1, 6))},
            ["/esc", "'rotor_speed'", "(1, 4)", "(1, 6)"],
        ),
        (
            "/pose",
            [1],
            {"position": [[0, 0, 0]], "velocity": [[0, 0, 0]], "orientation": [[1, 1, 0, 0]]},
            ["/pose", "sample 0", "unit quaternion"],
        ),
    ],
)
def test_writer_rejects_bad_samples_naming_topic_and_sample(tmp_path, topic, t_ns, fields, words):
    path = tmp_path / "bad.mcap"
    with pytest.raises(FlightLogError) as info, FlightWriter(path, vehicle_toml=QUAD_TOML) as w:
        w.write_topic(topic, t_ns, **fields)
    for word in words:
        assert word in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_writer_counts_sample_indices_across_calls(tmp_path):
    with pytest.raises(FlightLogError, match=r"/wind/truth, sample 3: field 'wind': NaN"):
        with FlightWriter(tmp_path / "w.mcap") as w:
            w.write_topic("/wind/truth", [1, 2, 3], wind=np.zeros((3, 3)))
            w.write_wind_truth(4, [np.inf, 0.0, 0.0])
    with pytest.raises(FlightLogError, match="sample 1: t_ns 5 does not increase"):
        with FlightWriter(tmp_path / "w.mcap") as w:
            w.write_wind_truth(5, [0.0, 0.0, 0.0])
            w.write_wind_truth(5, [0.0, 0.0, 0.0])


def test_writer_rejects_bad_metadata_and_wind_topics(tmp_path):
    with pytest.raises(FlightLogError, match="format"):
        FlightWriter(tmp_path / "m.mcap", metadata={"format": "factorwind.flightlog/3"})
    with pytest.raises(FlightLogError, match="metadata 'seed'"):
        FlightWriter(tmp_path / "m.mcap", metadata={"seed": [1, 2]})
    with pytest.raises(FlightLogError, match="not a wind-estimate topic"):
        with FlightWriter(tmp_path / "m.mcap") as w:
            w.write_wind_estimate("/wind/truth", 1, [0, 0, 0], np.eye(3))
    with pytest.raises(FlightLogError, match="does not exist"):
        FlightWriter(tmp_path / "missing" / "m.mcap")
    assert list(tmp_path.iterdir()) == []


def test_an_exception_inside_the_with_block_leaves_no_file(tmp_path):
    path = tmp_path / "flight.mcap"
    with pytest.raises(RuntimeError), FlightWriter(path) as w:
        w.write_topic("/imu", *_all_topics()["/imu"][:1], **_all_topics()["/imu"][1])
        assert len(list(tmp_path.iterdir())) == 1  # the hidden temporary file
        raise RuntimeError("simulator crashed")
    assert list(tmp_path.iterdir()) == []
    path.write_bytes(b"previous result")
    with pytest.raises(KeyboardInterrupt), FlightWriter(path):
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == [path] and path.read_bytes() == b"previous result"


# ------------------------------------------------------------ bad files


IMU_OK = b'{"accel":[0.0,0.0,-9.8],"gyro":[0.0,0.0,0.0]}'


def _raw_mcap(path, topics, attachments=(), metadata=None):
    """A file written with the plain mcap writer: {topic: (schema, [(t_ns, bytes)], encoding)}."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        if metadata is not None:
            w.add_metadata("factorwind", metadata)
        for name, data in attachments:
            w.add_attachment(0, 0, name, "application/toml", data)
        for topic, (schema_name, messages, *encoding) in topics.items():
            spec = SCHEMA_NAMES.get(schema_name)
            schema = schema_bytes(spec) if spec else b"{}"
            sid = w.register_schema(schema_name, "jsonschema", schema)
            cid = w.register_channel(topic, encoding[0] if encoding else "json", sid)
            for t, data in messages:
                w.add_message(cid, t, data, t)
        w.finish()
    return path


def _imu(messages):
    return {"/imu": ("factorwind.Imu", [(T0 + 2_000_000 * i, m) for i, m in enumerate(messages)])}


def _good_file(tmp_path):
    path = tmp_path / "good.mcap"
    _write_batched(path, _all_topics(n=400), vehicle_toml=QUAD_TOML)
    return path


def _read_error(path, **kwargs) -> str:
    with pytest.raises(FlightLogError) as info:
        read_flight(path, **kwargs)
    assert str(path) in str(info.value)
    return str(info.value)


def test_missing_directory_and_non_mcap_files(tmp_path):
    assert "not found" in _read_error(tmp_path / "nope.mcap")
    assert "not a file" in _read_error(tmp_path)
    text = tmp_path / "notes.mcap"
    text.write_text("hello, I am not a flight log\n" * 10)
    assert "not an MCAP file" in _read_error(text)


def test_truncated_file_is_one_clear_error(tmp_path):
    path = _good_file(tmp_path)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    message = _read_error(cut)
    assert "truncated" in message and f"byte offset {len(data) // 2}" in message
    with pytest.raises(FlightLogError, match="truncated"):
        topic_summary(cut)


def test_corrupt_middle_is_one_clear_error(tmp_path):
    path = _good_file(tmp_path)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)
    path.write_bytes(bytes(data))
    assert "corrupt MCAP file" in _read_error(path)


def test_missing_required_topic_lists_the_topics_present(tmp_path):
    path = _raw_mcap(
        tmp_path / "f.mcap", {**_imu([IMU_OK] * 3), "/camera": ("Image", [(T0, b"{}")])}
    )
    message = _read_error(path)
    assert "/pose" in message and "/imu (3 x factorwind.Imu)" in message
    assert "/camera (1 x Image)" in message
    assert read_flight(path, required=("/imu",)).pose is None
    assert topic_summary(path) == {"/camera": (1, "Image"), "/imu": (3, "factorwind.Imu")}


@pytest.mark.parametrize(
    ("schema", "encoding", "words"),
    [
        ("sensor_msgs/Imu", "json", ["/imu", "'sensor_msgs/Imu'", "not a factorwind schema"]),
        ("factorwind.Pose", "json", ["/imu", "'factorwind.Pose'", "the schema of /pose"]),
        ("factorwind.Imu", "cdr", ["/imu", "message encoding 'cdr'"]),
    ],
)
def test_wrong_schema_or_encoding(tmp_path, schema, encoding, words):
    path = _raw_mcap(tmp_path / "f.mcap", {"/imu": (schema, [(T0, IMU_OK)], encoding)})
    message = _read_error(path, required=("/imu",))
    for word in words:
        assert word in message


def _esc(messages):
    return {"/esc": ("factorwind.Esc", [(T0 + 12_000_000 * i, m) for i, m in enumerate(messages)])}


def test_rotor_count_must_stay_fixed_and_match_the_vehicle(tmp_path):
    six = b'{"rotor_speed":[1.0,2.0,3.0,4.0,5.0,6.0],"current":[1.0,1.0,1.0,1.0,1.0,1.0]}'
    five = b'{"rotor_speed":[1.0,2.0,3.0,4.0,5.0],"current":[1.0,1.0,1.0,1.0,1.0,1.0]}'
    path = _raw_mcap(tmp_path / "a.mcap", {**_imu([IMU_OK]), **_esc([six, six, five])})
    message = _read_error(path, required=("/esc",))
    assert "/esc, sample 2" in message and "'rotor_speed'" in message and "6 numbers" in message
    vehicle = [("vehicle.toml", QUAD_TOML.encode())]
    path = _raw_mcap(tmp_path / "b.mcap", _esc([six, six]), attachments=vehicle)
    message = _read_error(path, required=("/esc",))
    assert (
        "'rotor_speed'" in message and "expected 4 numbers" in message and "vehicle.toml" in message
    )


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        (b'{"accel":[0.0,NaN,-9.8],"gyro":[0.0,0.0,0.0]}', ["sample 3", "'accel'", "NaN or inf"]),
        (
            b'{"accel":[0.0,0.0,-9.8],"gyro":[0.0,0.0,Infinity]}',
            ["sample 3", "'gyro'", "NaN or inf"],
        ),
        (b'{"accel":[0.0,0.0,1e999],"gyro":[0.0,0.0,0.0]}', ["sample 3", "'accel'", "NaN or inf"]),
        (b'{"accel":[0.0,0.0],"gyro":[0.0,0.0,0.0]}', ["sample 3", "'accel'", "3 numbers"]),
        (b'{"accel":[0.0,0.0,"x"],"gyro":[0.0,0.0,0.0]}', ["sample 3", "'accel'", "3 numbers"]),
        (b'{"accel":[0.0,0.0,-9.8]}', ["sample 3", "'gyro'", "missing"]),
        (b'{"acel":[0.0,0.0,-9.8],"gyro":[0.0,0.0,0.0]}', ["sample 3", "unknown field 'acel'"]),
        (b'{"accel":[0.0,0.0,-9.8],"gyro":[0.0,0.0,0.0]', ["sample 3", "not valid JSON"]),
        (b'{"accel":[0.0,0.0,1e],"gyro":[0.0,0.0,0.0]}', ["sample 3", "not valid JSON"]),
        (b"[1.0,2.0]", ["sample 3", "expected a JSON object"]),
    ],
)
def test_bad_message_names_topic_sample_and_field(tmp_path, bad, words):
    path = _raw_mcap(tmp_path / "f.mcap", _imu([IMU_OK] * 3 + [bad] + [IMU_OK] * 2))
    message = _read_error(path, required=("/imu",))
    assert "topic /imu" in message
    for word in words:
        assert word in message


def test_optional_field_in_some_samples_only_and_non_unit_quaternion(tmp_path):
    pose = b'{"position":[0.0,0.0,0.0],"velocity":[0.0,0.0,0.0],"orientation":[1.0,0.0,0.0,0.0]'
    with_rates = pose + b',"angular_velocity":[0.0,0.0,0.0]}'
    messages = [(T0 + i, m) for i, m in enumerate([with_rates, pose + b"}", with_rates])]
    path = _raw_mcap(tmp_path / "a.mcap", {"/pose": ("factorwind.Pose", messages)})
    message = _read_error(path, required=("/pose",))
    assert "sample 1" in message and "'angular_velocity' missing" in message
    skewed = pose.replace(b"[1.0,0.0,0.0,0.0]", b"[1.0,0.1,0.0,0.0]") + b"}"
    messages = [(T0 + i, m) for i, m in enumerate([pose + b"}", skewed])]
    path = _raw_mcap(tmp_path / "b.mcap", {"/pose": ("factorwind.Pose", messages)})
    assert "sample 1" in (message := _read_error(path, required=("/pose",)))
    assert "unit quaternion" in message


@pytest.mark.parametrize(
    ("offsets", "words"),
    [
        ([0, 2, 1, 3], ["sample 2", "time goes backwards"]),
        ([0, 1, 1, 2], ["sample 2", "duplicate timestamp"]),
    ],
)
def test_log_time_must_increase_in_file_order(tmp_path, offsets, words):
    messages = [(T0 + 1000 * k, IMU_OK) for k in offsets]
    path = _raw_mcap(tmp_path / "f.mcap", {"/imu": ("factorwind.Imu", messages)})
    message = _read_error(path, required=("/imu",))
    for word in ["topic /imu", *words]:
        assert word in message


def test_other_format_version_is_refused(tmp_path):
    path = _raw_mcap(
        tmp_path / "f.mcap", _imu([IMU_OK]), metadata={"format": "factorwind.flightlog/3"}
    )
    assert "factorwind.flightlog/3" in _read_error(path, required=("/imu",))


def test_any_json_layout_reads_like_the_compact_one(tmp_path):
    data = _all_topics(n=6)
    compact = tmp_path / "compact.mcap"
    _write_batched(compact, data)
    loose = {}
    with open(compact, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            fields = json.loads(message.data)
            reordered = dict(reversed(list(fields.items())), frame_id="body")
            entry = loose.setdefault(channel.topic, (schema.name, []))
            entry[1].append((message.log_time, json.dumps(reordered, indent=1).encode()))
    path = _raw_mcap(tmp_path / "loose.mcap", loose)
    _assert_matches(read_flight(path, required=tuple(data)), data)


def test_compact_layout_with_a_changed_key_is_not_misread(tmp_path):
    swapped = b'{"gyro":[1.0,2.0,3.0],"accel":[4.0,5.0,6.0]}'
    typo = b'{"acce1":[0.0,0.0,-9.8],"gyro":[0.0,0.0,0.0]}'  # same letters but for a digit
    path = _raw_mcap(tmp_path / "a.mcap", _imu([IMU_OK, swapped]))
    flight = read_flight(path, required=("/imu",))
    assert flight.imu.accel[1].tolist() == [4.0, 5.0, 6.0]
    path = _raw_mcap(tmp_path / "b.mcap", _imu([IMU_OK, typo]))
    assert "sample 1: unknown field 'acce1'" in _read_error(path, required=("/imu",))


def test_gap_gives_one_warning_per_topic_and_is_recorded(tmp_path):
    t = np.concatenate([np.arange(100), np.arange(150, 250), np.arange(400, 410)]) * 10_000_000 + T0
    zeros = np.zeros((len(t), 3))
    path = tmp_path / "gap.mcap"
    with FlightWriter(path) as w:
        w.write_topic("/imu", t, accel=zeros, gyro=zeros)
    with pytest.warns(FlightLogWarning) as record:
        flight = read_flight(path, required=("/imu",))
    assert len(record) == 1
    message = str(record[0].message)
    assert "/imu" in message and "2 gap(s)" in message and "longest 1.51 s" in message
    assert flight.gaps["/imu"] == [(0.99, 1.5), (2.49, 4.0)]


def test_regular_data_reads_without_warnings(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_flight(_good_file(tmp_path))


# ------------------------------------------------------------ the JSON Schemas


def test_shipped_schemas_are_valid_and_match_the_topic_table(tmp_path):
    for path in write_schema_files(tmp_path):
        shipped = SCHEMA_DIR / path.name
        assert shipped.read_bytes() == path.read_bytes(), f"regenerate {shipped}"
        schema = json.loads(shipped.read_text())
        jsonschema.Draft202012Validator.check_schema(schema)
        topic = SCHEMA_NAMES[schema["title"]]
        assert set(schema["properties"]) == {f.name for f in topic.fields} | set(topic.labels) | {"frame_id"}
    assert {p.name for p in SCHEMA_DIR.glob("*.json")} == {f"{n}.json" for n in SCHEMA_NAMES}


def test_written_messages_validate_against_their_embedded_schemas(tmp_path):
    path = tmp_path / "f.mcap"
    _write_batched(path, _all_topics(n=3), vehicle_toml=QUAD_TOML)
    seen = set()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            validator = jsonschema.Draft202012Validator(json.loads(schema.data))
            validator.validate(json.loads(message.data))
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            assert message.publish_time == message.log_time
            seen.add(channel.topic)
        f.seek(0)
        assert {a.name: a.media_type for a in make_reader(f).iter_attachments()} == {
            "vehicle.toml": "application/toml"
        }
    assert seen == set(TOPICS)
    bad = json.loads(IMU_OK) | {"extra": 1}
    schema = json.loads(schema_bytes(TOPICS["/imu"]))
    assert not jsonschema.Draft202012Validator(schema).is_valid(bad)
