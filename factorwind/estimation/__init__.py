"""The factor-graph wind estimator: online (iSAM2 fixed-lag), fixed-lag and offline smoothing.

    from factorwind.estimation import EstimatorConfig, estimate
    series = estimate(flight, method="online", config=EstimatorConfig(sources=("power", "drag")))
    series.t, series.wind, series.covariance     # (K,), (K,3) NED m/s, (K,3,3) (m/s)²
    series.summary                               # a GraphSummary: counts, calibration states, timing

The graph holds one wind variable W(k) (NED, m/s) per wind-state interval
(``EstimatorConfig.state_rate``), a rotor-power factor over all rotors and ESC
samples of the interval, a drag factor over its IMU samples, and the wind
process between consecutive states.  ``docs/architecture.md`` follows one
sample through the modules; ``docs/estimator.md`` explains the models.

Samples that arrive one by one (onboard, or from a live bus) go to
:class:`~factorwind.estimation.stream.OnlineEstimator` instead: push IMU, ESC
and pose samples, pull the wind and its covariance after every update.
"""

from factorwind.estimation.config import EstimatorConfig, SensorNoise
from factorwind.estimation.run import METHODS, estimate
from factorwind.estimation.series import WindSeries
from factorwind.estimation.stream import Estimate, OnlineEstimator
from factorwind.estimation.summary import GraphSummary, RunSummary

__all__ = ["EstimatorConfig", "SensorNoise", "WindSeries", "estimate", "METHODS", "OnlineEstimator", "Estimate",
           "GraphSummary", "RunSummary"]
