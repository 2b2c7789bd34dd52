"""scripts/bench_flight_criterion.py: the per-flight criterion, honest correlated draws and what is measured on them."""

import bench_flight_criterion as bench
import numpy as np
import pytest


def test_judge_counts_coverage_and_nees_against_known_errors():
    K = 100
    P = np.broadcast_to(np.diag([0.04, 0.01]), (K, 2, 2))  # σ 0.2 / 0.1 m/s
    e = np.zeros((K, 2))
    e[:5, 0] = 0.5  # 5 % outside 2σ on N
    j = bench.judge(e, P)
    assert j["cover"] == pytest.approx([0.95, 1.0])
    assert float(j["nees"]) == pytest.approx(5 * 0.25 / 0.04 / K)
    assert not j["ok"]  # E covered 1.00 > 0.99 and NEES 0.31 < 1
    e[:, 1] = 0.1 * np.where(np.arange(K) % 20 == 0, 2.5, 1.2)  # 5 % outside on E too
    j = bench.judge(e, P)
    assert j["cover"] == pytest.approx([0.95, 0.95])
    assert bool(j["ok"]) == (1.0 <= float(j["nees"]) <= 3.0)


def test_correlated_draws_have_unit_variance_the_lag1_rho_and_the_constant_share():
    rng = np.random.default_rng(1)
    z = bench.correlated_draws(rng, 4000, 200, const=0.3, rho=0.6)
    assert np.var(z) == pytest.approx(1.0, abs=0.05)
    means = z.mean(axis=1)
    # the per-flight mean holds the constant's 0.3 plus the AR(1)'s mean variance 0.7 (1+ρ)/((1−ρ) n)
    assert np.var(means) == pytest.approx(0.3 + 0.7 * 1.6 / (0.4 * 200), rel=0.1)
    about = z - means[:, None, :]
    rho = np.mean(np.sum(about[:, 1:] * about[:, :-1], axis=1) / np.sum(about**2, axis=1))
    assert rho == pytest.approx(0.6, abs=0.03)
    with pytest.raises(ValueError, match="const"):
        bench.correlated_draws(rng, 1, 10, const=1.5, rho=0.0)


def test_honest_errors_have_the_reported_covariance_and_nees_two():
    rng = np.random.default_rng(2)
    P = np.broadcast_to(np.array([[0.04, 0.018], [0.018, 0.01]]), (50, 2, 2))
    e = bench.honest_errors(rng, P, 4000, const=0.0, rho=0.0)
    assert np.cov(e.reshape(-1, 2).T) == pytest.approx(P[0], abs=0.002)
    assert float(np.mean(bench.judge(e, np.broadcast_to(P, (4000,) + P.shape))["nees"])) == pytest.approx(2.0, abs=0.03)


def test_pass_rate_falls_with_a_per_flight_constant_and_with_correlation():
    rng = np.random.default_rng(3)
    P = np.broadcast_to(np.eye(2), (290, 2, 2))
    white = bench.pass_rate(rng, P, 3000, 0.0, 0.0)["ok"]
    correlated = bench.pass_rate(rng, P, 3000, 0.0, 0.9)["ok"]
    constant = bench.pass_rate(rng, P, 3000, 0.5, 0.0)["ok"]
    assert white > 0.98
    assert correlated < white - 0.1
    assert constant < 0.5


def test_pooled_constant_share_recovers_a_known_share():
    rng = np.random.default_rng(4)
    z = bench.correlated_draws(rng, 400, 290, const=0.2, rho=0.5)
    figures = [bench.measure(z[i], lag=5) for i in range(len(z))]
    assert bench.pooled_constant_share(figures) == pytest.approx(0.2 / (0.2 + 0.8), abs=0.06)
    assert np.mean([f["rho"] for f in figures]) < 0.5  # about the flight's own mean, slightly low
    # the 1 s lag's ρ needs an autocorrelation above its noise (≈ 1/√n) there: long memory
    slow = bench.correlated_draws(rng, 400, 290, const=0.0, rho=0.85)
    assert np.mean([bench.measure(z, lag=5)["rho_lag"] for z in slow]) == pytest.approx(0.85, abs=0.03)


def test_own_rows_judge_the_whole_flight_and_each_60_s_window():
    t = np.arange(0, 160, 0.2)
    e = np.zeros((len(t), 3))
    e[:, :2] = np.where((np.arange(len(t)) % 20 == 0)[:, None], 0.25, 0.1)
    P = np.broadcast_to(np.eye(3) * 0.01, (len(t), 3, 3)).copy()
    P[t >= 65] *= 100  # the second window's σ ten times too wide
    rows = bench.own_rows({"online.t": t, "online.e": e, "online.P": P}, "online")
    assert [label for label, _ in rows] == ["whole", "5-65 s", "65-125 s"]
    assert rows[1][1]["cover"] == pytest.approx([0.95, 0.95])
    assert bool(rows[1][1]["ok"])
    assert not rows[2][1]["ok"]
