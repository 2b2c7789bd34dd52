"""Writing vehicle files: complete, commented, and loading back to the same vehicle."""

import dataclasses

import numpy as np
import pytest

from factorwind.vehicle import (
    bundled_names,
    bundled_vehicle,
    load_vehicle,
    template_names,
    template_path,
    vehicle_from_toml,
)
from factorwind.vehicle.fields import DRAG, ROTOR, TOP, UNCERTAINTY
from factorwind.vehicle.model import Uncertainty
from factorwind.vehicle.render import header_of, render_vehicle


def assert_same_vehicle(a, b):
    for f in dataclasses.fields(a):
        if f.name in ("source", "text", "rotors", "drag"):
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert (x is None) == (y is None), f.name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=f.name)
    np.testing.assert_array_equal(a.drag.linear, b.drag.linear)
    for s in DRAG:
        np.testing.assert_array_equal(getattr(a.drag, s.key), getattr(b.drag, s.key))
    assert len(a.rotors) == len(b.rotors)
    for ra, rb in zip(a.rotors, b.rotors, strict=True):
        for f in dataclasses.fields(ra):
            x, y = getattr(ra, f.name), getattr(rb, f.name)
            assert (x is None) == (y is None), f.name
            if x is not None:
                np.testing.assert_array_equal(x, y, err_msg=f.name)


@pytest.mark.parametrize("name", bundled_names() + [f"template:{t}" for t in template_names()])
def test_round_trip(name):
    v = load_vehicle(template_path(name[9:])) if name.startswith("template:") else bundled_vehicle(name)
    text = render_vehicle(v, ["a header line"])
    assert_same_vehicle(v, vehicle_from_toml(text, "again.toml"))
    assert text.startswith("# a header line\n")
    assert max(len(line) for line in text.splitlines()) <= 120
    for spec in TOP[1:] + DRAG + UNCERTAINTY + ROTOR:  # every field is written, with what it means the first time
        assert f"# {spec.key}: " in text, spec.key


def test_missing_fields_are_written_commented_out_and_load_back_missing():
    v = load_vehicle(template_path("quad-x"))
    rotors = tuple(dataclasses.replace(r, k_q0=None, figure_of_merit=None, max_speed=None) for r in v.rotors)
    drag_only = dataclasses.replace(v, rotors=rotors, body_inertia=None)
    text = render_vehicle(drag_only, notes={"rotor.k_q0": "ask the motor's data sheet", "mass": "weighed"})
    assert "# k_q0 = 0.0  # ask the motor's data sheet" in text and "mass = 1.5  # weighed" in text
    assert "# inertia = [0.0, 0.0, 0.0]  # not set" in text
    again = vehicle_from_toml(text, "again.toml")
    assert_same_vehicle(drag_only, again)
    assert again.missing(("drag",)) == [] and again.missing(("power",))


def test_header_is_carried_over_without_the_preamble():
    text = render_vehicle(bundled_vehicle("generic-quad-x"), ["first", "  second"])
    assert header_of(text) == ["first", "  second"]


def test_full_matrices_round_trip():
    v = bundled_vehicle("tomic2016-hexa")
    D = np.array([[-1.5e-4, 2e-6, 0.0], [1e-6, -1.4e-4, 3e-7], [0.0, -2e-6, -5e-5]])
    J = np.array([[0.027, 0.001, 0.0], [0.001, 0.025, 0.0], [0.0, 0.0, 0.028]])
    v = dataclasses.replace(v, body_inertia=J, drag=dataclasses.replace(v.drag, linear=D))
    again = vehicle_from_toml(render_vehicle(v), "full.toml")
    np.testing.assert_array_equal(again.drag.linear, D)
    np.testing.assert_array_equal(again.inertia, J)


def test_stated_uncertainty_round_trips_and_unstated_is_written_commented_out():
    v = bundled_vehicle("generic-quad-x")
    text = render_vehicle(v)
    assert "[uncertainty]" in text and "# drag_scale_sigma = 0.0  # not set" in text
    assert vehicle_from_toml(text, "again.toml").uncertainty == Uncertainty()
    stated = dataclasses.replace(v, uncertainty=Uncertainty(drag_scale_sigma=0.12, force_bias_sigma=0.03))
    assert vehicle_from_toml(render_vehicle(stated), "again.toml").uncertainty == stated.uncertainty
