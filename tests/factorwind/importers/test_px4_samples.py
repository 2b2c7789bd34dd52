"""The five real ULogs of pyulog's test folder (``../shared/data/px4-samples``), imported as they come.

Each either imports, with a report of what was dropped and why, or is refused in one line that
names the reason; none may end in a traceback.  ``FACTORWIND_SHARED_DATA`` points elsewhere
than ``../shared/data`` (for a checkout that does not sit beside the data).
"""

import os
from pathlib import Path

import pytest

from factorwind.cli import main
from factorwind.errors import FlightLogError
from factorwind.flightlog import read_flight
from factorwind.importers.px4 import import_px4

ROOT = Path(__file__).resolve().parents[3]
SAMPLES = Path(os.environ.get("FACTORWIND_SHARED_DATA", ROOT.parent / "shared" / "data")) / "px4-samples"

pytestmark = [
    pytest.mark.realdata,
    pytest.mark.skipif(not SAMPLES.is_dir(), reason=f"real PX4 logs not found at {SAMPLES} (../shared/data)"),
]

NO_HORIZONTAL = ("sample.ulg", "sample_appended_multiple.ulg", "sample_log_small.ulg",
                 "sample_logging_tagged_and_default_params.ulg")


@pytest.mark.parametrize("name", NO_HORIZONTAL)
def test_logs_without_horizontal_aiding_are_refused_in_one_line(name, tmp_path, capsys):
    out = tmp_path / "f.mcap"
    assert main(["import", "px4", str(SAMPLES / name), "-o", str(out), "--vehicle", "generic-quad-x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert "vehicle_local_position" in err[0] and "xy_valid 0" in err[0] and "no GPS" in err[0]
    assert not out.exists()


def test_events_log_imports_its_four_motors_and_says_what_was_left_out(tmp_path):
    out = tmp_path / "f.mcap"
    report = import_px4(SAMPLES / "sample_px4_events.ulg", out, "generic-quad-x")
    flight = read_flight(out, required=("/imu", "/pose", "/esc"))
    assert flight.esc.rotor_speed.shape[1] == 4
    notes = " | ".join(report.notes)
    assert "ESC slots 4, 5 (actuator_function 45, 46: not motors) left out" in notes
    assert "vehicle_local_position: dropped" in notes and "flagged invalid" in notes
    # six-rotor vehicle: the log drives four motors, and the message says so
    with pytest.raises(FlightLogError, match="4 of the 6 ESCs drive motors.*has 6 rotors"):
        import_px4(SAMPLES / "sample_px4_events.ulg", tmp_path / "g.mcap", "tomic2016-hexa")


def test_events_log_estimate_with_no_drag_sample_exits_2_and_writes_nothing(tmp_path, capsys):
    flight = tmp_path / "f.mcap"
    import_px4(SAMPLES / "sample_px4_events.ulg", flight, "generic-quad-x")
    out = tmp_path / "wind.mcap"
    assert main(["estimate", str(flight), "--sources", "drag", "-o", str(out)]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "source drag used no sample: /esc has a sample every 0.248 s" in last
    assert not out.exists()
