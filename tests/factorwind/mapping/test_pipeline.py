"""A map of the real estimator's output: calibrate, fly a short survey, estimate online, map, score.

Everything is simulated here (about 15 s): a 40 s calibration flight of the
survey's vehicle, the first 90 s of the survey (three lines at 10 m, one
2-D layer), the online estimate with the calibration, a map at 5 m.  Seed
11 was not used to tune anything.
"""

import numpy as np
import pytest

from factorwind.mapping import MapConfig
from factorwind.mapping.pipeline import calibrate_vehicle, estimate_survey, score

pytestmark = pytest.mark.slow  # a simulated survey estimated and mapped: ~20 s


@pytest.fixture(scope="module")
def short_survey():
    cal = calibrate_vehicle(duration=40.0)
    run = estimate_survey(seed=11, calibration=cal, duration=90.0)
    wmap, m = score(run.samples, MapConfig(resolution=5.0))
    return run, wmap, m


def test_map_of_estimated_short_survey_is_honest(short_survey):
    run, wmap, m = short_survey
    assert wmap.grid.ndim == 2 and m["visited_cells"] >= 30, m
    # σ grows with the distance from the flight path, towards the prior σ
    sig = [np.mean(b[3][:2]) for b in m["sigma_by_distance"]]
    assert len(sig) >= 4 and all(b > a for a, b in zip(sig, sig[1:], strict=False)), sig
    assert sig[0] < 0.6 and sig[-1] > 1.5, sig
    # visited cells: every error inside 4σ, the 2σ coverage plausible for honest σ
    nodes = wmap.grid.node_positions()
    visited = wmap.samples[0].reshape(-1) > 0
    from factorwind.mapping.synthetic import survey_mean_field

    err = wmap.mean[0].reshape(-1, 3)[visited] - survey_mean_field()(nodes[visited])
    z = np.abs(err) / wmap.sigma[0].reshape(-1, 3)[visited]
    assert z.max() < 4.0, z.max()
    assert 0.80 <= m["coverage_2sigma"] <= 0.995, m  # seeds 11-13: 0.93, 0.94, 0.85
    # the map learned the field: horizontally better than its constant prior mean
    assert np.hypot(*m["rmse"][:2]) < 0.85 * np.hypot(*m["rmse_prior_mean"][:2]), m
    assert max(m["rmse"]) < 0.6, m


def test_estimator_output_is_what_the_map_got(short_survey):
    run, _, _ = short_survey
    # the estimate is close to the wind the vehicle felt, and its samples are thinned and placed on the path
    assert max(run.estimator["rmse"]) < 0.4, run.estimator
    assert len(run.samples) == len(run.felt) == len(run.steady)
    assert np.all(np.diff(run.samples.t) > 0.3)  # 5 Hz online estimates thinned to one per 0.4 s
    assert np.allclose(run.samples.position, run.felt.position)
    assert -11.0 < np.median(run.samples.position[:, 2]) < -9.0  # the survey's first lines, at 10 m
