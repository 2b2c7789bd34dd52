"""Online, the horizontal σ widens where the drag fixes' innovations show a front the walk did not allow, and
only there."""

import numpy as np
from synthetic import make_flight

from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")
# the synthetic drag is the file's exactly and it has no force bias: floors at the sensor level, as a calibration's fit
# residuals would be, and no force-bias state or consider
CFG = EstimatorConfig(noise=SensorNoise(accel=0.05, current=0.05, rotor_speed=1.0, velocity=0.01),
                      sources=("drag",)).with_settings(
    {"drag.sigma": (0.01, 0.01, 1.0), "drag.sigma_rel": 0.0, "calibration.model_drag_scale_sigma": 0.0,
     "calibration.model_drag_area_sigma": 0.0, "calibration.states": (), "calibration.accel_bias_sigma": 0.0,
     # the consistency tests widen a lagging front's σ too (by their own test): this is the widening alone
     "consistency.enabled": False})
FRONT = 10.0  # s


def front(t):
    """Steady 3 m/s from the south-east, then at FRONT a step of 2.5 m/s north and −2 m/s east."""
    after = (t >= FRONT).astype(float)
    return np.c_[3 + 2.5 * after, -2 - 2.0 * after, 0.2 + 0 * t]


def _runs(wind_fn, seed):
    # a steady walk without the Huber kernel: the front is far outside what the process model allows
    flight = make_flight(HEXA, wind_fn, duration=20.0, seed=seed)
    cfg = CFG.with_settings({"wind.q_horizontal": 0.05, "wind.huber_k": None})
    plain = estimate(flight, method="online", config=cfg, vehicle=HEXA)
    widened = estimate(flight, method="online", config=cfg.with_settings({"wind.widen_window": 2.0}), vehicle=HEXA)
    return plain, widened


def test_a_front_widens_the_online_sigma_where_the_estimate_lags():
    plain, widened = _runs(front, seed=4)
    np.testing.assert_array_equal(plain.wind, widened.wind)  # the estimate itself is the same
    t = plain.t
    outside = (np.abs(plain.wind[:, :2] - front(t)[:, :2]) > 2 * plain.sigma[:, :2]) & (t > FRONT)[:, None]
    assert outside.sum() >= 3  # the walk does not allow the step: the estimate lags, and its σ does not say so
    assert np.all(widened.sigma[:, :2][outside] > 1.5 * plain.sigma[:, :2][outside])
    err = np.abs(widened.wind[:, :2] - front(t)[:, :2])[outside]
    assert np.mean(err < 2 * widened.sigma[:, :2][outside]) >= 0.5  # most of them now inside 2σ
    before = (t > 3) & (t < FRONT)
    np.testing.assert_allclose(widened.sigma[before], plain.sigma[before])  # causal: nothing before the front
    assert 0 < widened.summary.considered.widened < 0.5
    assert plain.summary.considered.widened is None

    def nees(s, keep):
        e = s.wind[keep, :2] - front(s.t[keep])[:, :2]
        return np.mean(np.einsum("ki,kij,kj->k", e, np.linalg.inv(s.covariance[keep, :2, :2]), e))

    after = (t > FRONT) & (t < FRONT + 4)
    assert nees(widened, after) < 0.2 * nees(plain, after)


def test_a_steady_wind_is_hardly_widened():
    plain, widened = _runs(lambda t: np.c_[3 + 0 * t, -2 + 0 * t, 0.2 + 0 * t], seed=5)
    assert widened.summary.considered.widened < 0.1
    keep = plain.t > 3
    assert np.median(widened.sigma[keep, :2] / plain.sigma[keep, :2]) == 1.0
