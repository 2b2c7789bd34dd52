"""Evaluation's own checks: covariances that are not positive definite, truths of another flight."""

from __future__ import annotations

import json

import numpy as np
import pytest

from factorwind.errors import EstimationError
from factorwind.evaluation import check_covariance, truth_mismatch


def test_a_positive_definite_covariance_passes_and_nan_rows_are_skipped():
    cov = np.tile(np.diag([0.1, 0.2, 0.3]), (5, 1, 1))
    cov[2] = np.nan
    check_covariance(np.arange(5.0), cov, "w.mcap: /wind/smoothed")


@pytest.mark.parametrize("bad", [np.diag([0.1, -0.04, 0.3]), np.array([[1, 2, 0], [2, 1, 0], [0, 0, 1.0]])])
def test_a_covariance_that_is_not_positive_definite_is_one_message(bad):
    cov = np.tile(np.eye(3) * 0.1, (5, 1, 1))
    cov[3] = bad
    with pytest.raises(EstimationError, match=r"^w.mcap: /wind/smoothed: covariance at t = 0.300 s \(sample 3\) is "
                                              r"not positive definite .*1 of 5 samples"):
        check_covariance(np.arange(5.0) / 10, cov, "w.mcap: /wind/smoothed")


def test_same_flight_full_cover_is_no_doubt():
    meta = {"source_identity": json.dumps({"scenario": "paper-validation", "seed": 1})}
    assert truth_mismatch(meta, {"scenario": "paper-validation", "seed": "1"}, (0.1, 59.9), (0.0, 60.0), 2.3) == []


def test_another_seed_and_a_huge_nees_are_named():
    meta = {"source_identity": json.dumps({"scenario": "paper-validation", "seed": 1})}
    reasons = truth_mismatch(meta, {"scenario": "paper-validation", "seed": "2"}, (0, 60), (0, 60), 448.0)
    assert reasons == ["it looks like another flight: seed 1 in the estimated flight but '2' in the truth",
                       "NEES 448 (3 ideal) agrees"]


def test_a_short_truth_and_a_lone_huge_nees():
    reasons = truth_mismatch({}, {}, (0.0, 100.0), (50.0, 200.0), 120.0)
    assert reasons[0].startswith("it covers 50.0 s of the estimate's 100.0 s")
    assert reasons[1] == "NEES 120 (3 ideal) agrees"
    assert truth_mismatch({}, {}, (0, 10), (0, 10), 120.0) == [
        "NEES 120 against 3 ideal: is the truth from the estimated flight?"]


def _errors_with(cov_true, n=4000, seed=3):
    rng = np.random.default_rng(seed)
    return rng.multivariate_normal(np.zeros(3), cov_true, size=n)


def test_nees_sees_a_wrong_correlation_that_per_axis_coverage_does_not():
    from factorwind.evaluation import format_table, metrics

    t = np.arange(4000) * 0.1
    # the errors are anti-correlated N/E (e_N ≈ −e_E); the reported covariance claims they are correlated
    true_cov = np.array([[0.04, -0.038, 0], [-0.038, 0.04, 0], [0, 0, 0.25]])
    reported = np.array([[0.04, 0.038, 0], [0.038, 0.04, 0], [0, 0, 0.25]])
    e = _errors_with(true_cov)
    truth = np.zeros((len(t), 3)) + [3.0, -1.0, 0.0]
    m = metrics(t, truth + e, np.tile(reported, (len(t), 1, 1)), t, truth, skip=0.0)
    assert min(m["coverage_2sigma"]) > 0.93  # every axis alone looks right
    assert m["nees_horizontal"] > 10 and m["nees"] > 10  # the N/E combination is far off
    assert 0.8 < m["nees_vertical"] < 1.2
    honest = metrics(t, truth + e, np.tile(true_cov, (len(t), 1, 1)), t, truth, skip=0.0)
    assert 1.8 < honest["nees_horizontal"] < 2.2 and 2.7 < honest["nees"] < 3.3
    table = format_table({"/wind/estimate": m})
    assert "NEES h" in table and "3-D" in table
    row = table.splitlines()[2].split()
    assert f"{m['nees_horizontal']:.2f}" in row and f"{m['nees']:.2f}" in row
