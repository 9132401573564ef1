"""Simulator kernels (momex_opt.sim.dynamics) against closed forms (mutation survivors of
issue 13).

test_sim_kernel.py holds the right-hand side to a 32-digit evaluation of the
definitions at random states. Here each helper is checked on its own, at states where
the answer can be written down: a satellite on the equator or over the pole (gravity and
J2 along one axis, Curtis Eq. 12.30), an equatorial circular reference (the Hill basis is
the identity, omega = h / r^2 about z), single links (Eq. 2).
"""

import math

import mpmath
import numpy as np
import pytest

from momex_opt.constants import J2_EARTH, MU_EARTH, R_EARTH
from momex_opt.sim import dynamics

#: WGS-84 values typed here, independent of momex_opt.constants.
MU = 3.986004418e14
RE = 6378137.0
J2 = 1.08262668e-3
R = 6800e3


def test_constants_are_the_typed_ones():
    # the references below use the typed values; the module's must be the same
    assert (MU_EARTH, R_EARTH) == (MU, RE)
    assert J2_EARTH == pytest.approx(J2, rel=1e-6)


def test_point_mass_closed_form_and_batch():
    g = MU / R**2
    a = dynamics.point_mass(np.array([R, 0.0, 0.0]), MU)
    np.testing.assert_allclose(a, [-g, 0.0, 0.0], rtol=1e-15)
    # a batch (2, 3): along -y and along a diagonal, each -mu / r^2 towards the centre
    Rb = np.array([[0.0, -R, 0.0], [R / math.sqrt(3)] * 3])
    ab = dynamics.point_mass(Rb, MU)
    np.testing.assert_allclose(ab[0], [0.0, g, 0.0], rtol=1e-15)
    np.testing.assert_allclose(ab[1], [-g / math.sqrt(3)] * 3, rtol=1e-14)


def test_j2_closed_form_on_the_equator_and_over_the_pole():
    # Curtis Eq. 12.30: on the equator (z = 0) a = -(3/2) J2 mu Re^2 / r^4 x_hat;
    # over the pole (x = y = 0, z = r) a_z = -(3/2) J2 mu Re^2 / r^4 (3 - 5) = +3 J2 mu Re^2 / r^4.
    k = 1.5 * J2 * MU * RE**2 / R**4
    eq = dynamics.j2_accel(np.array([R, 0.0, 0.0]), MU, J2, RE)
    np.testing.assert_allclose(eq, [-k, 0.0, 0.0], rtol=1e-14)
    pole = dynamics.j2_accel(np.array([0.0, 0.0, R]), MU, J2, RE)
    np.testing.assert_allclose(pole, [0.0, 0.0, 2 * k], rtol=1e-14)
    # the same two as one batch of shape (2, 3), and in a (1, 2, 3) stack
    batch = dynamics.j2_accel(np.array([[R, 0.0, 0.0], [0.0, 0.0, R]]), MU, J2, RE)
    np.testing.assert_allclose(batch, [[-k, 0, 0], [0, 0, 2 * k]], rtol=1e-14, atol=0)
    stack = dynamics.j2_accel(np.array([[[0.0, R, 0.0], [0.0, 0.0, -R]]]), MU, J2, RE)
    np.testing.assert_allclose(stack, [[[0, -k, 0], [0, 0, -2 * k]]], rtol=1e-14, atol=0)
    # at 45 deg latitude in the x-z plane: z^2 / r^2 = 1/2
    c = R / math.sqrt(2)
    mid = dynamics.j2_accel(np.array([c, 0.0, c]), MU, J2, RE)
    kk = -1.5 * J2 * MU * RE**2 / R**5
    np.testing.assert_allclose(mid, [kk * c * (1 - 2.5), 0.0, kk * c * (3 - 2.5)], rtol=1e-14)


def test_j2_off_gives_zeros_of_the_input_shape():
    Rb = np.full((4, 3), 7e6)
    z = dynamics.j2_accel(Rb, MU, 0.0, RE)
    assert z.shape == (4, 3) and z.dtype == np.float64
    np.testing.assert_array_equal(z, 0.0)


def test_gravity_is_point_mass_plus_j2():
    k = 1.5 * J2 * MU * RE**2 / R**4
    np.testing.assert_allclose(dynamics.gravity(np.array([R, 0.0, 0.0]), MU, J2, RE),
                               [-MU / R**2 - k, 0.0, 0.0], rtol=1e-15)
    np.testing.assert_allclose(dynamics.gravity(np.array([0.0, 0.0, R]), MU, J2, RE),
                               [0.0, 0.0, -MU / R**2 + 2 * k], rtol=1e-15)
    np.testing.assert_allclose(dynamics.gravity(np.array([0.0, R, 0.0]), MU, 0.0, RE),
                               [0.0, -MU / R**2, 0.0], rtol=1e-15)


def _mp_grav(Rv, mu, j2, re):
    """Point mass + J2 (Curtis Eq. 12.30) in 40-digit arithmetic."""
    x, y, z = (mpmath.mpf(float(v)) for v in Rv)
    r2 = x * x + y * y + z * z
    r = mpmath.sqrt(r2)
    pm = [-mu * v / r**3 for v in (x, y, z)]
    k = -mpmath.mpf(3) / 2 * j2 * mu * re**2 / r**5
    zz = z * z / r2
    jj = [k * x * (1 - 5 * zz), k * y * (1 - 5 * zz), k * z * (3 - 5 * zz)]
    return [a + b for a, b in zip(pm, jj)]


@pytest.mark.parametrize("j2", [0.0, J2])
def test_differential_gravity_against_40_digit_difference(j2):
    # a(R0 + d) - a(R0) as a plain difference at 40 digits: no cancellation left
    mpmath.mp.dps = 40
    R0 = np.array([4.1e6, -3.3e6, 4.2e6])
    d = np.array([[10.0, -20.0, 30.0], [-110.0, 5.0, 0.5], [0.0, 0.0, 1e3]])
    got = dynamics.differential_gravity(R0, d, MU, j2, RE)
    mu, jm, re = mpmath.mpf(MU), mpmath.mpf(j2), mpmath.mpf(RE)
    a0 = _mp_grav(R0, mu, jm, re)
    for i in range(3):
        ai = _mp_grav(R0 + d[i], mu, jm, re)
        want = np.array([float(p - q) for p, q in zip(ai, a0)])
        # round-off of the Battin form: ~1e-15 of the differential term (~1e-6 m/s^2 per m),
        # far below the J2 share of it (~1e-3 relative), which a missing J2 term would leave
        np.testing.assert_allclose(got[i], want, rtol=1e-11, atol=1e-20)


def test_link_forces_single_link_and_no_links():
    d = np.array([[0.0, 0.0, 10.0], [0.0, 0.0, -100.0], [3.0, 4.0, 0.0]])
    # one link (2, 0): r = d2 - d0 = (3, 4, -10), |r| = sqrt(125)
    f = dynamics.link_forces(d, np.array([[2, 0]]), np.array([0.5]))
    u = 0.5 * np.array([3.0, 4.0, -10.0]) / math.sqrt(125.0)
    np.testing.assert_allclose(f, [-u, [0, 0, 0], u], rtol=1e-15, atol=0)
    # two links on satellite 1 from above and below along z: pushes add to zero
    f = dynamics.link_forces(np.array([[0, 0, 1.0], [0, 0, 0.0], [0, 0, -1.0]]),
                             np.array([[0, 1], [1, 2]]), np.array([2.0, 2.0]))
    np.testing.assert_allclose(f, [[0, 0, 2.0], [0, 0, 0.0], [0, 0, -2.0]], rtol=1e-15, atol=0)
    empty = dynamics.link_forces(d, np.zeros((0, 2), dtype=int), np.zeros(0))
    assert empty.shape == (3, 3)
    np.testing.assert_array_equal(empty, 0.0)


def test_hill_basis_of_an_equatorial_circular_reference():
    v = math.sqrt(MU / R)
    A0 = np.array([-MU / R**2, 0.0, 2.0e-5])         # a small out-of-plane push (as J2)
    C, om = dynamics.hill_basis(np.array([R, 0.0, 0.0]), np.array([0.0, v, 0.0]), A0)
    np.testing.assert_allclose(C, np.eye(3), atol=1e-15)
    h = R * v
    # omega = (h / r^2) z + (r / h)(A0 . z) x
    np.testing.assert_allclose(om, [R / h * 2.0e-5, 0.0, h / R**2], rtol=1e-15)
    # reference at +y moving along -x: x_hat = +y, z_hat = R x V = +z, y_hat = z x x = -x
    C, om = dynamics.hill_basis(np.array([0.0, R, 0.0]), np.array([-v, 0.0, 0.0]),
                                np.array([0.0, -MU / R**2, 0.0]))
    np.testing.assert_allclose(C, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(om, [0.0, 0.0, v / R], rtol=1e-15, atol=1e-20)


def test_relative_to_hill_and_back_closed_form():
    # frame rotated +90 deg about z (rows x = +y_eci, y = -x_eci, z = z_eci), omega along z
    C = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    om = np.array([0.0, 0.0, 1e-3])
    d = np.array([[1.0, 2.0, 3.0], [-4.0, 0.0, 0.5]])
    w = np.array([[0.1, 0.2, 0.3], [0.0, -0.01, 0.02]])
    hill = dynamics.relative_to_hill(d, w, C, om)
    # omega x d = 1e-3 (-d_y, d_x, 0); Hill components (C v) = (v_y, -v_x, v_z)
    rel = w - 1e-3 * np.column_stack([-d[:, 1], d[:, 0], np.zeros(2)])
    want = np.column_stack([d[:, 1], -d[:, 0], d[:, 2], rel[:, 1], -rel[:, 0], rel[:, 2]])
    np.testing.assert_allclose(hill, want, rtol=1e-15, atol=1e-18)
    d2, w2 = dynamics.hill_to_relative(want, C, om)
    np.testing.assert_allclose(d2, d, rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose(w2, w, rtol=1e-15, atol=1e-18)


@pytest.mark.parametrize("N, scalar", [(1, True), (8, True), (9, False)])
def test_kernel_construction(N, scalar):
    masses = np.linspace(100.0, 800.0, N)
    links = [[k, k + 1] for k in range(N - 1)]
    k = dynamics.EnckeKernel(masses, links, MU, J2, RE)
    assert k.scalar is scalar                     # float path up to 8 satellites
    assert k.nsats == N and k.nstates == 6 + 7 * N
    assert k.links.shape == (N - 1, 2) and k.links.dtype.kind == "i"
    assert (k.mu, k.j2, k.re) == (MU, J2, RE)
    assert dynamics.EnckeKernel(masses, links, MU, J2, RE, scalar=not scalar).scalar is (not scalar)


# --------------------------------------------------------- J2 = 1 and unlinked satellites
# J2 enters every formula linearly; j2 = 0 is the only value that may skip the J2 terms.
# j2 = 1 (unphysical, but a valid number) must give 1/J2 times Earth's J2 acceleration.

def test_j2_equal_to_one_is_not_treated_as_off():
    k = 1.5 * MU * RE**2 / R**4
    np.testing.assert_allclose(dynamics.j2_accel(np.array([R, 0.0, 0.0]), MU, 1.0, RE),
                               [-k, 0.0, 0.0], rtol=1e-14)
    np.testing.assert_allclose(dynamics.gravity(np.array([0.0, 0.0, R]), MU, 1.0, RE),
                               [0.0, 0.0, -MU / R**2 + 2 * k], rtol=1e-14)


def test_differential_gravity_with_j2_equal_to_one():
    mpmath.mp.dps = 40
    R0 = np.array([4.1e6, -3.3e6, 4.2e6])
    d = np.array([[10.0, -20.0, 30.0], [0.0, 0.0, 1e3]])
    got = dynamics.differential_gravity(R0, d, MU, 1.0, RE)
    mu, re = mpmath.mpf(MU), mpmath.mpf(RE)
    a0 = _mp_grav(R0, mu, mpmath.mpf(1), re)
    for i in range(2):
        want = [float(p - q) for p, q in zip(_mp_grav(R0 + d[i], mu, mpmath.mpf(1), re), a0)]
        np.testing.assert_allclose(got[i], want, rtol=1e-10, atol=1e-20)


def _kernel_reference():
    # the 32-digit evaluation of Eq. (44) from its definitions (test_sim_kernel.py)
    from test_sim_kernel import assert_terms_close, random_case, reference_rhs
    return assert_terms_close, random_case, reference_rhs


@pytest.mark.parametrize("scalar", [True, False])
def test_kernel_with_j2_equal_to_one(scalar):
    assert_terms_close, random_case, reference_rhs = _kernel_reference()
    rng = np.random.default_rng(41)
    y, masses, links, alpha, thrust = random_case(rng, 3)
    want, scale = reference_rhs(y, masses, links, alpha, thrust, MU, 1.0, RE)
    k = dynamics.EnckeKernel(masses, links, MU, 1.0, RE, scalar=scalar)
    assert_terms_close(k.rhs(0.0, y, alpha, thrust), want, scale)
    assert_terms_close(dynamics.encke_rhs(0.0, y, masses, links, alpha, thrust, MU, 1.0, RE),
                       want, scale)
    A0, J0, _, _ = k.frame(y)
    # the frame's J2 part at R0: 1/J2 of Earth's, as Curtis Eq. 12.30 with J2 = 1
    R0 = y[:3]
    r = np.linalg.norm(R0)
    kk = -1.5 * MU * RE**2 / r**5
    zz = R0[2] ** 2 / r**2
    np.testing.assert_allclose(J0, kk * R0 * np.array([1 - 5 * zz, 1 - 5 * zz, 3 - 5 * zz]),
                               rtol=1e-12)


@pytest.mark.parametrize("scalar", [True, False])
def test_kernel_with_unlinked_last_satellites(scalar):
    # links only between satellites 0 and 1 of 4: the link scatter must still cover all 4
    assert_terms_close, random_case, reference_rhs = _kernel_reference()
    rng = np.random.default_rng(43)
    y, masses, _, _, thrust = random_case(rng, 4)
    links, alpha = np.array([[0, 1]]), np.array([0.015])
    want, scale = reference_rhs(y, masses, links, alpha, thrust, MU, J2, RE)
    k = dynamics.EnckeKernel(masses, links, MU, J2, RE, scalar=scalar)
    assert_terms_close(k.rhs(0.0, y, alpha, thrust), want, scale)
    # and with no links at all
    none = np.zeros((0, 2), dtype=int)
    want, scale = reference_rhs(y, masses, none, np.zeros(0), thrust, MU, J2, RE)
    k = dynamics.EnckeKernel(masses, none, MU, J2, RE, scalar=scalar)
    assert_terms_close(k.rhs(0.0, y, np.zeros(0), thrust), want, scale)


def test_kernel_keeps_masses_as_float():
    k = dynamics.EnckeKernel([1000, 100], [[0, 1]], MU, J2, RE)
    assert k.masses.dtype == np.float64
    np.testing.assert_array_equal(k.masses, [1000.0, 100.0])
