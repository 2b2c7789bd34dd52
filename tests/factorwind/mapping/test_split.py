"""The map solved in two halves joined on their separator equals the one-elimination map."""

import numpy as np
import pytest

from factorwind.mapping import MapConfig
from factorwind.mapping.build import build_map, solve_bin
from factorwind.mapping.graph import Subset, graph_of, layout
from factorwind.mapping.split import A, B, S, plan_split, side_subset, solve_split
from factorwind.mapping.synthetic import survey_samples


@pytest.fixture(scope="module")
def bin_inputs():
    """A 60 s simulated survey on its default grid, with the shared turbulence error (knots) on."""
    samples = survey_samples(seed=3, duration=60.0)
    wmap = build_map(samples, MapConfig(resolution=4.0))  # only for its grid, prior and turbulence model
    return wmap.grid, wmap.prior, wmap.turbulence, samples


def test_every_factor_lies_on_its_side_and_the_separator(bin_inputs):
    grid, prior, turb, samples = bin_inputs
    lay = layout(grid, turb, samples)
    split = plan_split(grid, lay)
    assert split is not None and 0 < len(split.separator) < lay.n_keys / 4
    assert (split.side[grid.n_nodes:] == S).any()  # some knots are read from both sides
    total = graph_of(grid, prior, turb, lay, Subset()).size()
    sizes = 0
    for which in (A, B):
        graph = graph_of(grid, prior, turb, lay, side_subset(grid, lay, split, which))
        sizes += graph.size()
        for i in range(graph.size()):
            sides = set(split.side[list(graph.at(i).keys())].tolist())
            assert sides <= {which, S}, f"side {which} factor {i} touches {sides}"
    assert sizes == total  # the halves hold every factor once


def test_split_solution_equals_the_whole_elimination(bin_inputs):
    grid, prior, turb, samples = bin_inputs
    mean, cov, _, _ = solve_bin(grid, prior, turb, samples)
    lay = layout(grid, turb, samples)
    m, c = solve_split(grid, prior, turb, lay, plan_split(grid, lay))
    assert np.isfinite(m).all() and np.isfinite(c).all()
    np.testing.assert_allclose(m, mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(c, cov, rtol=0, atol=1e-9)


def test_a_grid_too_narrow_to_cut_is_not_split(bin_inputs):
    grid, _, turb, samples = bin_inputs
    from factorwind.mapping.grid import Grid

    narrow = Grid(grid.origin, grid.spacing, (5, 5, grid.shape[2]))
    assert plan_split(narrow, layout(narrow, turb, samples)) is None
