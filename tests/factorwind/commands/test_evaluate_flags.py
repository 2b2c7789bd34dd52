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


def test_message_flags_make_the_episodes_and_override_the_summary():
    from types import SimpleNamespace

    import numpy as np

    from factorwind.commands.evaluate import episodes_of
    from factorwind.evaluation import message_flag_episodes

    t = np.arange(8) * 0.2
    flags = [(), ("contact",), ("contact", "rotor 3 current frozen"), (), ("contact",), (), (), ()]
    episodes = message_flag_episodes(t, flags)
    assert episodes == [{"flag": "contact", "start": 0.2, "end": 0.4},
                        {"flag": "rotor 3 current frozen", "start": 0.4, "end": 0.4},
                        {"flag": "contact", "start": 0.8, "end": 0.8}]
    none = np.empty(8, dtype=object)
    none[:] = [()] * 8
    est = SimpleNamespace(estimates={"/wind/estimate": SimpleNamespace(t=t, flags=np.array(flags, dtype=object)),
                                     "/wind/smoothed": SimpleNamespace(t=t, flags=none)})
    summary = {"/wind/estimate": [], "/wind/smoothed": [{"flag": "contact", "start": 1.0, "end": 2.0}]}
    assert episodes_of(est, summary) == {"/wind/estimate": episodes, "/wind/smoothed": summary["/wind/smoothed"]}


def test_contact_episodes_come_from_the_contact_topics_probability():
    from types import SimpleNamespace

    import numpy as np

    from factorwind.commands.evaluate import contact_episodes_of

    t = np.arange(10) * 0.2 + 0.1
    force, cov, p = np.zeros((10, 3)), np.zeros((10, 3, 3)), np.zeros(10)
    force[3:6], cov[3:7], p[3:6] = [15.0, 0.0, 1.0], np.eye(3), 0.99
    est = SimpleNamespace(contacts={"/contact": SimpleNamespace(t=t, force=force, covariance=cov, probability=p)})
    [e] = contact_episodes_of(est)["/contact"]
    assert (round(e["start"], 6), round(e["end"], 6)) == (0.7, 1.1) and e["mean_force"] == [15.0, 0.0, 1.0]
