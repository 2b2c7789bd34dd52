"""The online estimators' fixed-lag smoother: its factor list is bounded by the window, not the flight."""

import gtsam
import numpy as np

from factorwind.estimation import EstimatorConfig
from factorwind.estimation.online import new_fixed_lag_smoother


def factor_slots_after(n_states: int) -> int:
    solver = EstimatorConfig().solver
    smoother = new_fixed_lag_smoother(solver)
    noise = gtsam.noiseModel.Isotropic.Sigma(3, 0.5)
    for k in range(n_states):
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        if k == 0:
            graph.add(gtsam.PriorFactorVector(k, np.zeros(3), noise))
        else:
            graph.add(gtsam.BetweenFactorVector(k - 1, k, np.zeros(3), noise))
            graph.add(gtsam.PriorFactorVector(k, np.full(3, 0.1 * k), noise))
        values.insert(k, np.zeros(3))
        smoother.update(graph, values, {k: 0.2 * k})
    return smoother.getFactors().size()


def test_the_window_reuses_the_slots_of_the_factors_it_marginalises():
    short, long = factor_slots_after(100), factor_slots_after(1000)
    assert long == short  # without slot reuse: 275 and 2962 slots (about 3 more per state)
