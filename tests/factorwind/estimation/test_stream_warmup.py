"""The live session's warm-up: a throwaway hover run that never fails the session."""

from dataclasses import replace

from factorwind.estimation import EstimatorConfig
from factorwind.estimation.stream_warmup import warm_up
from factorwind.vehicle import bundled_vehicle

HEXA = bundled_vehicle("tomic2016-hexa")


def test_warm_up_estimates_a_hover_with_either_source_set():
    assert warm_up(HEXA, EstimatorConfig()) is True
    assert warm_up(HEXA, EstimatorConfig().with_settings({"sources": ("drag",)})) is True


def test_what_cannot_serve_the_hover_is_left_to_the_real_data():
    # no exception: the real estimator reports these with its own one-line errors
    assert warm_up(replace(HEXA, mass=float("nan")), EstimatorConfig()) is False
    assert warm_up(HEXA, EstimatorConfig().with_settings({"drag.model": "rbf"})) is False  # not offered online
