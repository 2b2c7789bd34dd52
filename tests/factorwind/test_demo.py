"""The demo: outputs all-or-nothing, one line when the folder cannot be made."""

from __future__ import annotations

import pytest

from factorwind.cli import main
from factorwind.demo import run_demo
from factorwind.errors import FactorwindError

OUTPUTS = ["calibration.toml", "training-flight.mcap", "wind.csv", "wind.mcap", "wind.png"]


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
