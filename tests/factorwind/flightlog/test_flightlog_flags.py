"""The wind-estimate topics' optional per-message ``flags``: written only where a test found something, read back
as one tuple of strings per message (empty where a message holds none), and checked like every other field."""

import json

import jsonschema
import numpy as np
import pytest

from factorwind.errors import FlightLogError
from factorwind.flightlog import FlightWriter, iter_chunks, read_flight
from factorwind.flightlog.writer import write_flight

T0 = 1_700_000_000_000_000_000
N = 12


def _flags():
    flags = [[] for _ in range(N)]
    flags[3] = ["contact"]
    flags[4] = ["contact", "rotor 3 current frozen"]
    return flags


def _write(path, flags=None):
    t = T0 + np.arange(N) * 200_000_000
    with FlightWriter(path) as w:
        w.write_topic("/imu", t, accel=np.zeros((N, 3)), gyro=np.zeros((N, 3)))
        w.write_topic("/wind/estimate", t, wind=np.ones((N, 3)), covariance=np.tile(np.eye(3), (N, 1, 1)),
                      flags=flags)
    return path


def _messages(path, topic):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(s, m) for s, c, m in make_reader(f).iter_messages(topics=[topic])]


def test_flags_round_trip_and_messages_without_them_carry_no_field(tmp_path):
    path = _write(tmp_path / "f.mcap", _flags())
    est = read_flight(path, required=()).estimates["/wind/estimate"]
    assert [list(row) for row in est.flags] == _flags()
    texts = [json.loads(m.data) for _, m in _messages(path, "/wind/estimate")]
    assert ["flags" in m for m in texts] == [bool(f) for f in _flags()]
    schema = json.loads(_messages(path, "/wind/estimate")[0][0].data)
    for m in texts:
        jsonschema.validate(m, schema)
    again = tmp_path / "again.mcap"
    write_flight(again, read_flight(path, required=()))
    assert [list(r) for r in read_flight(again, required=()).estimates["/wind/estimate"].flags] == _flags()


def test_a_file_without_flags_reads_with_empty_ones_and_the_same_numbers(tmp_path):
    plain = read_flight(_write(tmp_path / "plain.mcap"), required=()).estimates["/wind/estimate"]
    flagged = read_flight(_write(tmp_path / "flagged.mcap", _flags()), required=()).estimates["/wind/estimate"]
    assert all(row == () for row in plain.flags) and len(plain.flags) == N
    np.testing.assert_array_equal(plain.wind, flagged.wind)
    np.testing.assert_array_equal(plain.covariance, flagged.covariance)


def test_flags_in_time_windows_match_the_whole_read(tmp_path):
    path = _write(tmp_path / "f.mcap", _flags())
    rows = [list(r) for w in iter_chunks(path, 0.5, required=()) if "/wind/estimate" in w.estimates
            for r in w.estimates["/wind/estimate"].flags]
    assert rows == _flags()


@pytest.mark.parametrize("bad", [[1.0], "contact", [["nested"]]])
def test_flags_that_are_not_strings_are_refused_when_written(tmp_path, bad):
    flags = _flags()
    flags[5] = bad
    with pytest.raises(FlightLogError, match=r"sample 5: field 'flags': expected a list of strings"):
        _write(tmp_path / "bad.mcap", flags)
    assert not (tmp_path / "bad.mcap").exists()


def test_flags_that_are_not_strings_are_refused_when_read(tmp_path):
    from mcap.writer import Writer

    from factorwind.flightlog.schema import TOPICS, schema_bytes

    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("factorwind", {"format": "factorwind.flightlog/1"})
        sid = w.register_schema("factorwind.WindEstimate", "jsonschema", schema_bytes(TOPICS["/wind/estimate"]))
        cid = w.register_channel("/wind/estimate", "json", sid)
        for i, extra in enumerate(['', ',"flags":["contact"]', ',"flags":[3]']):
            w.add_message(cid, T0 + i, ('{"wind":[1,2,3]' + extra + "}").encode(), T0 + i)
        w.finish()
    with pytest.raises(FlightLogError, match=r"/wind/estimate, sample 2: field 'flags': expected an array of str"):
        read_flight(path, required=())
