"""The bulk reader: bit-identical to decoding message by message, topic selection, time windows, any MCAP layout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from factorwind.errors import FlightLogError
from factorwind.flightlog import TOPICS, FlightWriter, iter_chunks, read_flight, write_flight
from factorwind.flightlog.schema import schema_bytes
from factorwind.vehicle import bundled_vehicle_path

SAMPLE = Path(__file__).resolve().parents[3] / "datasets" / "sample-flight.mcap"
QUAD_TOML = bundled_vehicle_path("generic-quad-x").read_text()
T0 = 1_700_000_000_000_000_000


def _reference(path):
    """topic -> (t_ns, field -> array), decoded one message at a time with json.loads (the v1 definition)."""
    out = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic not in TOPICS:
                continue
            times, fields = out.setdefault(channel.topic, ([], {}))
            times.append(message.log_time)
            for name, value in json.loads(message.data).items():
                fields.setdefault(name, []).append(value)
    return {
        topic: (np.array(t, dtype=np.int64), {k: np.array(v, dtype=np.float64) for k, v in fields.items()})
        for topic, (t, fields) in out.items()
    }


def _assert_same_as_reference(flight, reference):
    assert set(flight.topics) == set(reference)
    assert flight.t0_ns == min(int(t[0]) for t, _ in reference.values())
    for topic, (t_ns, fields) in reference.items():
        series = flight.series(topic)
        assert series.t_ns.tobytes() == t_ns.tobytes(), topic
        assert series.t.tobytes() == ((t_ns - flight.t0_ns) / 1e9).tobytes(), topic
        for name, value in fields.items():
            got = getattr(series, name)
            assert got.dtype == np.float64 and got.reshape(len(got), -1).tobytes() == value.tobytes(), (topic, name)


def test_bundled_sample_reads_bit_identical_to_message_by_message_json():
    if not SAMPLE.exists():
        pytest.skip(f"{SAMPLE} is not in this checkout")
    _assert_same_as_reference(read_flight(SAMPLE, required=()), _reference(SAMPLE))


def _simulated(path, seconds=2.0):
    from factorwind.sim import get_scenario, simulate

    simulate(get_scenario("paper-validation"), seed=5, duration=seconds).write(path)  # JSON: format v1
    return path


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    return _simulated(tmp_path_factory.mktemp("sim") / "sim.mcap")


def test_simulated_flight_reads_bit_identical_to_message_by_message_json(simulated):
    _assert_same_as_reference(read_flight(simulated, required=()), _reference(simulated))


def _layout(path, source, **writer_options):
    """Copy ``source`` message by message into another MCAP layout (same messages, same order)."""
    with open(source, "rb") as f:
        reader = make_reader(f)
        records = [(s, c, m) for s, c, m in reader.iter_messages(log_time_order=False)]
        f.seek(0)
        attachments = list(make_reader(f).iter_attachments())
        f.seek(0)
        metadata = list(make_reader(f).iter_metadata())
    with open(path, "wb") as out:
        w = Writer(out, **writer_options)
        w.start()
        for m in metadata:
            w.add_metadata(m.name, m.metadata)
        for a in attachments:
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        schemas, channels = {}, {}
        for schema, channel, message in records:
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, schemas[schema.id])
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()
    return path


@pytest.mark.parametrize(
    "options",
    [
        {"index_types": IndexType.NONE},  # no message indexes: every chunk walked record by record
        {"use_chunking": False},  # messages directly in the data section
        {"compression": CompressionType.LZ4, "chunk_size": 4096},
        {"compression": CompressionType.NONE, "chunk_size": 100},
    ],
)
def test_every_mcap_layout_reads_the_same(tmp_path, simulated, options):
    expected = read_flight(simulated, required=())
    path = _layout(tmp_path / "other.mcap", simulated, **options)
    _assert_same_as_reference(read_flight(path, required=()), _reference(simulated))
    assert read_flight(path, required=()).metadata == expected.metadata


def test_a_message_index_that_lies_is_not_trusted(tmp_path, simulated):
    """Indexes are not covered by a CRC: a wrong offset must fall back to walking the chunk."""
    data = bytearray(simulated.read_bytes())
    with open(simulated, "rb") as f:
        summary = make_reader(f).get_summary()
    chunk = summary.chunk_indexes[0]
    index_at = min(chunk.message_index_offsets.values())
    # a MessageIndex record: opcode, length u64, channel u16, array length u32, then (time, offset) pairs
    first_offset = index_at + 1 + 8 + 2 + 4 + 8
    data[first_offset] ^= 0x01
    path = tmp_path / "lying.mcap"
    path.write_bytes(bytes(data))
    _assert_same_as_reference(read_flight(path, required=()), _reference(simulated))


def test_only_the_topics_asked_for_are_read_and_t0_does_not_change(tmp_path):
    path = tmp_path / "f.mcap"
    with FlightWriter(path, vehicle_toml=QUAD_TOML) as w:
        w.write_topic("/wind/truth", [T0, T0 + 10], wind=np.zeros((2, 3)))  # the earliest sample
        w.write_topic("/imu", [T0 + 5, T0 + 7], accel=np.ones((2, 3)), gyro=np.zeros((2, 3)))
        w.write_topic("/esc", [T0 + 6], rotor_speed=np.ones((1, 4)), current=np.ones((1, 4)))
    everything = read_flight(path, required=())
    some = read_flight(path, required=("/imu",), topics=())
    assert some.imu is not None and some.wind_truth is None and some.esc is None
    assert some.t0_ns == everything.t0_ns == T0
    assert some.imu.t.tobytes() == everything.imu.t.tobytes()
    assert read_flight(path, required=("/esc",), topics=("/imu",)).topics == ("/imu", "/esc")
    with pytest.raises(FlightLogError, match="unknown topic '/camera' asked for"):
        read_flight(path, required=(), topics=("/camera",))


def test_a_topic_not_read_is_not_checked(tmp_path):
    path = tmp_path / "f.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        imu = w.register_channel("/imu", "json", w.register_schema("factorwind.Imu", "jsonschema", b"{}"))
        wind = w.register_channel("/wind/truth", "json", w.register_schema("factorwind.Wind", "jsonschema", b"{}"))
        w.add_message(imu, T0, b'{"accel":[0.0,0.0,-9.8],"gyro":[0.0,0.0,0.0]}', T0)
        w.add_message(wind, T0, b'{"wind":[0.0,"broken"]}', T0)
        w.finish()
    assert read_flight(path, required=("/imu",), topics=("/imu",)).imu.accel.shape == (1, 3)
    with pytest.raises(FlightLogError, match="/wind/truth, sample 0"):
        read_flight(path, required=("/imu",))


# ------------------------------------------------------------ time windows


def _concatenated(windows, topic, name):
    return np.concatenate([getattr(w.series(topic), name) for w in windows])


@pytest.mark.parametrize("encoding", ["json", "compact"])
def test_windows_concatenate_to_the_whole_flight(tmp_path, simulated, encoding):
    path = tmp_path / "f.mcap"
    whole = read_flight(simulated, required=())
    write_flight(path, whole, encoding=encoding)
    windows = list(iter_chunks(path, seconds=0.3, required=("/imu",), topics=("/imu", "/pose", "/esc")))
    assert [w.span for w in windows] == [(k * 0.3, (k + 1) * 0.3) for k in range(len(windows))]
    assert windows[-1].span[0] <= max(whole.imu.t[-1], whole.pose.t[-1], whole.esc.t[-1]) < windows[-1].span[1]
    for w in windows:
        assert w.t0_ns == whole.t0_ns and w.wind_truth is None and w.vehicle_toml == whole.vehicle_toml
        for topic in ("/imu", "/pose", "/esc"):
            t = w.series(topic).t_ns
            assert ((t >= whole.t0_ns + round(w.span[0] * 1e9)) & (t < whole.t0_ns + round(w.span[1] * 1e9))).all()
    for topic in ("/imu", "/pose", "/esc"):
        series = whole.series(topic)
        for name, value in vars(series).items():
            if isinstance(value, np.ndarray):
                assert _concatenated(windows, topic, name).tobytes() == value.tobytes(), (topic, name)


def test_windows_keep_empty_series_with_their_shapes_through_a_gap(tmp_path):
    path = tmp_path / "gap.mcap"
    t = T0 + np.concatenate([np.arange(0, 100), np.arange(400, 500)]) * 10_000_000
    with FlightWriter(path, vehicle_toml=QUAD_TOML) as w:
        w._write_interleaved([
            ("/imu", t, {"accel": np.ones((200, 3)), "gyro": np.zeros((200, 3))}),
            ("/esc", t[:50], {"rotor_speed": np.ones((50, 4)), "current": np.ones((50, 4))}),  # ends early
        ])
    windows = list(iter_chunks(path, seconds=1.0, required=("/imu", "/esc")))
    assert [len(w.imu) for w in windows] == [100, 0, 0, 0, 100]
    assert [len(w.esc) for w in windows] == [50, 0, 0, 0, 0]
    assert windows[2].esc.rotor_speed.shape == (0, 4) and windows[2].imu.accel.shape == (0, 3)
    assert windows[2].pose is None


def test_windows_check_like_read_flight(tmp_path):
    path = tmp_path / "bad.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=200)
        w.start()
        cid = w.register_channel("/imu", "json", w.register_schema("factorwind.Imu", "jsonschema", schema_bytes(
            TOPICS["/imu"])))
        for i in range(20):
            accel = "NaN" if i == 13 else "0.0"
            data = f'{{"accel":[0.0,{accel},-9.8],"gyro":[0.0,0.0,0.0]}}'.encode()
            w.add_message(cid, T0 + i * 10_000_000, data, T0)
        w.finish()
    windows = iter_chunks(path, seconds=0.05, required=("/imu",))
    with pytest.raises(FlightLogError, match=r"topic /imu, sample 13: field 'accel': NaN or inf"):
        list(windows)
    with pytest.raises(FlightLogError, match="required topic"):
        list(iter_chunks(path, required=("/pose",)))
    with pytest.raises(FlightLogError, match="positive"):
        list(iter_chunks(path, seconds=0.0))
