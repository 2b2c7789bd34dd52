"""StepBar: a bar from the first second with the step and the time left."""

from __future__ import annotations

import io
import time

from factorwind.progress import StepBar


def test_the_bar_shows_the_step_and_a_time_left_from_the_first_second():
    out = io.StringIO()
    bar = StepBar({"start": 2.0, "simulate": 6.0}, True, file=out)
    bar.step("start")
    time.sleep(0.7)
    first = out.getvalue()
    bar.step("simulate")
    time.sleep(0.7)
    bar.close()
    assert "step 1/2 start" in first and "left" in first and "elapsed" in first
    assert "~0:0" in first  # about 8 s of expected work: an ETA, not '?'
    assert "step 2/2 simulate" in out.getvalue()


def test_without_a_terminal_the_steps_are_log_lines():
    lines = []
    bar = StepBar({"start": 1.0}, False, log=lines.append)
    bar.step("start", "starting")
    bar.close()
    assert lines == ["starting"]
