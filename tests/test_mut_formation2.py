"""Equilibrium's checks, field by field and on both sides of each bound (mutation
survivors of issue 13, momex_opt.formation, seventh pass).

References: Eq. (3) written out by hand (radial term 3 m n^2 x, normal term -m n^2 z),
Eq. (10) alpha = m1 n^2 z1 for a pair, n from Kepler's law (conftest), and the bounds
typed from the module's documented constants (RTOL = 1e-9, HILL_EXTENT_LIMIT = 0.05,
FORCE_SCALE_MIN = 1e-250 N). Every refusal is pinned by its exception type, its field
and its message.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import InputError
from momex_opt.exceptions import DimensionError
from momex_opt.formation import Equilibrium, check_hill_extent

from conftest import mean_motion

R = 6800e3
N2 = mean_motion(R) ** 2
RTOL = 1e-9
M = np.array([1000.0, 100.0])               # the Eq. (45) pair, z = (10, -100) m
POS = np.array([[0.0, 0.0, 10.0], [0.0, 0.0, -100.0]])
LINKS = [[0, 1]]
ALPHA = np.array([M[0] * N2 * 10.0])        # Eq. (10)


def pair(leo, **kw):
    args = dict(masses=M, positions=POS, links=LINKS, alpha=ALPHA, orbit=leo)
    args.update(kw)
    return Equilibrium(**args)


def test_arrays_are_read_only(leo):
    eq = pair(leo)
    for name in ("masses", "positions", "links", "alpha"):
        a = getattr(eq, name)
        assert not a.flags.writeable, name
        with pytest.raises(ValueError):
            a[0] = a[0]


@pytest.mark.parametrize("kw, exc, field, message", [
    (dict(positions=POS[:, :2]), DimensionError, "positions",
     "positions has shape (2, 2): expected (2, 3)"),
    (dict(positions=[[0.0, 0.0, 10.0], [0.0, np.nan, -100.0]]), InputError, "positions",
     "positions[1, 1] = nan: must be finite"),
    (dict(alpha=[1.0, 2.0]), DimensionError, "alpha", "alpha has shape (2,): expected (1,)"),
    (dict(alpha=[-1e-3]), InputError, "alpha", "alpha[0] = -0.001: must be >= 0"),
    (dict(orbit="leo"), InputError, "orbit", "orbit = 'leo': must be an Orbit"),
])
def test_each_field_is_refused_by_name(leo, kw, exc, field, message):
    with pytest.raises(exc) as err:
        pair(leo, **kw)
    assert err.value.field == field
    assert str(err.value).startswith(message)


def _scale(masses, positions):
    """force_scale by hand: max m * n^2 * max |coordinate|, N."""
    return float(np.max(masses)) * N2 * float(np.abs(positions).max())


@pytest.mark.parametrize("factor, accepted", [(999.0, True), (1000.5, False), (1003.0, False)])
def test_residual_tolerance_is_1e3_rtol_of_the_force_scale(leo, factor, accepted):
    # alpha off by d: both satellites feel d along the beam, the residual is |d|
    d = factor * RTOL * _scale(M, POS)
    if accepted:
        eq = pair(leo, alpha=ALPHA + d)
        np.testing.assert_allclose(np.abs(eq.residual()).max(), d, rtol=1e-6)
    else:
        with pytest.raises(InputError) as err:
            pair(leo, alpha=ALPHA + d)
        assert err.value.field == "alpha"
        limit = 1e3 * RTOL * _scale(M, POS)
        assert str(err.value).endswith(f"exceeds {limit:.1e} N")
        assert str(err.value).startswith("alpha does not balance satellite 0: Eq. (3) "
                                         f"residual {d:.3e} N")


def test_refusal_names_the_satellite_with_the_largest_residual(leo):
    # a third, unlinked satellite off the reference radially: only it is unbalanced
    # its residual 3 m n^2 x is 3x the tolerance 1e3 RTOL (1000 kg n^2 100 m)
    x = 3.0 * 1e3 * RTOL * _scale(M, POS) / (3 * 100.0 * N2)
    m = np.array([1000.0, 100.0, 100.0])
    pos = np.vstack([POS, [[x, 50.0, 0.0]]])
    with pytest.raises(InputError) as err:
        Equilibrium(m, pos, LINKS, ALPHA, leo)
    assert "balance satellite 2:" in str(err.value)
    assert f"residual {3 * 100.0 * N2 * x:.3e} N" in str(err.value)


def test_residual_is_eq3_by_hand(leo):
    # a radial offset within the tolerance is kept: residual = (3 m n^2 x, 0, 0)
    x = 0.25 * 1e3 * RTOL * _scale(M, POS) / (3 * M[1] * N2)
    pos = POS.copy()
    pos[1, 0] = x
    eq = pair(leo, positions=pos)
    r = eq.residual()
    assert r[1, 0] == pytest.approx(3.0 * M[1] * N2 * x
                                    + ALPHA[0] * (x / np.linalg.norm(pos[1] - pos[0])) * 1.0,
                                    rel=1e-9, abs=1e-25)
    # the along-track column has no gravity term
    assert r[1, 1] == 0.0 and r[0, 1] == 0.0
    # normal term: -m n^2 z + link force, balanced
    assert abs(r[0, 2]) < 1e-12 * ALPHA[0]


def test_to_dict_keys_units_and_values(leo):
    eq = pair(leo)
    d = eq.to_dict()
    assert list(d) == ["nsats", "orbit_radius_m", "mean_motion_rad_s",
                       "exchange_rate_uN_per_kg_per_m", "masses_kg", "positions_m", "links",
                       "alpha_N", "max_residual_N"]
    assert d["nsats"] == 2 and type(d["nsats"]) is int
    assert d["orbit_radius_m"] == R
    assert d["mean_motion_rad_s"] == pytest.approx(np.sqrt(N2), rel=1e-12)
    # n^2 in uN per kg per m (Sec. II.B.3: about 1 uN/kg/m in low Earth orbit)
    assert d["exchange_rate_uN_per_kg_per_m"] == pytest.approx(N2 * 1e6, rel=1e-12)
    assert d["masses_kg"] == [1000.0, 100.0]
    assert d["positions_m"] == POS.tolist()
    assert d["links"] == [[0, 1]]
    assert d["alpha_N"] == pytest.approx([M[0] * N2 * 10.0], rel=1e-12)


def test_a_lone_satellite_has_an_empty_integer_link_table(leo):
    eq = Equilibrium([50.0], [[0.0, 0.0, 0.0]], [], [], leo)
    assert eq.links.shape == (0, 2) and eq.links.dtype.kind == "i"
    assert eq.nlinks == 0 and eq.separations.shape == (0,)
    assert [c.tolist() for c in eq.chains()] == [[0]]


def test_float_links_with_integer_values_are_kept_as_integers(leo):
    eq = pair(leo, links=[[0.0, 1.0]])
    assert eq.links.dtype.kind == "i" and eq.links.tolist() == [[0, 1]]


@pytest.mark.parametrize("links", [[[0, 0.5]], [[0, np.inf]], [[0, np.nan]], [["0", "1"]],
                                   [[True, False]]])
def test_links_that_are_not_integer_indices_are_refused(leo, links):
    with pytest.raises(InputError) as err:
        pair(leo, links=links)
    assert err.value.field == "links"
    assert str(err.value) == "links must hold integer satellite indices"


def test_link_index_equal_to_the_satellite_count_is_refused(leo):
    with pytest.raises(InputError) as err:
        pair(leo, links=[[0, 2]])
    assert err.value.field == "links[0]"
    assert str(err.value) == "links[0] = [0, 2]: indices must be in 0..1"


def test_a_self_link_is_named_by_its_own_row(leo):
    m = np.array([1000.0, 100.0, 100.0])
    pos = np.vstack([POS, [[0.0, 50.0, 0.0]]])
    with pytest.raises(InputError) as err:
        Equilibrium(m, pos, [[0, 1], [2, 2]], [ALPHA[0], 0.0], leo)
    assert err.value.field == "links[1]"
    assert str(err.value) == "links[1] = [2, 2]: a satellite cannot link to itself"


def test_the_duplicated_pair_is_the_one_named(leo):
    eq = mx.chain_equilibrium([100.0, 100.0, 100.0], [10.0, 10.0], leo)
    with pytest.raises(InputError) as err:
        Equilibrium(eq.masses, eq.positions, [[0, 1], [1, 2], [2, 1]],
                    [eq.alpha[0], eq.alpha[1], 0.0], leo)
    assert err.value.field == "links"
    assert str(err.value) == "links: pair [1, 2] is listed more than once"


def test_chain_members_are_ordered_from_the_top(leo):
    # a three-craft chain whose satellites are listed bottom, top, middle
    eq = mx.chain_equilibrium([100.0, 200.0, 300.0], [10.0, 20.0], leo)
    order = [2, 0, 1]
    inv = np.argsort(order)
    links = [[int(inv[0]), int(inv[1])], [int(inv[1]), int(inv[2])]]
    eq2 = Equilibrium(eq.masses[order], eq.positions[order], links, eq.alpha, leo)
    (chain,) = eq2.chains()
    assert np.all(np.diff(eq2.positions[chain, 2]) < 0)
    assert chain.tolist() == [1, 2, 0]


def test_chains_are_ordered_by_along_track_position(leo):
    # three pairs at y = 20, -20, 0 whose tops are at z = 10, 15, 12 m
    parts = []
    for y, top in ((20.0, 10.0), (-20.0, 15.0), (0.0, 12.0)):
        parts.append(mx.chain_equilibrium([100.0, 100.0], [2 * top], leo, y=y))
    eq = mx.combine_equilibria(parts)
    ys = [eq.positions[c[0], 1] for c in eq.chains()]
    assert ys == [-20.0, 0.0, 20.0]


def test_hill_extent_names_the_farthest_satellite_and_accepts_the_limit(leo):
    limit = 0.05 * leo.radius
    check_hill_extent(np.array([[0.0, 0.0, limit]]), leo)           # at the limit: kept
    check_hill_extent(np.zeros((0, 3)), leo)                        # nothing to check
    pos = np.array([[0.0, 0.0, 1.0], [0.0, np.nextafter(limit, np.inf), 0.0]])
    with pytest.raises(InputError) as err:
        check_hill_extent(pos, leo, field="start")
    assert err.value.field == "start"
    assert str(err.value).startswith(f"start[1] is {pos[1, 1]:.6g} m from the reference")


def _force_limit_mass(size):
    """Mass whose force scale m n^2 size is FORCE_SCALE_MIN = 1e-250 N."""
    return 1e-250 / (N2 * size)


@pytest.mark.parametrize("factor, accepted", [(1.01, True), (0.99, False)])
def test_force_scale_bound_for_a_point_formation(leo, factor, accepted):
    # a lone satellite on the reference: the size is taken as 1 m
    m = factor * _force_limit_mass(1.0)
    if accepted:
        Equilibrium([m], [[0.0, 0.0, 0.0]], [], [], leo)
    else:
        with pytest.raises(InputError) as err:
            Equilibrium([m], [[0.0, 0.0, 0.0]], [], [], leo)
        assert err.value.field == "masses"
        assert str(err.value).startswith(f"masses[0] = {m:.3g} kg: its force scale")


@pytest.mark.parametrize("factor, accepted", [(1.01, True), (0.99, False)])
def test_force_scale_bound_below_a_metre(leo, factor, accepted):
    # a pair 0.4 m apart (size 0.2 m): both satellites at the bound's side
    size = 0.2
    m = factor * _force_limit_mass(size)
    pos = [[0.0, 0.0, size], [0.0, 0.0, -size]]
    alpha = [m * N2 * size]
    if accepted:
        Equilibrium([m, m], pos, [[0, 1]], alpha, leo)
    else:
        with pytest.raises(InputError, match=r"^masses\[0\] = "):
            Equilibrium([m, m], pos, [[0, 1]], alpha, leo)


def test_force_scale_refusal_names_the_lightest_satellite(leo):
    m_small = 0.2 * _force_limit_mass(200.0)     # the chain is ~200 m tall
    with pytest.raises(InputError) as err:
        mx.chain_equilibrium([1.0, m_small], [200.0], leo)
    assert str(err.value).startswith(f"masses[1] = {m_small:.3g} kg")


def test_force_scale_exactly_at_the_bound_is_accepted(leo):
    m = _force_limit_mass(1.0)
    for _ in range(8):            # the mass whose product rounds to the bound exactly
        f = m * (leo.n ** 2 * 1.0)
        if f == 1e-250:
            break
        m = np.nextafter(m, np.inf if f < 1e-250 else -np.inf)
    else:
        pytest.skip("no mass within 8 ulps rounds to the bound exactly")
    Equilibrium([m], [[0.0, 0.0, 0.0]], [], [], leo)


@pytest.mark.parametrize("build, what", [
    (lambda o: Equilibrium([], np.zeros((0, 3)), [], [], o), "a formation"),
    (lambda o: mx.chain_equilibrium([], [], o), "a chain"),
])
def test_no_satellites_is_refused_by_name(leo, build, what):
    with pytest.raises(DimensionError) as err:
        build(leo)
    assert err.value.field == "masses"
    assert str(err.value) == f"masses is empty: {what} needs at least one satellite"


@pytest.mark.parametrize("masses, exc, message", [
    ([1.0, -1.0], InputError, "masses[1] = -1.0: must be > 0"),
    ([1.0, 0.0], InputError, "masses[1] = 0.0: must be > 0"),
    ([[1.0, 1.0]], DimensionError, "masses has shape (1, 2): expected 1 dimension(s)"),
])
def test_chain_from_positions_checks_masses_by_name(leo, masses, exc, message):
    with pytest.raises(exc) as err:
        mx.chain_equilibrium_from_positions(masses, [1.0, -1.0], leo)
    assert err.value.field == "masses"
    assert str(err.value).startswith(message)


def test_chain_from_positions_half_a_metre_apart(leo):
    eq = mx.chain_equilibrium_from_positions([100.0, 100.0], [0.25, -0.25], leo)
    assert eq.alpha[0] == pytest.approx(100.0 * N2 * 0.25, rel=1e-9)       # Eq. (10)


@pytest.mark.parametrize("z, k", [([3.0, 3.0, 5.0], 0), ([3.0, 2.5, 4.0], 1), ([5.0, 1.0, 2.0], 1)])
def test_chain_from_positions_names_the_first_pair_out_of_order(leo, z, k):
    with pytest.raises(InputError) as err:
        mx.chain_equilibrium_from_positions([1.0, 1.0, 1.0], z, leo)
    assert err.value.field == "z"
    assert str(err.value) == (f"z[{k}] = {z[k]} m and z[{k + 1}] = {z[k + 1]} m: chain "
                              f"positions must be strictly decreasing from top to bottom "
                              f"(distinct, sorted)")


def test_chains_sit_at_y_zero_by_default(leo):
    a = mx.chain_equilibrium([100.0, 100.0], [20.0], leo)
    b = mx.chain_equilibrium_from_positions([100.0, 100.0], [10.0, -10.0], leo)
    for eq in (a, b):
        assert eq.positions[:, 1].tolist() == [0.0, 0.0]
        assert eq.positions[:, 0].tolist() == [0.0, 0.0]


def test_single_precision_float_links_are_accepted(leo):
    eq = pair(leo, links=np.array([[0.0, 1.0]], dtype=np.float32))
    assert eq.links.tolist() == [[0, 1]] and eq.links.dtype.kind == "i"


def test_residual_limit_is_printed_to_two_digits_of_1e3_rtol(leo):
    # masses chosen so that the limit 1e3 RTOL m0 n^2 100 m is 1.2496e-6 N: printed
    # "1.2e-06" (a limit 0.1 % larger would print 1.3e-06)
    m0 = 1.2496e-6 / (1e3 * RTOL * N2 * 100.0)
    masses = np.array([m0, m0 / 10.0])
    limit = 1e3 * RTOL * m0 * N2 * 100.0
    assert f"{limit:.1e}" == "1.2e-06" and f"{1.001 * limit:.1e}" == "1.3e-06"
    with pytest.raises(InputError) as err:
        Equilibrium(masses, POS, LINKS, [m0 * N2 * 10.0 + 2 * limit], leo)
    assert str(err.value).endswith("exceeds 1.2e-06 N")


def test_chain_from_positions_without_satellites_is_refused_by_name(leo):
    with pytest.raises(DimensionError) as err:
        mx.chain_equilibrium_from_positions([], [], leo)
    assert err.value.field == "masses"
    assert str(err.value) == "masses is empty: a chain needs at least one satellite"


@pytest.mark.parametrize("factor, accepted", [(0.9, True), (1.5, False)])
def test_centre_of_mass_tolerance_below_a_metre_is_rtol_times_one_metre(leo, factor, accepted):
    # a chain within 1 m of the reference: the tolerance is RTOL x 1 m (the scale is
    # the largest |z| but at least 1 m)
    zc = factor * RTOL * 1.0
    z = [0.5 + zc, -0.5 + zc]
    if accepted:
        mx.chain_equilibrium_from_positions([1.0, 1.0], z, leo)
    else:
        with pytest.raises(mx.InfeasibleEquilibriumError) as err:
            mx.chain_equilibrium_from_positions([1.0, 1.0], z, leo)
        assert err.value.reason == "center_of_mass"


def test_dispersed_pairs_names_the_first_upper_satellite_below_the_reference(leo):
    with pytest.raises(InputError) as err:
        mx.dispersed_pairs([0.0, 20.0], [0.5, -1.0], [-0.5, -1.0], [100.0, 100.0], leo)
    assert err.value.field == "z_upper[1]"
    assert str(err.value) == "z_upper[1] = -1.0 m: upper satellites must have z > 0"

