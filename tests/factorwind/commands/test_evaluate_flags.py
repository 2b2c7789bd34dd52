"""`evaluate` reports the consistency tests' flagged episodes from an estimate file's summary metadata."""

import json

from factorwind.commands.evaluate import flag_lines, flagged


def test_flagged_episodes_per_topic_and_files_without_them():
    summary = {"online": {"flag_episodes": [{"flag": "contact", "start": 20.0, "end": 23.4}]},
               "smooth": {"flag_episodes": []}, "drag-linear": {"states": 3}}
    flags = flagged({"summary": json.dumps(summary)})
    assert flags == {"/wind/estimate": summary["online"]["flag_episodes"], "/wind/smoothed": []}
    assert flag_lines(flags) == ["/wind/estimate: contact from 20.0 to 23.4 s",
                                 "/wind/smoothed: no contact or fault flagged"]
    assert flagged({}) == {} and flagged({"summary": "not json"}) == {}
