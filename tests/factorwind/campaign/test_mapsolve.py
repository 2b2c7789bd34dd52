"""The campaign's map halves on two Dask workers: the same bin as one elimination, and a fallback that always maps."""

import numpy as np
import pytest

from factorwind.mapping import MapConfig
from factorwind.mapping.build import build_map, solve_bin
from factorwind.mapping.synthetic import survey_samples


@pytest.fixture(scope="module")
def bin_inputs():
    samples = survey_samples(seed=5, duration=60.0)
    wmap = build_map(samples, MapConfig(resolution=4.0))
    return wmap.grid, wmap.prior, wmap.turbulence, samples


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as c, \
            distributed.Client(c) as cl:
        yield cl


def _solver(client, monkeypatch):
    from factorwind.campaign import mapsolve

    monkeypatch.setattr(mapsolve, "MIN_NODES", 0)  # the test grid is small
    workers = sorted(client.scheduler_info()["workers"])
    assert len(workers) == 2
    return mapsolve, mapsolve.two_worker_solver(client, workers)


def test_two_worker_bin_equals_the_one_elimination(bin_inputs, client, monkeypatch):
    grid, prior, turb, samples = bin_inputs
    mapsolve, solve = _solver(client, monkeypatch)
    mean, cov, mu, _ = solve_bin(grid, prior, turb, samples)
    m, c, mu2, seconds = solve(grid, prior, turb, samples)
    np.testing.assert_array_equal(mu2, mu)
    np.testing.assert_allclose(m, mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c, cov, rtol=0, atol=1e-9)
    assert not np.array_equal(c, cov)  # it did run split (floating order differs), not the fallback
    assert set(seconds) == {"build", "solve", "marginals"}
    assert not mapsolve._HELD  # in-process workers: every tree was taken back


def test_a_lost_half_falls_back_to_the_client(bin_inputs, client, monkeypatch):
    grid, prior, turb, samples = bin_inputs
    mapsolve, solve = _solver(client, monkeypatch)

    def lost(n_nodes, split, separator, which, job):
        raise KeyError((job, which))  # as on a worker that restarted between the two steps

    monkeypatch.setattr(mapsolve, "walk_task", lost)
    mean, cov, _, _ = solve_bin(grid, prior, turb, samples)
    m, c, _, _ = solve(grid, prior, turb, samples)
    np.testing.assert_array_equal(m, mean)  # solved in the client exactly as the map verb does
    np.testing.assert_array_equal(c, cov)
