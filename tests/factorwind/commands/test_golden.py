"""The CLI's printed reports against golden files: the estimate summary and the calibrate fit report.

Timings are masked (they differ from run to run); everything else must match.  After an intended
change of a report, rewrite the files with ``FACTORWIND_UPDATE_GOLDEN=1 python -m pytest
tests/factorwind/commands/test_golden.py`` and review the diff.
"""

import os
import re
from pathlib import Path

from factorwind.cli import main

GOLDEN = Path(__file__).parent / "golden"
TIMING = [
    (re.compile(r"compute \d+\.\d+ s \(real-time factor \d+x\)"), "compute <s> s (real-time factor <n>x)"),
]


def _masked(text: str, tmp: Path) -> str:
    text = text.replace(str(tmp), "<tmp>")
    for pattern, repl in TIMING:
        text = pattern.sub(repl, text)
    return text


def _check(name: str, text: str) -> None:
    path = GOLDEN / name
    if os.environ.get("FACTORWIND_UPDATE_GOLDEN"):
        path.write_text(text)
    assert path.exists(), f"{path} missing: run with FACTORWIND_UPDATE_GOLDEN=1 to create it"
    assert text == path.read_text(), f"the report differs from {path}"


def test_estimate_summary(sample_calibrated, capsys):
    s = sample_calibrated
    out = s.folder / "wind.mcap"
    assert main(["estimate", str(s.path), "--calibration", str(s.calibration_path), "--method", "online,smooth",
                 "-o", str(out)]) == 0
    _check("estimate-summary.txt", _masked(capsys.readouterr().err, s.folder))


def test_calibrate_report(sample_calibrated, capsys):
    s = sample_calibrated
    assert main(["calibrate", str(s.training), "-o", str(s.folder / "cal.toml")]) == 0
    captured = capsys.readouterr()
    _check("calibrate-report.txt", _masked(captured.out + captured.err, s.folder))
