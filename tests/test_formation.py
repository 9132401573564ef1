"""Orbit and equilibria (Sec. II of the paper): paper numbers, closed forms, bad input."""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import DimensionError, InfeasibleEquilibriumError, InputError

from conftest import MU_WGS84, mean_motion

R_EARTH_WGS84 = 6378137.0  # m, WGS-84 equatorial radius (independent of momex_opt.constants)


# ----------------------------------------------------------------------------- orbit
def test_mean_motion_kepler(leo):
    # Kepler's third law n = sqrt(mu/r^3); two float expressions of the same formula
    # differ by a few ulp, hence rtol 1e-14.
    assert leo.n == pytest.approx(mean_motion(6800e3), rel=1e-14)
    assert leo.period == pytest.approx(2 * math.pi * math.sqrt(6800e3**3 / MU_WGS84), rel=1e-14)
    assert mx.Orbit.from_altitude(421.863e3).radius == pytest.approx(R_EARTH_WGS84 + 421.863e3)


@pytest.mark.parametrize("altitude_km", [160, 300, 500, 800, 1200, 1600, 2000])
def test_exchange_rate_leo_about_one_micronewton(altitude_km):
    # Sec. II.B.3: "For a low-Earth-orbit formation (altitudes between 160 and 2000 km),
    # this results in a momentum exchange rate of 1 uN per kilogram per meter".
    # Independently n^2 = mu/r^3 ranges from 1.43e-6 (160 km) to 0.68e-6 (2000 km), so
    # "1 uN" is an order-of-magnitude statement: the band 0.5..1.5 uN/kg/m.
    orbit = mx.Orbit.from_altitude(altitude_km * 1e3)
    ref = mean_motion(R_EARTH_WGS84 + altitude_km * 1e3) ** 2
    assert orbit.exchange_rate == pytest.approx(ref, rel=1e-13)
    assert 0.5e-6 < orbit.exchange_rate < 1.5e-6


def test_exchange_rate_geo():
    # Sec. II.B.3: "For geostationary orbit (GEO) this drops to 0.005 uN per kg per m".
    # Closed form mu / r^3 at r = 42164 km is 5.32e-9 N/(kg m) = 0.0053 uN/kg/m: it
    # rounds to the paper's printed 0.005 at the paper's precision (three decimals in
    # uN, one significant digit); with two significant digits it is 0.0053.
    rate = mx.Orbit(radius=42164e3).exchange_rate
    assert rate == pytest.approx(MU_WGS84 / 42164e3**3, rel=1e-13)
    assert round(rate * 1e6, 3) == 0.005
    assert float(f"{rate * 1e6:.2g}") == 0.0053


def test_orbit_below_surface_rejected():
    with pytest.raises(InputError, match=r"radius = .*above Earth's surface") as err:
        mx.Orbit(radius=6000e3)
    assert err.value.field == "radius"
    with pytest.raises(InputError, match=r"altitude = -1.0 m"):
        mx.Orbit.from_altitude(-1.0)


# ------------------------------------------------------------------ two-craft pairs
def test_eq45_alpha_paper_value(paper_pair):
    # Eq. (10): alpha_12 = m1 n^2 z1 = -m2 n^2 z2 with m1 = 1000 kg, z1 = 10 m,
    # m2 = 100 kg, z2 = -100 m, r = 6800 km. Sec. V: "the momentum exchange rate for
    # these equilibrium positions is 0.013 N".
    n2 = mean_motion(6800e3) ** 2
    alpha_ref = 1000.0 * n2 * 10.0
    assert alpha_ref == pytest.approx(-100.0 * n2 * -100.0, rel=1e-15)  # Eq. (10) both forms
    assert round(alpha_ref, 3) == 0.013                                  # paper, Sec. V
    # Same formula in a different float order: rtol 1e-14.
    np.testing.assert_allclose(paper_pair.alpha, [alpha_ref], rtol=1e-14)
    # Eq. (45) positions (x = 0, y1 = y2 = 10 m) are reproduced exactly (10 m and -100 m
    # are representable and the centre of mass is at 0 exactly).
    np.testing.assert_allclose(paper_pair.positions, [[0, 10, 10], [0, 10, -100]], atol=1e-12)


def test_sec5_minimum_gain_value(leo):
    # Sec. V: "K_p > 4 n^2 = 5.1e-6" for r = 6800 km.
    assert round(4 * mean_motion(6800e3) ** 2, 7) == 5.1e-6
    assert mx.two_craft_gain_bound(leo.n) == pytest.approx(4 * mean_motion(6800e3) ** 2, rel=1e-14)


@pytest.mark.parametrize("m1, m2, z1", [(1000.0, 100.0, 10.0), (1.0, 1.0, 3.0), (50.0, 7.0, 0.2)])
def test_pair_centre_of_mass_eq9(leo, m1, m2, z1):
    # Eq. (9): z1 = -(m2/m1) z2, i.e. z2 = -(m1/m2) z1; Eq. (10) alpha = m1 n^2 z1.
    z2 = -(m1 / m2) * z1
    eq = mx.chain_equilibrium(np.array([m1, m2]), [z1 - z2], leo)
    np.testing.assert_allclose(eq.positions[:, 2], [z1, z2], rtol=1e-13)
    np.testing.assert_allclose(eq.alpha, [m1 * leo.n**2 * z1], rtol=1e-13)
    # center_of_mass_position solves the same Eq. (9) for the missing coordinate
    z = mx.center_of_mass_position([m1, m2], [z1, np.nan], index=1)
    assert z[1] == pytest.approx(z2, rel=1e-14)


def test_y_axis_pair_has_zero_alpha(leo):
    # Eq. (7)-(8): two craft displaced only along y are in equilibrium with alpha = 0
    # (leader-follower); exactly zero, not round-off.
    eq = mx.solve_equilibrium([100.0, 300.0], [[0, 0, 0], [0, 25.0, 0]], [[0, 1]], leo)
    assert eq.alpha.tolist() == [0.0]
    assert np.abs(eq.residual()).max() == 0.0


# ------------------------------------------------------------------- three-craft chain
def test_three_craft_eq15(leo):
    # Eq. (15): given z1, z3 and masses, z2 = -(m1 z1 + m3 z3)/m2, alpha12 = m1 n^2 z1,
    # alpha23 = -m3 n^2 z3.
    m = np.array([200.0, 50.0, 120.0])
    z1, z3 = 12.0, -15.0
    z2 = (-m[0] * z1 - m[2] * z3) / m[1]
    assert z1 > z2 > z3
    n2 = leo.n**2
    eq = mx.chain_equilibrium_from_positions(m, [z1, z2, z3], leo)
    np.testing.assert_allclose(eq.positions[:, 2], [z1, z2, z3], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(eq.alpha, [m[0] * n2 * z1, -m[2] * n2 * z3], rtol=1e-12)
    np.testing.assert_allclose(
        mx.center_of_mass_position(m, [z1, 0.0, z3], index=1), [z1, z2, z3], rtol=1e-14)


# ------------------------------------------------------------------------ N-craft chain
def _eq18_reference(m, dz, n):
    """Eq. (16)-(18) written out term by term, plain python floats.

    z1 = (1/m_total) sum_{i>=2} m_i sum_{j<i} dz_j; z_i = z_{i-1} - dz_{i-1} (the
    extracted text's '+' is a slip: dz_i = z_i - z_{i+1} by Eq. 17);
    alpha_12 = m1 n^2 z1, alpha_{i,i+1} = m_i n^2 z_i + alpha_{i-1,i}.
    """
    N = len(m)
    z1 = sum(m[i] * sum(dz[:i]) for i in range(1, N)) / sum(m)
    z = [z1]
    for i in range(1, N):
        z.append(z[-1] - dz[i - 1])
    alpha = [m[0] * n**2 * z[0]]
    for i in range(1, N - 1):
        alpha.append(m[i] * n**2 * z[i] + alpha[-1])
    return np.array(z), np.array(alpha)


@pytest.mark.parametrize("m, dz", [
    ([1000.0] * 5, [10.0] * 4),                          # Eq. (47)
    ([1.0, 2.0, 3.0, 4.0], [1.0, 0.5, 2.0]),
    ([5e3, 10.0, 700.0, 1.0, 80.0, 3e3], [0.3, 40.0, 7.0, 900.0, 2.0]),
])
def test_chain_matches_eq18(leo, m, dz):
    z_ref, a_ref = _eq18_reference(m, dz, leo.n)
    eq = mx.chain_equilibrium(m, dz, leo, y=-3.0)
    scale = np.abs(z_ref).max()
    # Both sides sum the same terms in different orders: a few ulp of the largest
    # coordinate / force.
    np.testing.assert_allclose(eq.positions[:, 2], z_ref, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(eq.alpha, a_ref, rtol=0, atol=1e-12 * np.abs(a_ref).max())
    assert (eq.alpha > 0).all()                          # repulsive on every link, Eq. (2)
    np.testing.assert_array_equal(eq.positions[:, :2], np.column_stack([np.zeros(len(m)),
                                                                         np.full(len(m), -3.0)]))
    np.testing.assert_array_equal(eq.links, np.column_stack([np.arange(len(m) - 1),
                                                             np.arange(1, len(m))]))
    # Eq. (16): every satellite in static balance, to round-off of m n^2 z.
    force = np.max(m) * leo.n**2 * scale
    assert np.abs(eq.residual()).max() < 1e-13 * len(m) * force


def test_fig3_inner_links_carry_more(leo):
    # Fig. 3: five equal masses, 50 m apart: z = 100, 50, 0, -50, -100 m, and by Eq. (18)
    # alpha = m n^2 (2, 3, 3, 2) * 50 m: "satellites closer to the y axis must provide a
    # greater amount of momentum exchange".
    m = 20.0
    sub = [mx.chain_equilibrium([m] * 5, [50.0] * 4, leo, y=y) for y in (-60, -30, 0, 30, 60)]
    eq = mx.combine_equilibria(sub)
    assert eq.nsats == 25 and eq.nlinks == 20
    ref = m * leo.n**2 * 50.0 * np.array([2.0, 3.0, 3.0, 2.0])
    np.testing.assert_allclose(eq.alpha, np.tile(ref, 5), rtol=1e-13)
    np.testing.assert_allclose(eq.positions[:5, 2], [100, 50, 0, -50, -100], atol=1e-12)
    assert len(eq.chains()) == 5


def test_dispersed_pairs_fig2(leo):
    # Sec. II.B.5 / Fig. 2b: upper masses equal, lower masses from Eq. (9)
    # m_l = -m_u z_u / z_l; each pair's alpha from Eq. (10) alpha = m_u n^2 z_u.
    y = np.array([-20.0, -5.0, 10.0, 30.0])
    zu = np.array([4.0, 7.0, 3.0, 9.0])
    zl = np.array([-2.0, -14.0, -6.0, -1.5])
    eq = mx.dispersed_pairs(y, zu, zl, 100.0, leo)
    np.testing.assert_allclose(eq.masses[1::2], -100.0 * zu / zl, rtol=1e-14)
    np.testing.assert_allclose(eq.alpha, 100.0 * leo.n**2 * zu, rtol=1e-13)
    np.testing.assert_allclose(eq.positions[0::2, 1], y)
    np.testing.assert_allclose(eq.positions[:, 2], np.column_stack([zu, zl]).ravel(), rtol=1e-13)


def test_general_solver_reproduces_pair(leo):
    # solve_equilibrium on Eq. (45): Eq. (10) alpha = m1 n^2 z1.
    eq = mx.solve_equilibrium([1000.0, 100.0], [[0, 10, 10], [0, 10, -100]], [[1, 0]], leo)
    np.testing.assert_allclose(eq.alpha, [1000.0 * mean_motion(6800e3) ** 2 * 10.0], rtol=1e-13)


def test_equilibrium_rejects_unbalanced_alpha(leo):
    # Eq. (3) is re-checked by the constructor: doubling Eq. (10)'s alpha breaks it.
    alpha = 2 * 1000.0 * leo.n**2 * 10.0
    with pytest.raises(InputError, match=r"alpha does not balance satellite \d: Eq\. \(3\)") as err:
        mx.Equilibrium([1000.0, 100.0], [[0, 0, 10], [0, 0, -100]], [[0, 1]], [alpha], leo)
    assert err.value.field == "alpha"


# ------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("masses, field", [([1.0, -2.0, 1.0], r"masses\[1\] = -2\.0: must be > 0"),
                                           ([0.0, 1.0, 1.0], r"masses\[0\] = 0\.0: must be > 0"),
                                           ([1.0, np.nan, 1.0], r"masses\[1\] = nan: must be finite")])
def test_bad_masses(leo, masses, field):
    with pytest.raises(InputError, match=field) as err:
        mx.chain_equilibrium(masses, [1.0, 1.0], leo)
    assert err.value.field == "masses"


def test_bad_separations(leo):
    with pytest.raises(InputError, match=r"separations\[0\] = nan: must be finite"):
        mx.chain_equilibrium([1.0, 1.0], [np.nan], leo)
    with pytest.raises(InputError, match=r"separations\[1\] = 0\.0: must be > 0"):
        mx.chain_equilibrium([1.0, 1.0, 1.0], [1.0, 0.0], leo)
    with pytest.raises(DimensionError, match=r"separations has shape \(3,\): expected \(2,\)"):
        mx.chain_equilibrium([1.0, 1.0, 1.0], [1.0, 1.0, 1.0], leo)


def test_wrong_lengths(leo):
    with pytest.raises(DimensionError, match=r"z has shape \(2,\): expected \(3,\)"):
        mx.chain_equilibrium_from_positions([1.0, 1.0, 1.0], [1.0, -1.0], leo)
    with pytest.raises(DimensionError, match=r"positions has shape \(2, 3\): expected \(3, 3\)"):
        mx.solve_equilibrium([1.0, 1.0, 1.0], [[0, 0, 1], [0, 0, -1]], [[0, 1]], leo)
    with pytest.raises(DimensionError, match=r"masses has shape \(2, 1\): expected 1 dimension"):
        mx.solve_equilibrium([[1.0], [1.0]], [[0, 0, 1], [0, 0, -1]], [[0, 1]], leo)
    with pytest.raises(DimensionError, match=r"z_lower has shape \(1,\): expected \(2,\)"):
        mx.dispersed_pairs([0.0, 5.0], [1.0, 1.0], [-1.0], 1.0, leo)


@pytest.mark.parametrize("z, k", [([1.0, 3.0, -4.0], 0), ([2.0, -1.0, -1.0], 1)],
                         ids=["unsorted", "coincident"])
def test_unsorted_or_coincident_chain(leo, z, k):
    with pytest.raises(InputError, match=rf"z\[{k}\] = .* strictly decreasing") as err:
        mx.chain_equilibrium_from_positions([1.0, 1.0, 1.0], z, leo)
    assert err.value.field == "z"


def test_coincident_satellites_general(leo):
    pos = [[0, 0, 1.0], [0, 0, 1.0], [0, 0, -2.0]]
    with pytest.raises(InputError, match=r"positions\[0\] and positions\[1\] coincide") as err:
        mx.solve_equilibrium([1.0, 1.0, 1.0], pos, [[0, 2]], leo)
    assert err.value.field == "positions[1]"


def test_x_axis_pair_needs_attraction(leo):
    # Eq. (4)-(6): a radial pair needs alpha_12 = -3 m1 n^2 x1 < 0 (attraction).
    m1, m2, x1 = 10.0, 5.0, 2.0
    pos = [[x1, 0, 0], [-m1 / m2 * x1, 0, 0]]                    # Eq. (5) centre of mass
    with pytest.raises(InfeasibleEquilibriumError,
                       match=r"positions\[1\] has x = -4 m: .*attractive force.*Eq\. 6") as err:
        mx.solve_equilibrium([m1, m2], pos, [[0, 1]], leo)
    assert err.value.reason == "radial_offset"
    assert err.value.field == "positions[1]"


def test_centre_of_mass_off_reference(leo):
    # Eq. (9): internal forces cannot move the centre of mass; sum m z must be 0.
    with pytest.raises(InfeasibleEquilibriumError, match=r"z: centre of mass at z = -0\.5 m") as err:
        mx.chain_equilibrium_from_positions([1.0, 1.0], [1.0, -2.0], leo)
    assert err.value.reason == "center_of_mass" and err.value.field == "z"
    with pytest.raises(InfeasibleEquilibriumError, match=r"positions: centre of mass at z = 1 m") as err:
        mx.solve_equilibrium([1.0, 1.0], [[0, 0, 3.0], [0, 0, -1.0]], [[0, 1]], leo)
    assert err.value.reason == "center_of_mass" and err.value.field == "positions"
    with pytest.raises(InfeasibleEquilibriumError, match=r"centre of mass"):
        # Eq. (9) violated by an explicit lower mass
        mx.dispersed_pairs([0.0], [1.0], [-1.0], 1.0, leo, masses_lower=3.0)


@pytest.mark.parametrize("factor, accepted", [(0.5, True), (0.9, True), (1.1, False), (2.0, False)])
def test_centre_of_mass_tolerance_both_sides(leo, factor, accepted):
    # The documented rule: sum m_i z_i = 0 (Eq. 9, 15) up to a relative 1e-9 of the
    # largest |z|. The paper pair z = (10, -100) m, m = (1000, 100) kg has its centre
    # of mass exactly on the reference; moving z1 by delta moves it by
    # 1000 delta / 1100. Here the largest |z| is 100 m, so the tolerance is 1e-7 m.
    m = [1000.0, 100.0]
    tol = 1e-9 * 100.0
    delta = factor * tol * 1100.0 / 1000.0
    z = [10.0 + delta, -100.0]
    zc = (m[0] * z[0] + m[1] * z[1]) / (m[0] + m[1])
    assert zc == pytest.approx(factor * tol, rel=1e-6)
    if accepted:
        eq = mx.chain_equilibrium_from_positions(m, z, leo)
        # built from the separation, re-centred on the reference: z - zc, within the
        # tolerance of the positions given
        np.testing.assert_allclose(eq.positions[:, 2], np.array(z) - zc, rtol=0, atol=1e-12)
        assert np.abs(eq.positions[:, 2] - z).max() < tol
        # Eq. (18): alpha_12 = n^2 m1 z1 (the pair's tether tension)
        n = mean_motion(6800e3)
        assert float(eq.alpha[0]) == pytest.approx(n**2 * m[0] * (z[0] - zc), rel=1e-9)
    else:
        with pytest.raises(InfeasibleEquilibriumError, match=r"z: centre of mass at z = ") as err:
            mx.chain_equilibrium_from_positions(m, z, leo)
        assert err.value.reason == "center_of_mass"


def test_along_track_offset_in_linked_pair(leo):
    # Eq. (11)-(12): a linked pair with z offsets must have y1 = y2.
    pos = [[0, 0.0, 1.0], [0, 5.0, -1.0]]
    with pytest.raises(InfeasibleEquilibriumError,
                       match=r"links\[0\] = \[0, 1\] joins satellites at y = 0 m and y = 5 m") as err:
        mx.solve_equilibrium([1.0, 1.0], pos, [[0, 1]], leo)
    assert err.value.reason == "along_track_offset" and err.value.field == "links[0]"


def test_beam_through_another_satellite(leo):
    # Sec. II.D: only neighbours exchange momentum; the 0-2 beam hits satellite 1.
    pos = [[0, 0, 1.0], [0, 0, 0.0], [0, 0, -1.0]]
    with pytest.raises(InfeasibleEquilibriumError,
                       match=r"links\[1\] = \[0, 2\]: the beam passes within 0 m of satellite 1") as err:
        mx.solve_equilibrium([1.0, 1.0, 1.0], pos, [[0, 1], [0, 2]], leo)
    assert err.value.reason == "beam_blocked" and err.value.field == "links[1]"


@pytest.mark.parametrize("links, match", [
    ([[0, 3]], r"links\[0\] = \[0, 3\]: indices must be in 0\.\.1"),
    ([[0, 1], [-1, 0]], r"links\[1\] = \[-1, 0\]: indices must be in 0\.\.1"),
    ([[1, 1]], r"links\[0\] = \[1, 1\]: a satellite cannot link to itself"),
    ([[0, 1], [1, 0]], r"links: pair \[0, 1\] is listed more than once"),
    ([[0.5, 1]], r"links must hold integer satellite indices"),
    ([0, 1], r"links has shape \(2,\): expected \(L, 2\)"),
])
def test_bad_links(leo, links, match):
    with pytest.raises(InputError, match=match) as err:
        mx.solve_equilibrium([1.0, 1.0], [[0, 0, 1.0], [0, 0, -1.0]], links, leo)
    assert err.value.field.startswith("links")


def test_bad_orbit_argument():
    with pytest.raises(InputError, match=r"orbit = 6800000\.0: must be an Orbit"):
        mx.chain_equilibrium([1.0, 1.0], [1.0], 6800e3)


def test_combine_same_along_track_location_rejected(leo):
    a = mx.chain_equilibrium([1.0, 1.0], [1.0], leo, y=0.0)
    b = mx.chain_equilibrium([1.0, 1.0], [2.0], leo, y=0.0)
    with pytest.raises(InputError, match=r"equilibria\[0\] and equilibria\[1\] share the "
                                         r"along-track location y = 0") as err:
        mx.combine_equilibria([a, b])
    assert err.value.field == "equilibria[1]"


def test_general_solver_mixed_formation(leo):
    # Two pairs (Eq. 9/10) at y = 0 and y = 10 m, a lone satellite at z = 0 (static by
    # Eq. 3 with no force), and a cross link between the pairs with an along-track
    # component, which must carry alpha = 0 (Eq. 11-12).
    n2 = leo.n**2
    m = [100.0, 50.0, 30.0, 90.0, 7.0]
    pos = [[0, 0, 2.0], [0, 0, -4.0], [0, 10, 6.0], [0, 10, -2.0], [0, -8, 0.0]]
    links = [[0, 1], [2, 3], [0, 2]]
    eq = mx.solve_equilibrium(m, pos, links, leo)
    np.testing.assert_allclose(eq.alpha, [100.0 * n2 * 2.0, 30.0 * n2 * 6.0, 0.0],
                               rtol=1e-13, atol=0)
    assert eq.alpha[2] == 0.0
    assert len(eq.chains()) == 3
    with pytest.raises(InfeasibleEquilibriumError, match=r"positions\[4\] has z = 1 m but no "
                                                         r"usable link") as err:
        pos[4][2] = 1.0
        pos[1][2] = -4.0 - 7.0 / 50.0            # keep sum m z = 0
        mx.solve_equilibrium(m, pos, links, leo)
    assert err.value.reason == "unbalanced"
