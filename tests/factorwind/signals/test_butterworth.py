"""The compiled Butterworth filters and the numpy slerp against scipy's (which the estimator no longer imports)."""

from types import SimpleNamespace

import numpy as np
import pytest

from factorwind.signals.butterworth import butter2, causal_lowpass, steady_state, zero_phase_lowpass
from factorwind.signals.interpolation import pose_at

signal = pytest.importorskip("scipy.signal")
transform = pytest.importorskip("scipy.spatial.transform")


@pytest.mark.parametrize("wn", [0.01, 0.048, 0.3, 0.95])
def test_design_is_scipys(wn):
    b, a = signal.butter(2, wn)
    b2, a2 = butter2(wn)
    np.testing.assert_allclose(b2, b, rtol=1e-13, atol=0)
    np.testing.assert_allclose(a2, a, rtol=1e-13, atol=0)
    np.testing.assert_allclose(np.r_[b2, a2], signal.butter(2, wn, output="sos")[0], rtol=1e-13)
    np.testing.assert_allclose(steady_state(b2, a2), signal.lfilter_zi(b, a), rtol=1e-12)


def test_filters_are_scipys_on_multichannel_signals():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(3000, 6, 3)).cumsum(axis=0)
    wn = 0.048
    b, a = signal.butter(2, wn)
    causal = signal.lfilter(b, a, x, axis=0, zi=signal.lfilter_zi(b, a).reshape(-1, 1, 1) * x[0])[0]
    scale = np.abs(x).max()
    np.testing.assert_allclose(causal_lowpass(x, wn), causal, rtol=0, atol=1e-12 * scale)
    zero = signal.sosfiltfilt(signal.butter(2, wn, output="sos"), x, axis=0)
    np.testing.assert_allclose(zero_phase_lowpass(x, wn), zero, rtol=0, atol=1e-12 * scale)
    short = rng.normal(size=10)
    np.testing.assert_allclose(zero_phase_lowpass(short, 0.3),
                               signal.sosfiltfilt(signal.butter(2, 0.3, output="sos"), short), atol=1e-12)
    with pytest.raises(ValueError, match="more than 9"):
        zero_phase_lowpass(short[:9], 0.3)
    with pytest.raises(ValueError, match="Nyquist"):
        butter2(1.0)


def test_slerp_is_scipys_along_the_shorter_arc():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(40, 4))
    q[::3] *= -1  # the same attitudes with the other sign: the shorter arc must not change
    t_src = np.cumsum(rng.uniform(0.005, 0.02, 40))
    t = np.r_[rng.uniform(t_src[0], t_src[-1], 500), t_src]
    pose = SimpleNamespace(t=t_src, orientation=q, position=np.zeros((40, 3)), velocity=np.zeros((40, 3)),
                           angular_velocity=None)
    rot = transform.Rotation.from_quat(q, scalar_first=True)
    want = transform.Slerp(t_src, rot)(t).as_matrix()
    np.testing.assert_allclose(pose_at(pose, t).R_bn, want, rtol=0, atol=1e-14)
    # a pose that does not turn: no 0/0 in the interpolation
    still = SimpleNamespace(**{**vars(pose), "orientation": np.tile([1.0, 0, 0, 0], (40, 1))})
    np.testing.assert_array_equal(pose_at(still, t).R_bn, np.broadcast_to(np.eye(3), (len(t), 3, 3)))
