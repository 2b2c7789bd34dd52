"""The power factors' consider term, vectorised over a block's intervals, against its interval-by-interval form."""

from dataclasses import replace

import numpy as np
import pytest
from synthetic import make_flight

from factors.momentum import NORMAL
from factors.power_factor import power_model
from factorwind.estimation import EstimatorConfig, SensorNoise
from factorwind.estimation.consider import vertical
from factorwind.estimation.measurements import build_inputs
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")
CFG = EstimatorConfig(noise=SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01))


def _interval_by_interval(wind, cov, inputs, sigma_g):
    out = np.zeros((len(wind), 3, 3))
    for k, block in enumerate(inputs.power):
        if block is None or not np.all(np.isfinite(wind[k])):
            continue
        p, J, state = power_model(replace(block, horizontal=True), wind[k])
        used = state == NORMAL
        slope = float(np.sum(J[used, 2]))
        if not used.any() or abs(slope) < 1e-9:
            continue
        extra = (float(np.sum(p[used])) / slope * sigma_g) ** 2
        if not block.horizontal:
            a = -np.sum(J[used, :2], axis=0) / slope
            extra += float(a @ cov[k, :2, :2] @ a)
        out[k, 2, 2] = extra
    return out


@pytest.mark.parametrize("horizontal", [False, True])
def test_the_vertical_consider_equals_its_interval_by_interval_form(horizontal):
    cfg = CFG.with_settings({"power.horizontal": horizontal})
    flight = make_flight(HEXA, lambda t: np.c_[2 + 0 * t, -1 + 0 * t, 0.5 + 0 * t], duration=8.0, seed=4)
    inputs = build_inputs(flight, HEXA, cfg, causal=True)
    rng = np.random.default_rng(2)
    wind = np.array([2.0, -1.0, 0.5]) + 0.3 * rng.normal(size=(inputs.n_states, 3))
    wind[4] = np.nan
    a = rng.normal(size=(inputs.n_states, 3, 3)) * 0.2
    cov = a @ a.transpose(0, 2, 1) + 0.01 * np.eye(3)
    ours, sigma_g = vertical(wind, cov, inputs, cfg, HEXA)
    theirs = _interval_by_interval(wind, cov, inputs, sigma_g)
    assert np.count_nonzero(theirs[:, 2, 2]) > 20 and ours[4, 2, 2] == 0.0
    # the sums over an interval's samples in another order: equal to rounding
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=0.0)
