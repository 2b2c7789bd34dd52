"""Result names, records and the clean-up of an interrupted run's temporaries."""

from __future__ import annotations

import json

import pytest

from factorwind.campaign.layout import (
    flight_name,
    partial_path,
    prepare_output,
    read_record,
    remove_partials,
    result_path,
    write_json,
)
from factorwind.errors import FactorwindError


def test_flight_name_drops_only_the_mcap_suffix():
    assert flight_name("/data/day1/survey_03.mcap") == "survey_03"
    assert flight_name("x.MCAP") == "x"
    assert flight_name("a.wind.mcap") == "a.wind"


def test_write_json_leaves_no_temporary(tmp_path):
    path = tmp_path / "r.json"
    write_json(path, {"key": "k"})
    assert json.loads(path.read_text()) == {"key": "k"}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_unreadable_record_counts_as_missing(tmp_path):
    path = tmp_path / "r.json"
    assert read_record(path) is None
    path.write_text('{"key": ')  # cut short
    assert read_record(path) is None


def test_remove_partials_removes_only_the_named_flights_temporaries(tmp_path):
    prepare_output(tmp_path)
    ours = partial_path(result_path(tmp_path, "a"))
    nested = ours.with_name("." + ours.name + ".1234.abcd.tmp")  # the flight writer's own temporary of it
    other = partial_path(result_path(tmp_path, "b"))
    kept = result_path(tmp_path, "a")
    for p in (ours, nested, other, kept):
        p.write_bytes(b"x")
    assert remove_partials(tmp_path, ["a"]) == 2
    assert sorted(p.name for p in (tmp_path / "flights").iterdir()) == sorted([other.name, kept.name])


def test_output_that_is_a_file_is_refused(tmp_path):
    f = tmp_path / "out"
    f.write_text("")
    with pytest.raises(FactorwindError, match="must name a folder"):
        prepare_output(f)
