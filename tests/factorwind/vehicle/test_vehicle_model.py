import numpy as np
import pytest

from factors.momentum import hover_induced_velocity, hover_thrust
from factorwind.errors import FactorwindError, VehicleError
from factorwind.vehicle import bundled_vehicle, bundled_vehicle_path, load_vehicle, vehicle_from_toml


def test_tomic_hexa_table_one():
    v = bundled_vehicle("tomic2016-hexa")
    assert v.n_rotors == 6 and v.mass == 2.445
    np.testing.assert_allclose(np.diag(v.inertia), [27.3e-3, 25.3e-3, 27.6e-3])
    np.testing.assert_allclose(v.center_of_gravity, [-0.46e-2, 0.11e-2, 1.25e-2])
    assert sorted(set(v.c_t)) == [0.0048, 0.0058]
    assert np.all(v.k_q0 == 1.038e-2) and np.all(v.rotor_inertia == 2.235e-5)
    # coaxial pairs are mutual and counter-rotating
    names = [r.name for r in v.rotors]
    for r in v.rotors:
        other = v.rotors[names.index(r.coaxial_partner)]
        assert other.coaxial_partner == r.name and other.spin == -r.spin
    assert v.spins.sum() == 0
    # an upper rotor carrying M g / 6
    upper = v.rotors[0]
    omega = np.sqrt(v.weight / 6 / (v.air_density * upper.diameter**4 * upper.c_t))
    assert omega == pytest.approx(404, abs=3)
    assert hover_induced_velocity(upper.diameter, upper.c_t, omega) == pytest.approx(5.7, abs=0.05)
    assert hover_thrust(v.air_density, upper.diameter, upper.c_t, omega) == pytest.approx(v.weight / 6)


def test_geometry_arrays():
    v = bundled_vehicle("generic-quad-x")
    assert v.rotor_positions.shape == (4, 3) and v.body_to_rotor.shape == (4, 3, 3)
    for R, axis in zip(v.body_to_rotor, v.rotor_axes, strict=True):
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R @ axis, [0, 0, 1], atol=1e-12)  # rotor +z is the thrust axis


def test_tilted_axis_frame():
    text = bundled_vehicle_path("generic-quad-x").read_text().replace(
        "axis = [0.0, 0.0, -1.0]", "axis = [0.0, 0.17364817766693, -0.98480775301221]", 1)
    v = vehicle_from_toml(text, "tilted.toml")
    np.testing.assert_allclose(v.body_to_rotor[0] @ v.rotor_axes[0], [0, 0, 1], atol=1e-12)


BASE = bundled_vehicle_path("generic-quad-x").read_text()


@pytest.mark.parametrize(
    "edit, field",
    [
        (("mass = 1.5", "mass = -1.5"), "mass"),
        (("mass = 1.5", 'mass = "heavy"'), "mass"),
        (("mass = 1.5", ""), "mass"),
        (("inertia = [0.015, 0.015, 0.028]", "inertia = [0.015, 0.015]"), "inertia"),
        (("inertia = [0.015, 0.015, 0.028]", "inertia = [0.015, -0.015, 0.028]"), "inertia"),
        (("diameter = 0.254", "diameter = 254"), "rotor[0].diameter"),
        (('spin = "ccw"', 'spin = "left"'), "rotor[0].spin"),
        (("axis = [0.0, 0.0, -1.0]", "axis = [0.0, 0.0, -2.0]"), "rotor[0].axis"),
        (("figure_of_merit = 0.6", "figure_of_merit = 1.6"), "rotor[0].figure_of_merit"),
        (("c_t = 0.0048", "c_t = nan"), "rotor[0].c_t"),
        (('name = "1"', 'name = "2"'), "rotor[0].name"),
        (("air_density = 1.225", "air_density = 1225"), "air_density"),
        (("px4_bcoef = [30.0, 30.0]", "px4_bcoef = [30.0]"), "drag.px4_bcoef"),
    ],
)
def test_bad_vehicle_files_name_the_file_and_field(tmp_path, edit, field):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace(*edit, 1))
    with pytest.raises(VehicleError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert str(path) in msg and f"'{field}'" in msg
    assert isinstance(info.value, FactorwindError)


def test_bad_partner_missing_file_and_syntax(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(BASE.replace('name = "1"\n', 'name = "1"\ncoaxial_partner = "9"\n', 1))
    with pytest.raises(VehicleError, match=r"rotor\[0\]\.coaxial_partner"):
        load_vehicle(p)
    with pytest.raises(VehicleError, match="not found"):
        load_vehicle(tmp_path / "nope.toml")
    p.write_text("mass = [")
    with pytest.raises(VehicleError, match="not valid TOML"):
        load_vehicle(p)
    p.write_text(BASE.split("[[rotor]]")[0])
    with pytest.raises(VehicleError, match="'rotor'"):
        load_vehicle(p)
