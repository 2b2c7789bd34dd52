"""The online path's first read: /esc whole and /pose's heading range in one windowed pass."""

import dataclasses
import warnings

import numpy as np

from factorwind.commands.estimate import _probe
from factorwind.demo import SAMPLE
from factorwind.estimation.chunked import heading_range_chunks
from factorwind.flightlog import iter_chunks, read_flight, write_flight
from factorwind.flightlog.reader import topic_summary


def present(path) -> set[str]:
    return {t for t, (n, _) in topic_summary(path).items() if n}


def test_the_probe_holds_what_the_whole_reads_give():
    probe, spread = _probe(SAMPLE, present(SAMPLE))
    whole = read_flight(SAMPLE, required=(), topics=("/esc",))
    for name in ("t", "t_ns", "rotor_speed", "current", "voltage"):
        a, b = getattr(probe.esc, name, None), getattr(whole.esc, name, None)
        assert (a is None) == (b is None), name
        if a is not None:
            np.testing.assert_array_equal(a, b)  # bit for bit
    assert probe.t0_ns == whole.t0_ns and probe.metadata == whole.metadata
    assert probe.vehicle_toml == whole.vehicle_toml and probe.gaps == whole.gaps
    assert probe.pose is None  # /pose is read for its heading only
    assert spread == heading_range_chunks(iter_chunks(SAMPLE, seconds=60.0, required=("/pose",), topics=("/pose",)))
    assert spread > 0


def test_the_probe_warns_of_esc_gaps_as_the_whole_read_does(tmp_path):
    flight = read_flight(SAMPLE, required=("/pose",))
    esc = flight.esc
    keep = (esc.t < 20.0) | (esc.t > 23.0)  # a 3 s hole in /esc
    flight.esc = dataclasses.replace(esc, **{k: v[keep] for k, v in vars(esc).items()
                                            if isinstance(v, np.ndarray) and len(v) == len(esc.t)})
    path = tmp_path / "gap.mcap"
    write_flight(path, flight)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        probe, _ = _probe(path, present(path))
        whole = read_flight(path, required=(), topics=("/esc",))
    assert len(probe.gaps["/esc"]) == 1 and probe.gaps == whole.gaps
    assert any("/esc" in str(c.message) and "gap" in str(c.message) for c in caught)
