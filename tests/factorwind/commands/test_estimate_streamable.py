"""`estimate --method online` reads the flight in windows only when nothing needs the whole flight."""

from types import SimpleNamespace

import pytest

from factorwind.commands.estimate import _streamable


@pytest.mark.parametrize(("settings", "states", "windows"), [
    ([], None, True),  # the consistency tests judge in windows (a contact's re-solve reads the flight whole)
    (["consistency.enabled=false"], None, True),
    (["consistency.enabled = 0"], "force_bias", True),
    (["consistency.enabled=true"], None, True),
    (["wind.learn_intensity=true"], None, False),
    (["consistency.enabled=false", "wind.learn_intensity=true"], None, False),
    ([], "force_bias,drag", False),
])
def test_the_windowed_path_only_without_whole_flight_passes(settings, states, windows):
    assert _streamable(SimpleNamespace(settings=settings, self_calibration=states)) is windows
