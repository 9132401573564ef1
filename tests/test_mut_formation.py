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


# ------------------------------------------------------------------ combine_equilibria
def _pair(orbit, y=0.0):
    return mx.chain_equilibrium_from_positions(M, [10.0, -100.0], orbit, y=y)


def test_combine_refusals_name_field_and_rule(leo):
    with pytest.raises(InputError) as err:
        mx.combine_equilibria([])
    assert err.value.field == "equilibria"
    assert str(err.value) == "equilibria is empty: give at least one sub-formation"
    with pytest.raises(InputError) as err:
        mx.combine_equilibria([_pair(leo), "pair"])
    assert err.value.field == "equilibria[1]"
    assert str(err.value) == "equilibria[1] = 'pair': must be an Equilibrium"
    high = mx.Orbit(radius=7000e3)
    with pytest.raises(InputError) as err:
        mx.combine_equilibria([_pair(leo), _pair(high, y=50.0)])
    assert err.value.field == "equilibria[1]"
    assert str(err.value) == ("equilibria[1] has orbit radius 7000000.0 m, equilibria[0] has "
                              "6800000.0 m: they must share one orbit")


def test_combine_a_single_equilibrium(leo):
    eq = mx.combine_equilibria([_pair(leo, y=3.0)])
    assert eq.orbit == leo
    np.testing.assert_array_equal(eq.positions, [[0, 3.0, 10.0], [0, 3.0, -100.0]])
    np.testing.assert_array_equal(eq.links, [[0, 1]])


def test_combine_offsets_links_and_keeps_forces(leo):
    a = _pair(leo, y=0.0)
    b = mx.chain_equilibrium([200.0, 200.0, 200.0], [5.0, 5.0], leo, y=30.0)
    eq = mx.combine_equilibria([a, b])
    np.testing.assert_array_equal(eq.links, [[0, 1], [2, 3], [3, 4]])
    # Eq. (10) and (18): 1000 n^2 10, then 200 n^2 5 on both links of the equal chain
    np.testing.assert_allclose(eq.alpha, [N2 * 1000 * 10, N2 * 200 * 5, N2 * 200 * 5], rtol=1e-12)
    # unlinked single satellites at z = 0 combine to no links, shape (0, 2)
    s = mx.solve_equilibrium([5.0], [[0, 0, 0.0]], np.zeros((0, 2), int), leo)
    t = mx.solve_equilibrium([7.0], [[0, 4.0, 0.0]], np.zeros((0, 2), int), leo)
    eq = mx.combine_equilibria([s, t])
    assert eq.links.shape == (0, 2) and eq.nsats == 2


@pytest.mark.parametrize("factor, accepted", [(0.5, False), (1.0, False), (2.0, True)])
def test_combine_along_track_tolerance_both_sides(leo, factor, accepted):
    # the same along-track location: |y_a - y_b| <= 1e-9 of the largest |coordinate|
    # (here 100 m, so 1e-7 m), the bound itself included
    dy = factor * (RTOL * 100.0)
    a, b = _pair(leo, y=0.0), _pair(leo, y=dy)
    if accepted:
        assert mx.combine_equilibria([a, b]).nsats == 4
    else:
        with pytest.raises(InputError) as err:
            mx.combine_equilibria([a, b])
        assert err.value.field == "equilibria[1]"
        assert str(err.value).startswith("equilibria[0] and equilibria[1] share the along-track "
                                         "location y = 0.0 m: only one group can stand")


def test_combine_names_the_shared_location(leo):
    # the first group stands at y = 0 and y = 20 m; the second at 20 m
    pairs = mx.dispersed_pairs([0.0, 20.0], [10.0, 10.0], [-100.0, -100.0], 1000.0, leo)
    with pytest.raises(InputError) as err:
        mx.combine_equilibria([pairs, _pair(leo, y=20.0)])
    assert str(err.value).startswith("equilibria[0] and equilibria[1] share the along-track "
                                     "location y = 20.0 m")


# ------------------------------------------------------------- solve_equilibrium's branches
def test_linked_groups_each_need_their_centre_of_mass_on_the_orbit(leo):
    # two pairs, centres of mass at z = +0.5 m and -0.5 m: the whole formation's is 0
    # (the Eq. 9 check passes) but neither pair balances on its own
    pos = [[0, 0, 2.0], [0, 0, -1.0], [0, 10.0, 1.0], [0, 10.0, -2.0]]
    with pytest.raises(InfeasibleEquilibriumError) as err:
        mx.solve_equilibrium([1.0] * 4, pos, [[0, 1], [2, 3]], leo)
    assert err.value.reason == "center_of_mass" and err.value.field == "positions"
    msg = str(err.value)
    assert msg.startswith("satellite ") and ": no link forces balance Eq. (3) (residual " in msg
    assert msg.endswith(" N); check that each linked group has its centre of mass at z = 0")
    # the residual named is the unbalanced group's net gravity-gradient force, n^2 sum m z
    k = int(msg.split()[1].rstrip(":"))
    res = float(msg.split("(residual ")[1].split(" N)")[0])
    assert abs(res) == pytest.approx(N2 * 1.0 * 1.0, rel=1e-3)     # n^2 (m z) of the group
    assert k in range(4)


def test_unlinked_satellite_off_the_plane_names_its_position(leo):
    m = [100.0, 50.0, 7.0]
    pos = [[0, 0, 2.0], [0, 0, -4.0 - 7.0 / 50.0], [0, -8.0, 1.0]]
    with pytest.raises(InfeasibleEquilibriumError) as err:
        mx.solve_equilibrium(m, pos, [[0, 1]], leo)
    assert err.value.reason == "unbalanced" and err.value.field == "positions[2]"
    assert str(err.value) == ("positions[2] has z = 1 m but no usable link: an unlinked "
                              "satellite is static only at z = 0")


def test_bounds_themselves_are_inside(leo):
    tol = RTOL * 100.0
    # x exactly at the tolerance is still x = 0 (the rule is |x| > tol refused)
    eq = mx.solve_equilibrium(M, [[tol, 0.0, 10.0], [0.0, 0.0, -100.0]], [[0, 1]], leo)
    assert eq.alpha[0] == pytest.approx(M[0] * N2 * 10.0, rel=1e-9)
    # ends whose y differ by exactly tol are level: the link is usable and carries Eq. (10)
    eq = mx.solve_equilibrium(M, [[0.0, 0.0, 10.0], [0.0, tol, -100.0]], [[0, 1]], leo)
    assert eq.alpha[0] == pytest.approx(M[0] * N2 * 10.0, rel=1e-9)
    # twice that: an along-track component, the link must carry 0 and the pair falls
    with pytest.raises(InfeasibleEquilibriumError) as err:
        mx.solve_equilibrium(M, [[0.0, 0.0, 10.0], [0.0, 2 * tol, -100.0]], [[0, 1]], leo)
    assert err.value.reason == "along_track_offset" and err.value.field == "links[0]"


@pytest.mark.parametrize("npairs", [1001, 1500])
def test_beam_check_covers_links_beyond_the_first_batch(leo, npairs):
    # The beam test works in batches of 2e6 // N links. With 1001 pairs and a lone
    # satellite (N = 2003) a batch holds 998 links; the blocked beam is link 1000, in
    # the second batch. With 1500 pairs (N = 3001, batches of 666) it is link 1499, in
    # the third, beyond twice the batch.
    m = [1000.0, 100.0] * npairs + [1.0]
    pos = [[0.0, float(y), z] for y in range(npairs) for z in (10.0, -100.0)]
    pos.append([0.0, float(npairs - 1), 0.0])          # on the last pair's beam, z = 0
    links = [[2 * k, 2 * k + 1] for k in range(npairs)]
    with pytest.raises(InfeasibleEquilibriumError) as err:
        mx.solve_equilibrium(m, pos, links, leo)
    last = npairs - 1
    assert err.value.reason == "beam_blocked" and err.value.field == f"links[{last}]"
    assert str(err.value).startswith(f"links[{last}] = [{2 * last}, {2 * last + 1}]: the beam "
                                     f"passes within 0 m of satellite {2 * npairs}")


@pytest.mark.parametrize("order", ["forward", "reversed", "shuffled"])
def test_solve_equilibrium_on_a_chain_is_the_eq18_recursion(leo, order):
    # a five-craft z-axis chain solved as a general forest (leaf peeling in
    # _solve_forest, both ends of links visited) equals Eq. (18) worked by hand:
    # alpha_k = n^2 sum_{i <= k} m_i z_i for the link between satellites k and k+1,
    # ordered from the top; the link list is given in several orders and orientations
    m = np.array([1000.0, 250.0, 400.0, 250.0, 600.0])
    z = np.array([30.0, 18.0, 2.0, -14.0, -29.0])
    z -= m @ z / m.sum()                         # centre of mass at the origin, Eq. (4)
    pos = np.column_stack([np.zeros(5), np.full(5, 3.0), z])
    links = np.array([[0, 1], [1, 2], [2, 3], [3, 4]])
    if order == "reversed":
        links = links[::-1, ::-1].copy()
    elif order == "shuffled":
        links = np.array([[2, 1], [3, 4], [1, 0], [2, 3]])
    eq = mx.solve_equilibrium(m, pos, links, leo)
    n2 = mean_motion(leo.radius) ** 2
    expected = {tuple(sorted((k, k + 1))): n2 * np.sum(m[:k + 1] * z[:k + 1])
                for k in range(4)}
    got = {tuple(sorted(map(int, l))): a for l, a in zip(eq.links, eq.alpha)}
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        assert got[key] == pytest.approx(value, rel=1e-12), key


def test_to_dict_reports_the_largest_eq3_residual(leo):
    # the reported residual is the largest |Eq. (3) residual| itself (~1e-17 N here),
    # not a floor: recomputed from the residual vector
    eq = mx.chain_equilibrium([1000.0, 100.0], [110.0], leo, y=10.0)
    r = np.abs(eq.residual()).max()
    assert eq.to_dict()["max_residual_N"] == float(r)
    assert eq.to_dict()["max_residual_N"] < 1e-9 * eq.alpha.max()
