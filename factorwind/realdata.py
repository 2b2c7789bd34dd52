"""The real-data check on the Blackbird still-air flights (``../shared/data/blackbird``).

Calibrate the drag model with ``still_air`` on the ``train`` split, estimate
the wind on ``val`` and ``test`` (drag only: the data set has collective
thrust, no per-rotor speeds or currents) and compare with the true wind,
which is zero indoors — while the vehicle flies at up to 5 m/s.  Used by
``scripts/real_data_blackbird.py`` and by the ``realdata`` test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from factorwind.calibration import calibrate
from factorwind.errors import FactorwindError
from factorwind.estimation import EstimatorConfig, estimate
from factorwind.evaluation import metrics
from factorwind.importers.blackbird import read_blackbird

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "blackbird"


def blackbird_check(data=DEFAULT_DATA, methods=("online", "smooth")) -> dict:
    """Metrics per split and method, plus the airspeed flown; raises FactorwindError if the data are absent."""
    data = Path(data)
    if not (data / "train").is_dir():
        raise FactorwindError(f"{data}: Blackbird data not found (expected train/, val/, test/ folders)")
    train, _ = read_blackbird(data / "train")
    cal, report = calibrate([train], still_air=True)
    cfg = EstimatorConfig(sources=("drag",)).with_settings(cal.config_changes())
    out = {"calibration_report": report.format(), "splits": {}}
    for split in ("val", "test"):
        flight, _ = read_blackbird(data / split)
        speed = np.linalg.norm(flight.pose.velocity, axis=1)
        row = {"airspeed_rms": float(np.sqrt(np.mean(speed**2))), "airspeed_max": float(speed.max()),
               "duration": float(flight.pose.t[-1] - flight.pose.t[0])}
        for method in methods:
            s = estimate(flight, method=method, config=cfg, calibration=cal)
            row[method] = metrics(s.t, s.wind, s.covariance, flight.wind_truth.t, flight.wind_truth.wind)
        out["splits"][split] = row
    return out


def format_check(result: dict) -> str:
    head = f"{'split':<6}{'method':<8}{'wind RMSE N/E/D [m/s]':>24}{'horiz':>8}{'2σ cover N/E/D':>17}" \
           f"{'airspeed rms/max [m/s]':>24}"
    lines = [head, "-" * len(head)]
    for split, row in result["splits"].items():
        for method in ("online", "smooth"):
            if method not in row:
                continue
            m = row[method]
            lines.append(f"{split:<6}{method:<8}{'/'.join(f'{x:.3f}' for x in m['rmse']):>24}"
                         f"{m['rmse_horizontal']:>8.3f}{'/'.join(f'{x:.2f}' for x in m['coverage_2sigma']):>17}"
                         f"{row['airspeed_rms']:>12.2f}/{row['airspeed_max']:.2f}")
    return "\n".join(lines)
