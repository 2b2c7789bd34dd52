"""Warm the streaming estimator's code paths before the first real sample arrives.

The first update of a process pays one-off costs the later ones do not:
loading the compiled kernels from their cache, GTSAM's first allocations,
the filters' design.  In a live session that lands on the first estimates'
latency (~150 ms each for the first three intervals at 10x replay, against a
p99 of ~13 ms after them).  :func:`warm_up` pays it before the link opens,
with two seconds of a still hover flown through a throwaway estimator of
the same vehicle and settings; nothing of it reaches the real one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.errors import FactorwindError
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.stream import OnlineEstimator

if TYPE_CHECKING:
    from factorwind.calibration.model import Calibration
    from factorwind.vehicle import Vehicle


def warm_up(vehicle: Vehicle, config: EstimatorConfig | None = None, calibration: Calibration | None = None,
            seconds: float = 2.0) -> bool:
    """Run ``seconds`` of a still hover (NED at rest, body level) through a throwaway estimator.

    Returns whether it produced an estimate; a vehicle or setting that cannot serve the hover is left for
    the real data to report (False), since the warm-up only moves cost earlier.
    """
    from factorwind.vehicle.hover import hover

    point = hover(vehicle)
    n = vehicle.n_rotors
    speed = np.broadcast_to(point.speed, (n,))
    current = np.broadcast_to(point.current if point.current is not None else np.ones(n), (n,))
    t_imu, t_esc, t_pose = (np.arange(0.0, seconds, 1.0 / rate) for rate in (200.0, 50.0, 50.0))
    try:
        est = OnlineEstimator(vehicle, config, calibration)
        est.add_imu(t_imu, np.tile([0.0, 0.0, -vehicle.gravity], (len(t_imu), 1)), np.zeros((len(t_imu), 3)))
        est.add_esc(t_esc, np.tile(speed, (len(t_esc), 1)), np.tile(np.nan_to_num(current, nan=1.0), (len(t_esc), 1)))
        est.add_pose(t_pose, np.zeros((len(t_pose), 3)), np.zeros((len(t_pose), 3)),
                     np.tile([1.0, 0.0, 0.0, 0.0], (len(t_pose), 1)))
        return bool(est.update())
    except (FactorwindError, RuntimeError, ValueError, np.linalg.LinAlgError):
        return False
