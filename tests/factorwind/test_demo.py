"""The demo: a progress bar from the first second, outputs all-or-nothing."""

from __future__ import annotations

import io
import time

import pytest

from factorwind.cli import main
from factorwind.demo import StepBar, run_demo
from factorwind.errors import FactorwindError

OUTPUTS = ["calibration.toml", "training-flight.mcap", "wind.csv", "wind.mcap", "wind.png"]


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


def test_a_failing_demo_leaves_the_earlier_outputs(tmp_path, monkeypatch):
    import factorwind.sim

    for name in OUTPUTS:
        (tmp_path / name).write_text(f"earlier {name}")

    def fail(*args, **kwargs):
        raise FactorwindError("the simulator failed")

    monkeypatch.setattr(factorwind.sim, "simulate", fail)
    with pytest.raises(FactorwindError, match="the simulator failed"):
        run_demo(tmp_path, log=lambda m: None)
    assert sorted(p.name for p in tmp_path.iterdir()) == OUTPUTS
    assert all((tmp_path / n).read_text() == f"earlier {n}" for n in OUTPUTS)


def test_an_output_folder_that_cannot_be_made_is_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main(["demo", "-o", str(tmp_path / "file" / "demo")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("factorwind demo: error: ") and "is a file, not a folder" in err[0]


@pytest.mark.slow
def test_the_demo_writes_everything_and_no_temporary(tmp_path):
    results = run_demo(tmp_path / "demo", log=lambda m: None)
    assert sorted(p.name for p in (tmp_path / "demo").iterdir()) == OUTPUTS
    assert results["/wind/smoothed"]["rmse_horizontal"] < 0.3
