"""Reference trajectories: hover with scheduled yaw rate, straight waypoint legs."""

import numpy as np
import pytest

from factorwind.sim import trajectory


def test_hover_yaw_is_the_integral_of_its_rate():
    t = np.arange(0, 20, 0.002)
    ref = trajectory.hover(
        t, (1, 2, -3), yaw0=0.5, rate_times=(0, 10), rates=(0.4, -0.2), rate_ramps=2
    )
    assert ref.yaw_rate[0] == 0.4 and ref.yaw_rate[-1] == -0.2
    np.testing.assert_allclose(np.gradient(ref.yaw, t)[10:-10], ref.yaw_rate[10:-10], atol=1e-3)
    assert ref.yaw[0] == 0.5
    np.testing.assert_allclose(ref.position, [[1, 2, -3]] * len(t))
    assert not ref.velocity.any() and not ref.acceleration.any()


def test_waypoints_fly_through_every_point_within_the_limits():
    pts = np.array([[0, 0, -10], [30, 0, -10], [30, 2, -10], [30, 2, -15]], dtype=float)
    total = trajectory.duration_of_waypoints(pts, speed=4.0, accel=1.5)
    t = np.arange(0, total + 5, 0.002)
    ref = trajectory.waypoints(t, pts, speed=4.0, accel=1.5)
    for p in pts:
        assert np.min(np.linalg.norm(ref.position - p, axis=1)) < 1e-3
    np.testing.assert_allclose(ref.position[-1], pts[-1], atol=1e-12)
    speed = np.linalg.norm(ref.velocity, axis=1)
    assert speed.max() == pytest.approx(4.0)
    assert np.linalg.norm(ref.acceleration, axis=1).max() == pytest.approx(1.5)
    np.testing.assert_allclose(
        np.gradient(ref.position, t, axis=0)[1:-1], ref.velocity[1:-1], atol=4e-3
    )
    assert not ref.velocity[t > total + 0.01].any()


def test_figure_eight_derivatives_are_exact():
    import numpy as np

    from factorwind.sim import trajectory

    t = np.arange(0, 16, 0.001)
    ref = trajectory.figure_eight(t, (1.0, 2.0, -2.0), across=1.5, vertical=0.75, period=8.0, heading=0.5, yaw=3.0)
    np.testing.assert_allclose(np.gradient(ref.position, t, axis=0)[1:-1], ref.velocity[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(ref.velocity, t, axis=0)[1:-1], ref.acceleration[1:-1], atol=1e-5)
    across = np.array([-np.sin(0.5), np.cos(0.5), 0.0])
    side = (ref.position - (1.0, 2.0, -2.0))[:, :2] @ across[:2] / 1.5
    np.testing.assert_allclose(side, np.sin(np.pi / 4 * t), atol=1e-12)
    assert np.all(ref.yaw == 3.0) and np.all(ref.yaw_rate == 0.0)
