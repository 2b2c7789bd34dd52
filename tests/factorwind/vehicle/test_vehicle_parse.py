"""Reading vehicle files: every problem at once, unknown names with a suggestion, fields required by use."""

from pathlib import Path

import numpy as np
import pytest

from factorwind.errors import VehicleError
from factorwind.vehicle import (
    VehicleProblems,
    bundled_names,
    bundled_vehicle,
    bundled_vehicle_path,
    load_vehicle,
    template_names,
    template_path,
    vehicle_from_toml,
)
from factorwind.vehicle.parse import suggestion

BASE = bundled_vehicle_path("generic-quad-x").read_text()
REPO = Path(__file__).resolve().parents[3]


def _problems(text, source="v.toml"):
    with pytest.raises(VehicleProblems) as info:
        vehicle_from_toml(text, source)
    return info.value


def _drop(text, *keys):
    """The file without every line that sets one of ``keys``."""
    return "\n".join(line for line in text.splitlines() if line.split("=")[0].strip() not in keys) + "\n"


def test_every_problem_is_reported_at_once_each_with_its_field():
    text = BASE.replace("c_t = 0.0048", "c_t = -1", 1).replace("c_q = 4.4223e-04", 'c_q = "small"', 1)
    text = text.replace("k_q0 = 1.038e-2", "k_q0 = 0", 1).replace("mass = 1.5", "mass = 0")
    err = _problems(text)
    assert len(err.problems) == 4
    msg = str(err)
    assert msg.startswith("v.toml: 4 problems:")
    for path in ("mass", "rotor[0].c_t", "rotor[0].c_q", "rotor[0].k_q0"):
        assert f"field '{path}'" in msg
    assert "v.toml" in err.summary() and "(and 3 more)" in err.summary() and "\n" not in err.summary()


def test_the_issue_file_with_C_T_thrust_axis_and_a_rotorpy_table_is_rejected():
    # a file that used to load with zero drag: every foreign name is now an error with the nearest valid one
    text = BASE.replace("c_t = 0.0048", "C_T = 0.0048", 1).replace("axis = [0.0, 0.0, -1.0]",
                                                                     "thrust_axis = [0.0, 0.0, -1.0]", 1)
    text = text.replace("[drag]", "[rotorpy]\narm_length = 0.2\n\n[drag]")
    msg = str(_problems(text))
    assert "rotor[0]: 'C_T': unknown field; did you mean 'c_t'?" in msg
    assert "rotor[0]: 'thrust_axis': unknown field; did you mean 'axis'?" in msg
    assert "'rotorpy': unknown table" in msg
    assert "field 'rotor[0].c_t': expected a value (the field is required)" in msg


@pytest.mark.parametrize("key, known, expected", [
    ("C_T", ["c_t", "c_q"], "c_t"), ("figure_of_merrit", ["figure_of_merit", "inertia"], "figure_of_merit"),
    ("Mass", ["mass", "name"], "mass"), ("zzz", ["mass", "name"], None), ("rotor_diameter", ["diameter"], "diameter"),
])
def test_suggestion(key, known, expected):
    assert suggestion(key, known) == expected


def test_unknown_drag_field_and_single_bracket_rotor():
    msg = str(_problems(BASE.replace("px4_mcoef = 0.15", "px4_mcoeff = 0.15")))
    assert "drag: 'px4_mcoeff': unknown field; did you mean 'px4_mcoef'?" in msg
    single = BASE.split("[[rotor]]")[0] + "[rotor]\n" + BASE.split("[[rotor]]")[1]
    assert "double brackets" in str(_problems(single))


def test_a_drag_only_file_needs_no_motor_figure_of_merit_inertia_c_q_or_spin():
    text = _drop(BASE, "k_q0", "k_q1", "inertia", "figure_of_merit", "c_q", "spin")
    v = vehicle_from_toml(text, "drag-only.toml")
    assert v.require(("drag",)) is v
    assert v.missing(("drag",)) == []
    with pytest.raises(VehicleError) as info:
        v.require(("power",))
    msg = str(info.value)
    assert "\n" not in msg and "drag-only.toml: power-based estimation needs" in msg
    for path in ("rotor[0..3].k_q0", "rotor[0..3].inertia", "rotor[0..3].figure_of_merit"):
        assert f"'{path}'" in msg
    assert "c_q" not in msg and "spin" not in msg and "'inertia'" not in msg
    with pytest.raises(VehicleError, match=r"'inertia'.*'rotor\[0\.\.3\]\.spin'.*'rotor\[0\.\.3\]\.c_q'"):
        v.require(("simulate",))
    # a column the file lacks raises a clear error where it is read, never NaN
    with pytest.raises(VehicleError, match=r"power-based estimation .*needs 'rotor\[0\.\.3\]\.k_q0', "
                                           r"'rotor\[0\.\.3\]\.inertia', 'rotor\[0\.\.3\]\.figure_of_merit'"):
        _ = v.k_q0
    with pytest.raises(VehicleError, match="'inertia'"):
        _ = v.inertia
    np.testing.assert_allclose(v.c_t, 0.0048)  # what drag needs is there


def test_drag_needs_a_non_zero_linear_drag():
    v = vehicle_from_toml(BASE.replace("linear = [-1.4e-4, -1.4e-4, -0.5e-4]", "linear = [0.0, 0.0, 0.0]"), "z.toml")
    assert v.missing(("drag",)) == ["drag.linear"]
    with pytest.raises(VehicleError, match=r"'drag\.linear'.*factorwind calibrate"):
        v.require(("drag", "power"))
    assert v.require(("power",)) is v


def test_unknown_use_is_a_programming_error():
    with pytest.raises(ValueError, match="unknown vehicle use"):
        bundled_vehicle("generic-quad-x").require(("thrust",))


def test_duplicate_names_are_reported_on_each_rotor():
    msg = str(_problems(BASE.replace('name = "2"', 'name = "1"', 1)))
    assert "field 'rotor[0].name'" in msg and "field 'rotor[1].name'" in msg


def test_bundled_dataset_and_template_vehicles_pass_the_stricter_checks():
    files = [bundled_vehicle_path(n) for n in bundled_names()] + sorted((REPO / "datasets" / "vehicles").glob("*.toml"))
    files += [template_path(n) for n in template_names()]
    assert len(files) >= 9 and set(template_names()) == {"quad-x", "hexa", "coaxial"}
    for path in files:
        v = load_vehicle(path)
        assert v.missing(("drag", "power", "simulate")) == [], path


def test_templates_are_the_layouts_they_claim():
    quad, hexa, coax = (load_vehicle(template_path(n)) for n in ("quad-x", "hexa", "coaxial"))
    assert (quad.n_rotors, hexa.n_rotors, coax.n_rotors) == (4, 6, 8)
    for v in (quad, hexa, coax):
        assert v.spins.sum() == 0  # yaw torques of equal rotors balance
        np.testing.assert_allclose(v.rotor_positions[:, :2].mean(0), 0, atol=1e-9)
    names = [r.name for r in coax.rotors]
    for r in coax.rotors:
        other = coax.rotors[names.index(r.coaxial_partner)]
        np.testing.assert_allclose(other.position[:2], r.position[:2])
        assert other.spin == -r.spin
    np.testing.assert_allclose(np.linalg.norm(hexa.rotor_positions[:, :2], axis=1), 0.30, atol=1e-4)


def test_docs_list_every_field():
    from factorwind.vehicle.fields import TABLES

    doc = (REPO / "docs" / "vehicle.md").read_text()
    for table, specs in TABLES.items():
        section = doc.split({"": "### Top level", "drag": "### `[drag]`", "rotor": "### `[[rotor]]`",
                             "uncertainty": "### `[uncertainty]`"}[table])[1]
        section = section.split("\n### ")[0].split("\n## ")[0]
        for spec in specs:
            assert f"| `{spec.key}` |" in section, (table, spec.key)


def test_the_uncertainty_table_is_optional_and_validated_like_every_field():
    assert bundled_vehicle("generic-quad-x").uncertainty.drag_scale_sigma is None
    v = vehicle_from_toml(BASE + "\n[uncertainty]\ndrag_scale_sigma = 0.1\nforce_bias_sigma = 0.02\n")
    assert (v.uncertainty.drag_scale_sigma, v.uncertainty.force_bias_sigma) == (0.1, 0.02)
    assert v.uncertainty.figure_of_merit_sigma is None and v.uncertainty.drag_area_sigma is None
    err = _problems(BASE + "\n[uncertainty]\ndrag_scale_sigma = -0.1\ndrag_scale_sgima = 0.1\ndrag_area_sigma = 'x'\n")
    assert len(err.problems) == 3
    text = "\n".join(err.problems)
    assert "field 'uncertainty.drag_scale_sigma': expected a number >= 0 and <= 3 in 1, got -0.1" in text
    assert "uncertainty: 'drag_scale_sgima': unknown field; did you mean 'drag_scale_sigma'?" in text
    assert "field 'uncertainty.drag_area_sigma': expected a finite number in m²" in text
    assert "expected an [uncertainty] table" in _problems(BASE.replace("[drag]", "uncertainty = 1\n[drag]", 1)
                                                          ).problems[0]
