import numpy as np
from scipy.spatial.transform import Rotation

from factors.kinematics import rotor_air_velocity, rotor_air_velocity_jacobian_wind, split_axial


def _setup(n_samples=5, seed=0):
    rng = np.random.default_rng(seed)
    R = Rotation.random(n_samples, random_state=seed).as_matrix()
    vel = rng.normal(size=(n_samples, 3)) * 3
    wind = rng.normal(size=(n_samples, 3)) * 3
    omega = rng.normal(size=(n_samples, 3))
    r = rng.normal(size=(4, 3)) * 0.3
    Rpb = Rotation.random(4, random_state=seed + 1).as_matrix()
    return R, vel, wind, omega, r, Rpb


def test_matches_equation_5_sample_by_sample():
    R, vel, wind, omega, r, Rpb = _setup()
    got = rotor_air_velocity(R, vel, wind, omega, r, Rpb)
    for n in range(len(R)):
        for k in range(len(r)):
            ref = Rpb[k] @ (R[n].T @ (vel[n] - wind[n]) + np.cross(omega[n], r[k]))
            np.testing.assert_allclose(got[n, k], ref, rtol=1e-12, atol=1e-12)


def test_wind_jacobian_against_finite_differences():
    R, vel, wind, omega, r, Rpb = _setup()
    J = rotor_air_velocity_jacobian_wind(R, Rpb)
    h = 1e-6
    for j in range(3):
        dw = np.zeros(3)
        dw[j] = h
        fd = (rotor_air_velocity(R, vel, wind + dw, omega, r, Rpb)
              - rotor_air_velocity(R, vel, wind - dw, omega, r, Rpb)) / (2 * h)
        np.testing.assert_allclose(J[..., j], fd, atol=1e-8)


def test_upright_rotor_in_hover_climb_and_headwind():
    Rpb = np.array([[[1, 0, 0], [0, -1, 0], [0, 0, -1.0]]])  # upright rotor, thrust up
    I = np.eye(3)[None]
    zero = np.zeros((1, 3))
    climb = rotor_air_velocity(I, np.array([[0, 0, -2.0]]), zero, zero, np.zeros((1, 3)), Rpb)
    v_xy, _, v_c = split_axial(climb)
    assert v_c[0, 0] == 2.0 and v_xy[0, 0] == 0.0  # climbing upwards: V_c > 0
    updraft = rotor_air_velocity(I, zero, np.array([[0, 0, -3.0]]), zero, np.zeros((1, 3)), Rpb)
    assert split_axial(updraft)[2][0, 0] == -3.0  # air rising through the disk: like a descent
    headwind = rotor_air_velocity(I, zero, np.array([[-4.0, 0, 0]]), zero, np.zeros((1, 3)), Rpb)
    assert split_axial(headwind)[0][0, 0] == 4.0


def _eq5_einsum(R, v, wind, omega, r, P):
    """Eq. 5 written out with numpy's einsum and cross: the reference the compiled pass reproduces."""
    body = np.einsum("nji,nj->ni", R, v - wind)
    return np.einsum("kij,nkj->nki", P, body[:, None, :] + np.cross(omega[:, None, :], r[None, :, :]))


def test_the_compiled_air_velocity_is_the_einsum_form_bit_for_bit():
    rng = np.random.default_rng(6)
    r, P = rng.normal(0, 0.3, (4, 3)), rng.normal(size=(4, 3, 3))
    for n in (1, 7, 1001, 6167):
        R, v, w = rng.normal(size=(n, 3, 3)), rng.normal(0, 5, (n, 3)), rng.normal(0, 2, (n, 3))
        for wind in (np.zeros_like(v), rng.normal(0, 3, (n, 3)), rng.normal(0, 3, 3)):
            want = _eq5_einsum(R, v, wind, w, r, P)
            assert np.array_equal(rotor_air_velocity(R, v, wind, w, r, P), want)  # einsum's order
