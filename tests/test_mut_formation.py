"""solve_equilibrium's tolerances, clearance and beam test, both sides of each bound
(mutation survivors of issue 13).

The rules (formation.solve_equilibrium docstring): positions agree to tol = 1e-9 of the
largest |coordinate| (RTOL, typed here); every satellite at x = 0 within tol; the centre
of mass at z = 0 within tol; no satellite strictly between a link's ends within
max(clearance, tol) of its beam. Forces are checked with Eq. (10), alpha = m1 n^2 z1,
with n from Kepler's law (conftest).
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import InfeasibleEquilibriumError, InputError

from conftest import mean_motion

RTOL = 1e-9
N2 = mean_motion(6800e3) ** 2
M = [1000.0, 100.0]                      # the Eq. (45) pair: z = (10, -100) m, centre of mass 0
TOL = RTOL * 100.0                       # largest |coordinate| 100 m


@pytest.mark.parametrize("factor, accepted", [(0.5, True), (0.9, True), (1.1, False), (2.0, False)])
def test_radial_offset_tolerance_both_sides(leo, factor, accepted):
    x = factor * TOL
    pos = [[x, 0.0, 10.0], [0.0, 0.0, -100.0]]
    if accepted:
        eq = mx.solve_equilibrium(M, pos, [[0, 1]], leo)
        assert eq.alpha[0] == pytest.approx(M[0] * N2 * 10.0, rel=1e-9)
    else:
        with pytest.raises(InfeasibleEquilibriumError) as err:
            mx.solve_equilibrium(M, pos, [[0, 1]], leo)
        assert err.value.reason == "radial_offset" and err.value.field == "positions[0]"
        assert str(err.value).startswith(f"positions[0] has x = {x:.6g} m: every satellite must "
                                         f"sit at x = 0.")


@pytest.mark.parametrize("factor, accepted", [(0.5, True), (0.9, True), (1.1, False), (2.0, False)])
def test_centre_of_mass_tolerance_of_the_general_solver(leo, factor, accepted):
    # moving z1 by delta moves the centre of mass by 1000 delta / 1100
    delta = factor * TOL * 1100.0 / 1000.0
    pos = [[0.0, 0.0, 10.0 + delta], [0.0, 0.0, -100.0]]
    if accepted:
        eq = mx.solve_equilibrium(M, pos, [[0, 1]], leo)
        assert eq.alpha[0] == pytest.approx(M[0] * N2 * 10.0, rel=1e-7)
    else:
        with pytest.raises(InfeasibleEquilibriumError) as err:
            mx.solve_equilibrium(M, pos, [[0, 1]], leo)
        assert err.value.reason == "center_of_mass" and err.value.field == "positions"
        zc = 1000.0 * delta / 1100.0
        assert str(err.value).startswith(f"positions: centre of mass at z = {zc:.6g} m")


def test_tolerance_scales_with_the_largest_coordinate(leo):
    # the same pair ten times larger: tol = 1e-6 m, so an x offset of 5e-7 m is accepted
    pos = [[5e-7, 0.0, 100.0], [0.0, 0.0, -1000.0]]
    eq = mx.solve_equilibrium(M, pos, [[0, 1]], leo)
    assert eq.alpha[0] == pytest.approx(M[0] * N2 * 100.0, rel=1e-9)
    pos[0][0] = 2e-6
    with pytest.raises(InfeasibleEquilibriumError, match="x = 2e-06 m"):
        mx.solve_equilibrium(M, pos, [[0, 1]], leo)


def test_lone_satellite_at_the_origin(leo):
    # all coordinates 0 (the length scale falls back to 1 m): static with no force
    eq = mx.solve_equilibrium([5.0], [[0.0, 0.0, 0.0]], np.zeros((0, 2), int), leo)
    assert eq.nsats == 1 and eq.nlinks == 0
    # the tolerance is relative: alone at x = 5e-10 m the satellite is its own scale
    with pytest.raises(InfeasibleEquilibriumError, match="x = 5e-10 m"):
        mx.solve_equilibrium([5.0], [[5e-10, 0.0, 0.0]], np.zeros((0, 2), int), leo)


def _two_pairs(dy, short=True):
    """The Eq. (45) pair at y = 0 and a second pair at y = dy: the same pair halved
    (z = 5, -50 m, its upper satellite strictly inside the long beam's span), or the same
    pair (ends level with the long beam's ends)."""
    z = (5.0, -50.0) if short else (10.0, -100.0)
    return ([1000.0, 100.0, 1000.0, 100.0],
            [[0, 0, 10.0], [0, 0, -100.0], [0, dy, z[0]], [0, dy, z[1]]], [[0, 1], [2, 3]])


def test_clearance_bound_both_sides(leo):
    m, pos, links = _two_pairs(1.0)
    # a satellite exactly 1 m from the beam: within a clearance of 1 m (<=), clear of 0.999 m
    with pytest.raises(InfeasibleEquilibriumError) as err:
        mx.solve_equilibrium(m, pos, links, leo, clearance=1.0)
    assert err.value.reason == "beam_blocked" and err.value.field == "links[0]"
    assert str(err.value) == ("links[0] = [0, 1]: the beam passes within 1 m of satellite 2 "
                              "(clearance 1 m); link neighbours only")
    eq = mx.solve_equilibrium(m, pos, links, leo, clearance=0.999)
    np.testing.assert_allclose(eq.alpha, [1000.0 * N2 * 10.0, 1000.0 * N2 * 5.0], rtol=1e-12)
    # the default clearance is 0 (i.e. tol): 1 m off the beam is fine
    eq = mx.solve_equilibrium(m, pos, links, leo)
    assert eq.nlinks == 2


def test_default_clearance_is_the_position_tolerance(leo):
    # below tol the satellite counts as on the beam, above it as off it
    m, pos, links = _two_pairs(0.5 * TOL)
    with pytest.raises(InfeasibleEquilibriumError) as err:
        mx.solve_equilibrium(m, pos, links, leo)
    assert err.value.reason == "beam_blocked" and err.value.field == "links[0]"
    m, pos, links = _two_pairs(2.0 * TOL)
    eq = mx.solve_equilibrium(m, pos, links, leo)
    np.testing.assert_array_equal(eq.positions[2:, 1], [2.0 * TOL] * 2)


def test_negative_clearance_refused(leo):
    m, pos, links = _two_pairs(1.0)
    with pytest.raises(InputError) as err:
        mx.solve_equilibrium(m, pos, links, leo, clearance=-1.0)
    assert err.value.field == "clearance" and str(err.value) == "clearance = -1.0: must be >= 0"
    eq = mx.solve_equilibrium(m, pos, links, leo, clearance=0.0)     # 0 is allowed
    assert eq.nlinks == 2


def test_satellites_level_with_a_beam_end_do_not_block_it(leo):
    # the second pair's ends lie in the planes through the long beam's ends (t = 0 and
    # t = 1 exactly), 0.5 m to the side: not between the ends, so not blocked even by a
    # 1 m clearance
    m, pos, links = _two_pairs(0.5, short=False)
    eq = mx.solve_equilibrium(m, pos, links, leo, clearance=1.0)
    np.testing.assert_allclose(eq.alpha, [1000.0 * N2 * 10.0] * 2, rtol=1e-12)
    # the short pair 0.5 m off: its upper satellite is between the long beam's ends
    m, pos, links = _two_pairs(0.5)
    with pytest.raises(InfeasibleEquilibriumError, match=r"within 0\.5 m of satellite 2"):
        mx.solve_equilibrium(m, pos, links, leo, clearance=1.0)


def test_blocked_beam_found_in_any_link(leo):
    # the blocked link is the last of three: every link is checked, the message names it
    m = [1000.0, 100.0, 1000.0, 100.0, 1.0]
    pos = [[0, 0, 5.0], [0, 0, -50.0], [0, 20.0, 10.0], [0, 20.0, -100.0], [0, 20.0, 0.0]]
    links = [[0, 1], [3, 4], [2, 3]]
    with pytest.raises(InfeasibleEquilibriumError) as err:
        mx.solve_equilibrium(m, pos, links, leo)
    assert err.value.field == "links[2]"
    assert str(err.value).startswith("links[2] = [2, 3]: the beam passes within 0 m of satellite 4")
