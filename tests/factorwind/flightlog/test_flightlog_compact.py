"""The compact encoding (format v2): protobuf /imu, /pose, /esc, bit-exact, readable by any protobuf decoder."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from factorwind.cli import main
from factorwind.errors import FlightLogError
from factorwind.flightlog import FORMAT, TOPICS, FlightWriter, default_encoding, read_flight, write_flight
from factorwind.flightlog.protobuf import COMPACT_TOPICS, file_descriptor_set, proto_text
from factorwind.flightlog.schema import FORMAT_V2, SCHEMA_DIR
from factorwind.vehicle import bundled_vehicle_path

QUAD_TOML = bundled_vehicle_path("generic-quad-x").read_text()  # 4 rotors
T0 = 1_700_000_000_000_000_000
TRICKY = np.array([-0.0, 5e-324, 1.7976931348623157e308, -2.2250738585072014e-308, 0.1, 1 / 3])


def _values(rng, n, *shape):
    a = rng.normal(size=(n, *shape)) * 10.0 ** rng.integers(-8, 8, size=(n, *shape))
    a.reshape(-1)[: len(TRICKY)] = TRICKY[: a.size]
    return a


def _flight_data(seed=0, n=50):
    """topic -> (t_ns, fields): the compact topics with every optional field, plus two JSON topics."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)

    def times(period):
        return T0 + np.cumsum(rng.integers(period - 100, period + 100, size=n))

    return {
        "/imu": (times(2_000_000), {"accel": _values(rng, n, 3), "gyro": _values(rng, n, 3)}),
        "/pose": (
            times(10_000_000),
            {
                "position": _values(rng, n, 3),
                "velocity": _values(rng, n, 3),
                "orientation": q,
                "angular_velocity": _values(rng, n, 3),
                "position_covariance": _values(rng, n, 3, 3),
                "velocity_covariance": _values(rng, n, 3, 3),
            },
        ),
        "/esc": (
            times(12_000_000),
            {"rotor_speed": _values(rng, n, 4), "current": _values(rng, n, 4), "voltage": _values(rng, n, 4)},
        ),
        "/wind/truth": (times(10_000_000), {"wind": _values(rng, n, 3)}),
        "/wind/estimate": (times(20_000_000), {"wind": _values(rng, n, 3), "covariance": _values(rng, n, 3, 3)}),
    }


def _write(path, data, **kwargs):
    with FlightWriter(path, vehicle_toml=QUAD_TOML, **kwargs) as w:
        for topic, (t_ns, fields) in data.items():
            w.write_topic(topic, t_ns, **fields)


def _same(flight, data):
    for topic, (t_ns, fields) in data.items():
        series = flight.series(topic)
        assert series.t_ns.tobytes() == np.asarray(t_ns, dtype=np.int64).tobytes(), topic
        for name, value in fields.items():
            got = getattr(series, name)
            assert got.dtype == np.float64 and got.tobytes() == np.asarray(value, dtype=np.float64).tobytes(), (
                topic,
                name,
            )


def _encodings(path):
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {
        c.topic: (c.message_encoding, summary.schemas[c.schema_id].encoding, summary.schemas[c.schema_id].name)
        for c in summary.channels.values()
    }


def test_compact_round_trip_is_bit_exact_and_marks_format_v2(tmp_path):
    data = _flight_data()
    path = tmp_path / "c.mcap"
    _write(path, data, encoding="compact", metadata={"generator": "test"})
    flight = read_flight(path, required=tuple(data))
    _same(flight, data)
    assert flight.metadata == {"format": FORMAT_V2, "generator": "test"}
    encodings = _encodings(path)
    for topic in COMPACT_TOPICS:
        assert encodings[topic] == ("protobuf", "protobuf", TOPICS[topic].schema_name)
    assert encodings["/wind/truth"] == ("json", "jsonschema", "factorwind.Wind")
    assert encodings["/wind/estimate"][0] == "json"


def test_json_and_compact_files_of_one_flight_read_the_same(tmp_path):
    data = _flight_data(seed=1)
    _write(tmp_path / "j.mcap", data)
    as_json = read_flight(tmp_path / "j.mcap", required=())
    write_flight(tmp_path / "c.mcap", as_json, encoding="compact")
    as_compact = read_flight(tmp_path / "c.mcap", required=())
    assert as_json.metadata["format"] == FORMAT and as_compact.metadata["format"] == FORMAT_V2
    assert as_compact.t0_ns == as_json.t0_ns and as_compact.topics == as_json.topics
    _same(as_compact, data)
    write_flight(tmp_path / "j2.mcap", as_compact, encoding="json")  # and back: v1 again, same bytes
    assert (tmp_path / "j2.mcap").read_bytes() == _rewritten_json(tmp_path, as_json)


def _rewritten_json(tmp_path, flight):
    write_flight(tmp_path / "j3.mcap", flight)
    return (tmp_path / "j3.mcap").read_bytes()


def test_per_sample_compact_writing_gives_the_same_file_as_batched(tmp_path):
    data = _flight_data(n=4)
    _write(tmp_path / "batched.mcap", data, encoding="compact")
    with FlightWriter(tmp_path / "single.mcap", vehicle_toml=QUAD_TOML, encoding="compact") as w:
        for topic, (t_ns, fields) in data.items():
            for i, t in enumerate(t_ns):
                w.write_topic(topic, [int(t)], **{k: v[i : i + 1] for k, v in fields.items()})
    assert (tmp_path / "single.mcap").read_bytes() == (tmp_path / "batched.mcap").read_bytes()


def test_messages_decode_with_the_protobuf_library_from_the_embedded_descriptors(tmp_path):
    pytest.importorskip("google.protobuf")
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    data = _flight_data(n=5)
    path = tmp_path / "c.mcap"
    _write(path, data, encoding="compact")
    seen = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.message_encoding != "protobuf":
                continue
            pool = descriptor_pool.DescriptorPool()
            for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                pool.Add(file)
            cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            decoded = cls.FromString(message.data)
            assert decoded.SerializeToString() == message.data  # the library writes the same bytes
            seen.setdefault(channel.topic, []).append(decoded)
    for topic in COMPACT_TOPICS:
        _, fields = data[topic]
        for name, value in fields.items():
            got = np.array([list(getattr(m, name)) for m in seen[topic]])
            assert got.tobytes() == value.reshape(len(value), -1).tobytes(), (topic, name)


def test_shipped_proto_files_match_the_topic_table():
    for topic in COMPACT_TOPICS:
        spec = TOPICS[topic]
        assert (SCHEMA_DIR / f"{spec.schema_name}.proto").read_text() == proto_text(spec), "regenerate"
        for number, f in enumerate(spec.fields, start=1):
            assert f"repeated double {f.name} = {number};" in proto_text(spec)


# ------------------------------------------------------------ other protobuf writers, bad messages


def _key(number, wire):
    return bytes([number << 3 | wire])


def _packed(number, values):
    return _key(number, 2) + bytes([8 * len(values)]) + struct.pack(f"<{len(values)}d", *values)


def _unpacked(number, values):
    return b"".join(_key(number, 1) + struct.pack("<d", v) for v in values)


def _raw_imu(path, messages):
    """/imu as protobuf written with the plain mcap writer."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("factorwind.Imu", "protobuf", file_descriptor_set(TOPICS["/imu"]))
        cid = w.register_channel("/imu", "protobuf", sid)
        for i, m in enumerate(messages):
            w.add_message(cid, T0 + 2_000_000 * i, m, T0 + 2_000_000 * i)
        w.finish()
    return path


def test_any_valid_protobuf_layout_reads_like_the_compact_one(tmp_path):
    accel, gyro = [0.5, -1.25, -9.80665], [1e-3, -0.0, 5e-324]
    standard = _packed(1, accel) + _packed(2, gyro)
    others = [
        _packed(2, gyro) + _packed(1, accel),  # fields in another order
        _unpacked(1, accel) + _unpacked(2, gyro),  # proto2-style unpacked doubles
        _packed(1, accel[:1]) + _packed(2, gyro) + _packed(1, accel[1:]),  # a field split in two
    ]
    flight = read_flight(_raw_imu(tmp_path / "f.mcap", [standard, *others]), required=("/imu",))
    assert flight.imu.accel.tobytes() == np.array([accel] * 4).tobytes()
    assert flight.imu.gyro.tobytes() == np.array([gyro] * 4).tobytes()


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        (_packed(1, [0.0, 0.0, -9.8]), ["sample 2", "'gyro' missing"]),
        (_packed(1, [0.0, 0.0]) + _packed(2, [0.0] * 3), ["sample 2", "'accel'", "3 numbers"]),
        (_packed(1, [0.0] * 3) + _packed(2, [0.0] * 3) + _packed(3, [1.0]), ["sample 2", "field number 3"]),
        (_packed(1, [0.0] * 3) + _packed(2, [0.0] * 3)[:-3], ["sample 2", "not a valid protobuf message"]),
        (_packed(1, [0.0] * 3) + _key(2, 0) + b"\x01", ["sample 2", "'gyro'", "wire type 0"]),
        (_packed(1, [0.0, float("nan"), 0.0]) + _packed(2, [0.0] * 3), ["sample 2", "'accel'", "NaN or inf"]),
    ],
)
def test_bad_protobuf_message_names_topic_sample_and_field(tmp_path, bad, words):
    good = _packed(1, [0.0, 0.0, -9.8]) + _packed(2, [0.0] * 3)
    path = _raw_imu(tmp_path / "f.mcap", [good, good, bad, good])
    with pytest.raises(FlightLogError) as info:
        read_flight(path, required=("/imu",))
    message = str(info.value)
    assert str(path) in message and "topic /imu" in message
    for word in words:
        assert word in message


def test_protobuf_is_refused_on_the_json_only_topics(tmp_path):
    path = tmp_path / "f.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("factorwind.Wind", "protobuf", b"")
        cid = w.register_channel("/wind/truth", "protobuf", sid)
        w.add_message(cid, T0, _packed(1, [0.0] * 3), T0)
        w.finish()
    with pytest.raises(FlightLogError, match="/wind/truth: message encoding 'protobuf'; expected 'json'"):
        read_flight(path, required=("/wind/truth",))


def test_writer_refuses_an_unknown_encoding(tmp_path):
    with pytest.raises(FlightLogError, match="encoding 'cbor': expected one of json, compact"):
        FlightWriter(tmp_path / "f.mcap", encoding="cbor")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------ the CLI


class _FakeResult:
    """What ``simulate`` returns, as far as the command uses it: writes a small flight with write_flight."""

    def __init__(self, data):
        self.data = data
        self.vehicle = type("V", (), {"name": "generic-quad-x"})()
        self.time = np.array([0.0, 0.002])

    def write(self, path):
        _write_flight_of(path, self.data)


def _write_flight_of(path, data):
    from factorwind.flightlog import Esc, Flight, Imu, Pose

    def series(cls, topic):
        t_ns, fields = data[topic]
        return cls(t=(t_ns - T0) / 1e9, t_ns=t_ns, **fields)

    write_flight(path, Flight(t0_ns=T0, vehicle_toml=QUAD_TOML, imu=series(Imu, "/imu"), pose=series(Pose, "/pose"),
                              esc=series(Esc, "/esc")))


def test_simulate_command_passes_its_encoding_to_the_writer(tmp_path, monkeypatch):
    import factorwind.sim

    data = _flight_data(n=3)
    monkeypatch.setattr(factorwind.sim, "simulate", lambda *args, **kwargs: _FakeResult(data))
    compact, plain = tmp_path / "c.mcap", tmp_path / "j.mcap"
    assert main(["simulate", "gusts", "--quiet", "-o", str(compact)]) == 0
    assert main(["simulate", "gusts", "--quiet", "-o", str(plain), "--encoding", "json"]) == 0
    assert _encodings(compact)["/imu"][0] == "protobuf" and _encodings(plain)["/imu"][0] == "json"
    with pytest.raises(SystemExit):  # argparse: invalid choice
        main(["simulate", "gusts", "--quiet", "-o", str(plain), "--encoding", "xml"])


def test_import_command_passes_its_encoding_to_the_writer(tmp_path, monkeypatch):
    import factorwind.commands.import_ as command

    data = _flight_data(n=3)

    class Report:
        def __init__(self, output):
            self.output = output

        def text(self):
            return "report"

    def fake_px4(source, output, vehicle, salvage=False):
        _write_flight_of(output, data)
        return Report(output)

    monkeypatch.setattr(command, "_importer", lambda fmt: fake_px4)
    compact, plain = tmp_path / "c.mcap", tmp_path / "j.mcap"
    assert main(["import", "px4", "in.ulg", "-o", str(compact)]) == 0
    assert main(["import", "px4", "in.ulg", "-o", str(plain), "--encoding", "json"]) == 0
    assert _encodings(compact)["/imu"][0] == "protobuf" and _encodings(plain)["/imu"][0] == "json"


@pytest.mark.slow
def test_simulate_writes_compact_by_default_and_json_on_request(tmp_path):
    compact, plain = tmp_path / "c.mcap", tmp_path / "j.mcap"
    base = ["simulate", "gusts", "--seed", "3", "--duration", "0.5", "--quiet", "-o"]
    assert main([*base, str(compact)]) == 0
    assert main([*base, str(plain), "--encoding", "json"]) == 0
    assert _encodings(compact)["/imu"][0] == "protobuf" and _encodings(plain)["/imu"][0] == "json"
    a = read_flight(compact, required=("/imu", "/pose", "/esc", "/wind/truth"))
    b = read_flight(plain, required=("/imu", "/pose", "/esc", "/wind/truth"))
    assert a.metadata["format"] == FORMAT_V2 and b.metadata["format"] == FORMAT
    for topic in b.topics:
        for name, value in vars(b.series(topic)).items():
            if isinstance(value, np.ndarray):
                assert getattr(a.series(topic), name).tobytes() == value.tobytes(), (topic, name)


def test_default_encoding_applies_within_its_block_only(tmp_path):
    flight = read_flight(_raw_imu(tmp_path / "src.mcap", [_packed(1, [0.0] * 3) + _packed(2, [0.0] * 3)]),
                         required=("/imu",))
    with default_encoding("compact"):
        write_flight(tmp_path / "in.mcap", flight)
    write_flight(tmp_path / "out.mcap", flight)
    assert _encodings(tmp_path / "in.mcap")["/imu"][0] == "protobuf"
    assert _encodings(tmp_path / "out.mcap")["/imu"][0] == "json"
    with pytest.raises(FlightLogError, match="expected one of"), default_encoding("xml"):
        pass
