"""`estimate --method online` reads the flight in windows only when nothing needs the whole flight."""

from types import SimpleNamespace

import pytest

from factorwind.commands.estimate import _streamable


@pytest.mark.parametrize(("settings", "states", "windows"), [
    ([], None, False),  # the consistency tests are on by default, and their re-solves need the whole flight
    (["consistency.enabled=false"], None, True),
    (["consistency.enabled = 0"], "force_bias", True),
    (["consistency.enabled=false", "consistency.enabled=true"], None, False),  # the last one holds
    (["consistency.enabled=false", "wind.learn_intensity=true"], None, False),
    (["consistency.enabled=false"], "force_bias,drag", False),
])
def test_the_windowed_path_only_without_whole_flight_passes(settings, states, windows):
    assert _streamable(SimpleNamespace(settings=settings, self_calibration=states)) is windows
