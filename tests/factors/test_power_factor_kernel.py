"""The power factor's compiled callback gives the numbers of the reference path (``_whitened``) bit for bit."""

from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import W
from test_factors_gtsam import _block

from factors.power_factor import FactorHealth, _FactorEvaluation, _whitened, freeze_states, power_factor


def _variants():
    blk, *_ = _block(seed=4, n_samples=5, tilt=0.6)
    rng = np.random.default_rng(9)
    # noisy measurements, a few far off (the Huber loss acts), every σ split, rotor indices for a gain
    noisy = replace(blk, p_meas=blk.p_meas * rng.normal(1.0, 0.05, len(blk)), huber_k=1.345,
                    rotor=np.tile(np.arange(6), 5), sigma_rest=np.full(len(blk), 0.4),
                    speed_meas=rng.normal(0.0, 0.3, len(blk)), vh_speed=np.full(len(blk), 0.01), vrs_weight=0.1)
    return [blk, noisy, replace(noisy, horizontal=False), replace(noisy, sigma_rest=None)]


@pytest.mark.parametrize("variant", range(4))
@pytest.mark.parametrize("frozen", [False, True])
def test_compiled_callback_equals_the_reference_over_a_sequence_of_iterates(variant, frozen):
    block = _variants()[variant]
    # a descent into strong climb (vortex-ring and windmill states) and back
    winds = [np.array(w) for w in ([0.0, 0, 0], [3.0, -1.5, 0.8], [2.0, 1.0, -9.0], [-6.0, 2.0, 12.0], [1, 1, 1])]
    operating = freeze_states(block, winds[1]) if frozen else None
    gains = [None, np.linspace(0.9, 1.1, 6)] if block.rotor is not None else [None]
    for gain in gains:
        fused = _FactorEvaluation(block, operating)
        warm = None if operating is None else operating.v_i
        for wind in winds:
            e, H, Hg, warm = _whitened(block, wind, gain, operating, warm)
            got = fused(wind, gain)
            assert got is not None
            np.testing.assert_array_equal(got[0], e)
            np.testing.assert_array_equal(got[1], H)
            if gain is None:
                assert got[2] is None
            else:
                np.testing.assert_array_equal(got[2], Hg)


def test_a_short_gain_vector_or_a_non_finite_wind_is_a_counted_failure():
    block = _variants()[1]
    health = FactorHealth()
    f = power_factor(W(0), block, gain_key=1, n_rotors=6, health=health)
    values = gtsam.Values()
    values.insert(W(0), np.array([1.0, 0.0, 0.0]))
    values.insert(1, np.ones(4))  # rotors 4 and 5 have no gain
    assert np.all(f.unwhitenedError(values) == 0.0) and health.failures == 1
    values.update(1, np.ones(6))
    values.update(W(0), np.array([np.nan, 0.0, 0.0]))
    assert np.all(f.unwhitenedError(values) == 0.0) and health.failures == 2
    values.update(W(0), np.array([1.0, 0.0, 0.0]))
    assert np.any(f.unwhitenedError(values) != 0.0) and health.failures == 2
