"""Kernels and frames of the nonlinear simulator (momex_opt.sim.dynamics, .frames)."""

import math

import numpy as np
import pytest

from momex_opt import InputError
from momex_opt.constants import J2_EARTH, MU_EARTH, R_EARTH
from momex_opt.exceptions import DimensionError
from momex_opt.sim import dynamics, eci_to_hill, hill_to_eci, reference_initial_state

RNG = np.random.default_rng(3)


def test_j2_accel_matches_potential_gradient():
    # Reference: central finite difference of the J2 potential
    # U = -mu J2 Re^2 / (2 r^3) (3 z^2 / r^2 - 1) (Curtis Eq. 12.29 sign convention a = -grad U)
    def U(R):
        r = np.linalg.norm(R)
        return MU_EARTH * J2_EARTH * R_EARTH**2 / (2 * r**3) * (3 * R[2] ** 2 / r**2 - 1)

    R = np.array([4.0e6, -3.0e6, 4.5e6])
    h = 1.0
    grad = np.array([(U(R + h * e) - U(R - h * e)) / (2 * h) for e in np.eye(3)])
    a = dynamics.j2_accel(R, MU_EARTH, J2_EARTH, R_EARTH)
    # finite-difference error O(h^2 U''') ~ 1e-12 relative; round-off ~1e-9 relative
    np.testing.assert_allclose(a, -grad, rtol=1e-6)


def test_differential_gravity_matches_extended_precision():
    # Reference: the plain difference a(R0 + d) - a(R0) in numpy longdouble (or
    # float64 if longdouble is not wider) with |d| = 1 km so cancellation is mild.
    R0 = np.array([6.8e6, 1.0e3, -2.0e3])
    d = RNG.normal(size=(5, 3)) * 1e3
    got = dynamics.differential_gravity(R0, d, MU_EARTH, 0.0, R_EARTH)
    R0l, dl = R0.astype(np.longdouble), d.astype(np.longdouble)

    def pm(R):
        r = np.sqrt(np.sum(R * R, axis=-1, keepdims=True))
        return -MU_EARTH * R / r**3

    ref = (pm(R0l[None, :] + dl) - pm(R0l[None, :])).astype(float)
    # float64 difference of 8.6 m/s^2 terms carries ~2e-15 m/s^2 of round-off
    np.testing.assert_allclose(got, ref, atol=1e-13, rtol=1e-9)


def test_link_forces_equal_opposite_and_loop_agree():
    d = RNG.normal(size=(6, 3)) * 10
    links = np.array([[0, 1], [1, 2], [3, 4], [4, 5], [0, 5]])
    alpha = RNG.uniform(0.001, 0.02, size=5)
    f = dynamics.link_forces(d, links, alpha)
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-16)  # Newton's third law
    r = d[0] - d[1]
    # satellite 1 only in links (0,1) and (1,2)
    r2 = d[1] - d[2]
    f1 = -alpha[0] * r / np.linalg.norm(r) + alpha[1] * r2 / np.linalg.norm(r2)
    np.testing.assert_allclose(f[1], f1, rtol=1e-12)


def test_vectorized_rhs_equals_loop_rhs():
    N = 7
    y = np.concatenate([[6.8e6, 0, 0, 0, 7.6e3, 1e2], RNG.normal(size=3 * N) * 50,
                        RNG.normal(size=3 * N) * 1e-2, np.zeros(N)])
    masses = RNG.uniform(100, 1000, N)
    links = np.column_stack([np.arange(N - 1), np.arange(1, N)])
    alpha = RNG.uniform(0, 0.02, N - 1)
    thrust = RNG.normal(size=(N, 3)) * 1e-5
    a = dynamics.encke_rhs(0.0, y, masses, links, alpha, thrust, MU_EARTH, J2_EARTH, R_EARTH)
    b = dynamics.encke_rhs_loop(0.0, y, masses, links, alpha, thrust, MU_EARTH, J2_EARTH,
                                R_EARTH)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("start", ["circular", "j2_circular", "j2_mean"])
def test_reference_start_geometry(start):
    inc, raan = math.radians(50), math.radians(30)
    s = reference_initial_state(6800e3, inc, raan, start)
    R, V = s[:3], s[3:]
    assert abs(R @ V) < 1e-6 * np.linalg.norm(R) * np.linalg.norm(V)  # horizontal velocity
    h = np.cross(R, V)
    assert math.isclose(math.acos(h[2] / np.linalg.norm(h)), inc, rel_tol=1e-12)
    assert abs(R[2]) < 1e-6  # ascending node


def test_frames_round_trip_and_rotation_convention():
    ref = reference_initial_state(6800e3, 0.7, 0.2, "j2_mean")
    hill = RNG.normal(size=(4, 6)) * np.array([10, 10, 10, 1e-3, 1e-3, 1e-3])
    eci = hill_to_eci(hill, ref)
    back = eci_to_hill(eci, ref)
    np.testing.assert_allclose(back, hill, atol=1e-7)
    # a satellite on the reference's radial line, 1 m out, lies at R0 (1 + 1/|R0|)
    one = np.zeros((1, 6))
    one[0, 0] = 1.0
    e = hill_to_eci(one, ref)[0, :3]
    np.testing.assert_allclose(e, ref[:3] * (1 + 1 / np.linalg.norm(ref[:3])), atol=1e-8)
    # time-stacked shapes
    ee = hill_to_eci(np.stack([hill, hill]), np.stack([ref, ref]))
    assert ee.shape == (2, 4, 6)


def test_frames_bad_shapes():
    ref = reference_initial_state(6800e3, 0.7)
    with pytest.raises(DimensionError, match="expected"):
        hill_to_eci(np.zeros((3, 5)), ref)
    with pytest.raises(InputError, match="finite"):
        eci_to_hill(np.full((1, 6), np.nan), ref)


def test_reference_below_surface_rejected():
    with pytest.raises(InputError, match="above Earth's surface"):
        reference_initial_state(6.0e6, 0.5)
    with pytest.raises(InputError, match="must be one of"):
        reference_initial_state(6.8e6, 0.5, start="osculating")
