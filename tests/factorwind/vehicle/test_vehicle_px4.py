"""A vehicle file from PX4 parameters (a hand-written QGroundControl .params fixture)."""

from pathlib import Path

import numpy as np
import pytest

from factorwind.errors import VehicleError
from factorwind.vehicle import load_vehicle, template_path, vehicle_from_toml
from factorwind.vehicle.hover import hover
from factorwind.vehicle.px4 import read_params, vehicle_from_px4_params
from factorwind.vehicle.render import render_vehicle

PARAMS = Path(__file__).parent / "data" / "px4-quad-x.params"


def test_read_params():
    p = read_params(PARAMS)
    assert p["CA_ROTOR_COUNT"] == 4 and p["EKF2_BCOEF_Y"] == 27.0 and p["MPC_THR_HOVER"] == pytest.approx(0.42)


def test_what_maps_is_mapped_and_the_rest_is_marked_as_the_template():
    v, header, notes = vehicle_from_px4_params(PARAMS, name="my450")
    quad = load_vehicle(template_path("quad-x"))
    assert v.name == "my450" and v.n_rotors == 4
    np.testing.assert_allclose(v.rotor_positions, [[0.1768, 0.1768, -0.03], [-0.1768, -0.1768, -0.03],
                                                   [0.1768, -0.1768, -0.03], [-0.1768, 0.1768, -0.03]])
    np.testing.assert_array_equal(v.spins, [1, 1, -1, -1])  # KM > 0: ccw
    # Q / T = KM: rho D^5 c_q w^2 / (rho D^4 c_t w^2) = D c_q / c_t
    np.testing.assert_allclose(v.diameters * v.c_q / v.c_t, 0.05, rtol=1e-4)
    np.testing.assert_array_equal(v.drag.px4_bcoef, [25.5, 27.0])
    assert v.drag.px4_mcoef == 0.15
    assert hover(v).thrust_to_weight == pytest.approx(1 / 0.42, rel=1e-3)  # from MPC_THR_HOVER
    assert v.mass == quad.mass and np.array_equal(v.drag.linear, quad.drag.linear)
    text = "\n".join(header)
    assert "left at the 'quad-x' template's value" in text
    for field in ("mass", "inertia", "drag.linear", "rotor.diameter", "rotor.c_t", "rotor.k_q0",
                  "rotor.figure_of_merit"):
        assert field in text.split("template's value")[1]
    assert "rotor.position" not in text and "drag.px4_bcoef" not in text
    assert "6.5, 6.5, 6.5, 6.5 N" in text
    assert notes["rotor[2].spin"] == "from the sign of CA_ROTOR2_KM"
    again = vehicle_from_toml(render_vehicle(v, header, notes), "my450.toml")
    np.testing.assert_array_equal(again.rotor_positions, v.rotor_positions)


def _params(tmp_path, rows):
    path = tmp_path / "p.params"
    path.write_text("# Vehicle-Id Component-Id Name Value Type\n"
                    + "".join(f"1\t1\t{k}\t{v}\t9\n" for k, v in rows.items()))
    return path


def test_eight_rotors_in_pairs_get_the_coaxial_template(tmp_path):
    rows = {"CA_ROTOR_COUNT": 8}
    r = 0.25 / np.sqrt(2)
    for k, (x, y) in enumerate([(r, r), (r, r), (-r, -r), (-r, -r), (r, -r), (r, -r), (-r, r), (-r, r)]):
        rows |= {f"CA_ROTOR{k}_PX": x, f"CA_ROTOR{k}_PY": y, f"CA_ROTOR{k}_PZ": 0.045 * (-1) ** (k + 1)}
    v, header, _ = vehicle_from_px4_params(_params(tmp_path, rows))
    assert "'coaxial' template" in "\n".join(header)
    # the template pairs rotors 1u/1l, 2u/2l...: these hubs pair up the same way
    assert [r.coaxial_partner for r in v.rotors][:2] == ["1l", "1u"]
    rows["CA_ROTOR1_PX"] = -r  # now rotor 1 is not under rotor 0: no pairing, the quad-x rotor values
    v, header, _ = vehicle_from_px4_params(_params(tmp_path, rows))
    assert "'quad-x' template" in "\n".join(header) and all(x.coaxial_partner is None for x in v.rotors)


def test_bad_parameter_files(tmp_path):
    with pytest.raises(VehicleError, match="not found"):
        read_params(tmp_path / "none.params")
    bad = tmp_path / "bad.params"
    bad.write_text("1\t1\tCA_ROTOR_COUNT\tfour\t6\n")
    with pytest.raises(VehicleError, match=r"line\(s\) 1: expected"):
        read_params(bad)
    with pytest.raises(VehicleError, match="not the parameters of a PX4 multicopter"):
        vehicle_from_px4_params(_params(tmp_path, {"MPC_THR_HOVER": 0.5}))
    with pytest.raises(VehicleError, match="CA_ROTOR_COUNT: expected an integer"):
        vehicle_from_px4_params(_params(tmp_path, {"CA_ROTOR_COUNT": 2.5}))
    with pytest.raises(VehicleError, match="unknown template"):
        vehicle_from_px4_params(PARAMS, template="octo")
