"""The whole chain on the simulator: calibrate, fly the survey, estimate the wind, map it, score the map.

    from factorwind.mapping.pipeline import calibrate_vehicle, estimate_survey, score
    cal = calibrate_vehicle()                         # paper-training flight of generic-quad-x, seed 7, 300 s
    run = estimate_survey(seed=3, calibration=cal)    # simulate survey seed 3, estimate (online)
    wmap, m = score(run.samples)                      # map with the defaults, metrics over visited cells
    wmap, m = score(fuse(run.samples, other.samples)) # two surveys (seeds) in one map

This is what ``factorwind simulate`` → ``calibrate`` → ``estimate`` → ``map``
does, through the library (no files).  :func:`estimate_survey` also returns,
at the same times and positions, the wind the vehicle felt (``run.felt``:
field + turbulence, noiseless) and the survey's mean field (``run.steady``),
so that a map of each separates the error the estimator adds from what the
turbulence and the map model leave (``scripts/bench_map.py pipeline``,
``docs/mapping.md``).  The truth is always
:func:`~factorwind.mapping.synthetic.survey_mean_field`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from factorwind.mapping.build import MapConfig, WindMap, build_map
from factorwind.mapping.evaluate import map_metrics
from factorwind.mapping.samples import MapSamples, positions_at
from factorwind.mapping.synthetic import survey_mean_field

VEHICLE = "generic-quad-x"
"""The survey scenario's vehicle, also flown for the calibration."""
TRAIN_SEED, TRAIN_DURATION = 7, 300.0
"""The calibration flight: ``paper-training`` (yawing hover in known winds), seed and s."""
EXACT_SIGMA = 0.05
"""m/s: the σ given to the noiseless inputs (felt wind, mean field) so their factors stay well posed."""


@dataclass
class SurveyRun:
    """One simulated survey, estimated: three inputs at the same (thinned) times and positions.

    ``samples``: the estimator's wind and covariance; ``felt``: the true wind
    at the vehicle (mean field + turbulence); ``steady``: the mean field at
    the vehicle; ``estimator``: :func:`factorwind.evaluation.metrics` of the
    estimate against the felt wind (skip 5 s).
    """

    seed: int
    method: str
    samples: MapSamples
    felt: MapSamples
    steady: MapSamples
    estimator: dict


def calibrate_vehicle(seed: int = TRAIN_SEED, duration: float = TRAIN_DURATION, vehicle: str = VEHICLE):
    """:class:`~factorwind.calibration.Calibration` from a simulated ``paper-training`` flight of ``vehicle``."""
    from factorwind.calibration import calibrate
    from factorwind.sim import simulate

    flight = simulate("paper-training", vehicle=vehicle, seed=seed, duration=duration).flight()
    cal, _ = calibrate([flight])
    return cal


def estimate_survey(
    seed: int,
    calibration=None,
    method: str = "online",
    duration: float | None = None,
    thin: float | None = None,
    flight=None,
) -> SurveyRun:
    """Simulate the ``survey`` scenario (``seed``, ``duration`` s or the whole 600 s) and estimate its wind.

    ``calibration``: applied as ``factorwind estimate --calibration`` does
    (None: the vehicle file's nominal models); ``method``: online, fixed-lag
    or smooth; ``thin``: as :meth:`MapSamples.thinned`.  ``flight``: an
    already simulated survey (a :class:`~factorwind.flightlog.Flight` with
    ``/wind/truth``) instead of simulating one.
    """
    from factorwind.estimation import EstimatorConfig, SensorNoise, estimate
    from factorwind.evaluation import metrics, truth_at
    from factorwind.sim import simulate

    if flight is None:
        flight = simulate("survey", seed=seed, duration=duration).flight()
    changes = dict(calibration.config_changes()) if calibration is not None else {}
    noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
    config = EstimatorConfig(noise=noise).with_settings(changes)
    series = estimate(flight, method=method, config=config, calibration=calibration)
    truth = flight.wind_truth
    scores = metrics(series.t, series.wind, series.covariance, truth.t, truth.wind, skip=5.0)
    t_ns = flight.t0_ns + np.round(series.t * 1e9).astype(np.int64)
    keep, position = positions_at(f"survey seed {seed}", t_ns, flight.pose)
    t = series.t[keep]
    n = len(t)
    flights = np.zeros(n, dtype=np.int64)
    name = [f"survey seed {seed} ({method})"]
    est = MapSamples(t, position, series.wind[keep], series.covariance[keep], flights, name).thinned(thin)
    exact = np.tile(np.eye(3) * EXACT_SIGMA**2, (len(est), 1, 1))
    felt_wind = truth_at(truth.t, truth.wind, est.t)
    felt = MapSamples(est.t, est.position, felt_wind, exact, est.flight, ["felt wind"])
    steady = MapSamples(est.t, est.position, survey_mean_field()(est.position), exact, est.flight, ["mean field"])
    return SurveyRun(seed, method, est, felt, steady, scores)


def fuse(*samples: MapSamples) -> MapSamples:
    """Several flights' samples as one input (flight index per part: each keeps its own shared error)."""
    parts = [
        (p.t, p.position, p.wind, p.covariance, np.full(len(p), i, dtype=np.int64)) for i, p in enumerate(samples)
    ]
    cat = [np.concatenate(x) for x in zip(*parts, strict=True)]
    return MapSamples(*cat, sources=[p.sources[0] for p in samples])


def score(samples: MapSamples, config: MapConfig | None = None) -> tuple[WindMap, dict]:
    """Map ``samples`` under ``config`` and score it against the survey's mean field.

    Returns the map and :func:`~factorwind.mapping.evaluate.map_metrics`
    plus ``rmse_prior_mean``: the RMSE per axis of the constant prior mean μ
    over the same visited cells (what a map that learned nothing would score).
    """
    truth = survey_mean_field()
    wmap = build_map(samples, config)
    m = map_metrics(wmap, truth, samples.position)
    nodes = wmap.grid.node_positions()[wmap.samples[0].reshape(-1) > 0]
    m["rmse_prior_mean"] = np.sqrt(np.mean((wmap.prior_mean[0] - truth(nodes)) ** 2, axis=0)).tolist()
    return wmap, m
