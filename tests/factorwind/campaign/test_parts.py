"""The map assembled from the flights' parts is the map ``factorwind map`` makes; stale parts are redone."""

import numpy as np
import pytest

from factorwind.campaign.fusion import fuse
from factorwind.campaign.parts import current_part, part_key, part_path, read_part, write_part
from factorwind.cli import main

NAMES = ("north", "south")


@pytest.fixture(scope="module")
def estimated(campaign_flights, tmp_path_factory):
    """(OUT, records) of the two short surveys, estimated by ``factorwind estimate`` into OUT/flights."""
    out = tmp_path_factory.mktemp("parts_out")
    (out / "flights").mkdir()
    records = []
    for name in NAMES:
        result = out / "flights" / f"{name}.wind.mcap"
        assert main(["estimate", str(campaign_flights[name]), "--method", "smooth", "-o", str(result),
                     "--quiet"]) == 0
        records.append({"name": name, "key": f"key-{name}", "result": str(result),
                        "flight": str(campaign_flights[name])})
    return out, records


def _map_verb(records, prefix, *options):
    argv = ["map", *(r["result"] for r in records), "-o", str(prefix), "--quiet", *options]
    for r in records:
        argv += ["--flight", f"{r['result']}={r['flight']}"]
    assert main(argv) == 0
    return prefix.with_name(prefix.name + ".npz")


def _assert_same_npz(a, b):
    with np.load(a) as x, np.load(b) as y:
        assert sorted(x.files) == sorted(y.files)
        for k in x.files:
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)  # bit for bit, names of the sources included


def test_part_assembled_map_is_the_map_verbs_bit_for_bit(estimated, tmp_path):
    out, records = estimated
    for r in records:
        part_path(out, r["name"]).unlink(missing_ok=True)
    for r in records:  # as the workers make them, after each estimate
        current_part(out, r)
    stamps = [part_path(out, r["name"]).stat().st_mtime_ns for r in records]
    assert fuse(out, records, {})["status"] == "done"
    _assert_same_npz(out / "map.npz", _map_verb(records, tmp_path / "ref"))

    # other map options: a new map from the same parts (a part holds nothing that depends on them)
    options = {"thin": 0.5, "resolution": "3", "time_window": 5.0}
    assert fuse(out, records, options)["status"] == "done"
    _assert_same_npz(out / "map.npz", _map_verb(records, tmp_path / "ref2", "--thin=0.5", "--resolution=3",
                                                "--time-window=5"))
    assert [part_path(out, r["name"]).stat().st_mtime_ns for r in records] == stamps


def test_a_part_of_another_result_or_a_broken_one_is_redone(estimated):
    out, records = estimated
    r = records[0]
    path = part_path(out, r["name"])
    key = part_key(r["key"], r["result"], r["flight"])
    track = write_part(path, key, r["result"], r["flight"])
    assert read_part(path, key) is not None

    redone = {**r, "key": "key-after-the-flight-was-estimated-again"}
    assert read_part(path, part_key(redone["key"], r["result"], r["flight"])) is None  # stale
    again = current_part(out, redone)
    assert read_part(path, part_key(redone["key"], r["result"], r["flight"])) is not None  # rewritten
    np.testing.assert_array_equal(again.wind, track.wind)

    moved = {**r, "result": r["result"] + ".moved"}  # another result path names another source
    assert read_part(path, part_key(moved["key"], moved["result"], moved["flight"])) is None

    path.write_bytes(b"not an npz")
    assert read_part(path, key) is None
    np.testing.assert_array_equal(current_part(out, r).covariance, track.covariance)
    assert not [p for p in path.parent.iterdir() if ".partial" in p.name]
