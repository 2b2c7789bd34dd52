"""The power factor's compiled callback gives the numbers of the reference path (``_whitened``) bit for bit."""

from dataclasses import replace

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import W
from test_factors_gtsam import _block

from factors.power_factor import AnchoredMerit, FactorHealth, _FactorEvaluation, _whitened, freeze_states, power_factor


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


def _merit(block, operating, wind, anchor_wind):
    """Σ w_op ρ((P − P_meas) / σ₀): the Huber loss of the residuals at ``wind`` with σ (its split) at
    ``anchor_wind``, written out from the model's definition."""
    from factors.power_factor import evaluate_power

    def parts(w):
        ev = evaluate_power(block, w, horizontal_ref=operating.horizontal_ref, v_i=operating.v_i)
        sigma = np.sqrt(block.sigma_rest**2 + (block.speed_meas - ev.dp_dvh * block.vh_speed) ** 2)
        return ev.p - block.p_meas, sigma

    raw, _ = parts(wind)
    _, sigma0 = parts(anchor_wind)
    e, k = np.abs(raw / sigma0), block.huber_k
    rho = np.where(e > k, k * e - 0.5 * k * k, 0.5 * e * e)
    return float(np.sum(np.where(operating.active, 1.0, block.vrs_weight) * rho))


def test_the_anchored_error_is_the_huber_loss_with_the_last_linearisations_sigma():
    block = _variants()[1]  # Huber acting, σ split, a down-weighted state
    w0, w1 = np.array([3.0, -1.5, 0.8]), np.array([2.0, 1.0, -2.0])
    operating = freeze_states(block, w0)
    plain = power_factor(W(0), block, operating)
    merit = AnchoredMerit()
    anchored = power_factor(W(0), block, operating, anchored_error=merit)
    v0, v1 = gtsam.Values(), gtsam.Values()
    v0.insert(W(0), w0)
    v1.insert(W(0), w1)
    assert anchored.error(v1) == pytest.approx(_merit(block, operating, w1, w1), rel=1e-12)  # no linearisation yet
    plain.error(v1)  # the same evaluations in both (each factor keeps its own warm start)
    lin_a, lin_p = anchored.linearize(v0), plain.linearize(v0)
    np.testing.assert_array_equal(lin_a.jacobian()[0], lin_p.jacobian()[0])  # the same linearisation
    np.testing.assert_array_equal(lin_a.jacobian()[1], lin_p.jacobian()[1])
    assert anchored.error(v0) == pytest.approx(_merit(block, operating, w0, w0), rel=1e-12)
    merit.reset()
    expected = _merit(block, operating, w1, w0)
    assert anchored.error(v1) == pytest.approx(expected, rel=1e-12)
    assert abs(_merit(block, operating, w1, w1) - expected) > 1e-3 * expected  # σ at w1 differs
    # the same pass gives the merit anchored at w1 itself, the next linearisation's
    assert merit.difference == pytest.approx(_merit(block, operating, w1, w1) - expected, rel=1e-9)
    anchored.linearize(v1)  # a new linearisation moves the anchor
    assert anchored.error(v0) == pytest.approx(_merit(block, operating, w0, w1), rel=1e-12)


def test_the_huber_correction_removes_the_reweighted_curvature_beyond_the_threshold():
    """Beyond the threshold the Huber loss is linear in the residual: Gauss–Newton's curvature of the merit
    (finite differences of its gradient, σ held) is the reweighted one without those rows."""
    from factors.power_factor import NEWTON_KEPT

    block = _variants()[1]
    w0 = np.array([3.0, -1.5, 0.8])
    operating = freeze_states(block, w0)
    merit = AnchoredMerit()
    f = power_factor(W(0), block, operating, anchored_error=merit)
    v0 = gtsam.Values()
    v0.insert(W(0), w0)
    lin = f.linearize(v0)
    H, b = lin.jacobian()
    assert len(merit.corrections) == 1
    keys, G = merit.corrections[0]
    assert keys == [W(0)]
    e = np.abs(_FactorEvaluation(block, operating)(w0, None)[3]) / _FactorEvaluation(block, operating)(w0, None)[4]
    beyond = e > block.huber_k
    assert 0 < beyond.sum() < len(block)
    np.testing.assert_allclose(H.T @ H + G, H[~beyond].T @ H[~beyond] + NEWTON_KEPT * H[beyond].T @ H[beyond],
                               rtol=1e-10, atol=1e-12 * np.abs(H.T @ H).max())


def test_the_reweighted_step_lowers_the_anchored_error():
    """Near the solution the Gauss–Newton step of the reweighted (constant-weight) linearisation is a descent
    direction of the anchored error: its directional derivative is −‖b‖² < 0."""
    block = _variants()[1]
    w0 = np.array([3.0, -1.5, 0.8])
    anchored = power_factor(W(0), block, freeze_states(block, w0), anchored_error=AnchoredMerit())
    graph = gtsam.NonlinearFactorGraph()
    graph.add(anchored)
    graph.add(gtsam.PriorFactorVector(W(0), w0, gtsam.noiseModel.Isotropic.Sigma(3, 5.0)))
    values = gtsam.Values()
    values.insert(W(0), w0)
    delta = graph.linearize(values).optimize().at(W(0))
    e0 = graph.error(values)
    for t in (1e-3, 1e-4):
        moved = gtsam.Values()
        moved.insert(W(0), w0 + t * delta)
        assert graph.error(moved) < e0


def test_the_huber_correction_covers_the_power_gains():
    from factors.power_factor import NEWTON_KEPT

    block = _variants()[1]
    w0, gain = np.array([3.0, -1.5, 0.8]), np.linspace(0.9, 1.1, 6)
    operating = freeze_states(block, w0)
    merit = AnchoredMerit()
    f = power_factor(W(0), block, operating, gain_key=1, n_rotors=6, anchored_error=merit)
    values = gtsam.Values()
    values.insert(W(0), w0)
    values.insert(1, gain)
    lin = f.linearize(values)
    A, _ = lin.jacobian()  # [H | Hg]
    keys, G = merit.corrections[0]
    assert keys == [W(0), 1] and G.shape == (9, 9)
    out = _FactorEvaluation(block, operating)(w0, gain)
    beyond = np.abs(out[3] / out[4]) > block.huber_k
    assert 0 < beyond.sum() < len(block)
    np.testing.assert_allclose(G, -(1 - NEWTON_KEPT) * A[beyond].T @ A[beyond], rtol=1e-12,
                               atol=1e-12 * np.abs(A.T @ A).max())


@pytest.mark.parametrize("variant", range(4))
def test_the_operating_point_is_the_power_models_states_at_the_reference_bit_for_bit(variant):
    from factors.momentum import NORMAL
    from factors.power_factor import evaluate_power

    block = _variants()[variant]
    for wind in ([0.0, 0, 0], [3.0, -1.5, 0.8], [2.0, 1.0, -9.0], [-6.0, 2.0, 12.0]):
        wind = np.array(wind)
        ref = None if block.horizontal else wind[:2].copy()
        ev = evaluate_power(block, wind, horizontal_ref=ref)
        op = freeze_states(block, wind)
        np.testing.assert_array_equal(op.active, ev.state == NORMAL)
        np.testing.assert_array_equal(op.v_i, ev.v_i)
        assert (op.horizontal_ref is None) == block.horizontal
        if ref is not None:
            np.testing.assert_array_equal(op.horizontal_ref, ref)
    assert not freeze_states(block, np.array([2.0, 1.0, -9.0])).active.all()  # the climb leaves the normal state
