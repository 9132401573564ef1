"""Stability of PD-stabilized chains (Sec. III): the paper's roots and thresholds,
the exact critical gain and stable sets, all checked against eigenvalues of the full
4N-state model (numpy / python-control), closed forms and the paper's equations."""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import DimensionError, InputError

from conftest import abscissa_nd, eigs_nd, nondim

#: |Re s|/n below which an eigenvalue counts as on the imaginary axis. Eigenvalues of a
#: diagonalizable, O(10..200)-norm dimensionless matrix are accurate to ~1e-13; the
#: unstable cases tested below have Re s/n >= 1e-4, so 1e-8 separates them by decades.
MARGINAL = 1e-8


def _all_on_axis(A, n):
    return np.abs(eigs_nd(A, n).real).max() < MARGINAL


# ------------------------------------------------------------------ open loop, Eq. (27)
def test_eq27_open_loop_roots(paper_pair):
    # Eq. (27) s^8 + 3n^4 s^4 + 4n^6 s^2 = 0; the paper: roots 0, 0, +-n i,
    # (-1.12 +- 0.87i) n, (1.12 +- 0.87i) n. Closed form of the quartic factor
    # s^4 - n^2 s^2 + 4n^4: s^2 = n^2 (1 +- i sqrt(15))/2.
    n = paper_pair.n
    s2 = (1 + 1j * np.sqrt(15)) / 2
    r = np.sqrt(s2)
    exact = np.array([0, 0, 1j, -1j, r, -r, np.conj(r), -np.conj(r)])
    assert np.round(r.real, 2) == 1.12 and np.round(r.imag, 2) == 0.87     # paper's values
    sys = mx.inplane_model(paper_pair)
    for poles in (np.linalg.eigvals(nondim(sys.A, n)), sys.poles() / n):
        poles = np.asarray(poles)
        # The double zero is a 2x2 Jordan block (Hill drift): eigenvalue error
        # ~ sqrt(eps * ||A||) ~ 1e-7 in units of n; the simple roots are accurate
        # to ~1e-12 (well-conditioned, |s| ~ 1).
        zero = np.abs(poles) < 1e-6
        assert zero.sum() == 2
        rest = np.sort_complex(poles[~zero])
        np.testing.assert_allclose(rest, np.sort_complex(exact[2:]), atol=1e-10)
    # Eq. (27) polynomial itself (numpy.poly of the dimensionless matrix):
    c = np.poly(nondim(sys.A, n)).real
    np.testing.assert_allclose(c, [1, 0, 0, 0, 3, 0, 4, 0, 0], atol=1e-10)


#: Eq. (31) and Eq. (36) typed from the paper as integer coefficients of polynomials in
#: K = Kp / n^2 (highest power of K first), one list per power of s, highest first.
EQ31 = [[1], [0], [4, 0], [0], [6, -8, 3], [0], [4, -16, 6, 4], [0], [1, -8, 19, -12, 0]]
EQ36 = [[1], [0], [6, -5], [0], [15, -37, 21], [0], [20, -98, 124, -11], [0],
        [15, -122, 294, -205, 34], [0], [6, -73, 300, -457, 132, 72], [0],
        [1, -17, 109, -327, 450, -216, 0]]


def _eval(table, K):
    """Coefficient values and, per coefficient, sum |c_j| K^j: the size of the terms that
    cancel, which bounds the round-off of any evaluation (~1e-16 of it)."""
    val = np.array([np.polyval(c, K) for c in table])
    size = np.array([np.polyval(np.abs(c), abs(K)) for c in table])
    return val, size


@pytest.mark.parametrize("K", [0.0, 3.99, 4.01, 8.0])
def test_characteristic_polynomial_eq27_eq31(paper_pair, K):
    # Eq. (30)-(31) (kd = 0), nondimensional: coefficient of s^(8-j) divided by n^j.
    # K = 0 gives Eq. (27): s^8 + 3 s^4 + 4 s^2.
    n = paper_pair.n
    ref, size = _eval(EQ31, K)
    p = mx.characteristic_polynomial(paper_pair, K * n**2) / n ** np.arange(9)
    # product of two quartics vs the expanded form: round-off ~ few eps * term size
    np.testing.assert_allclose(p, ref, rtol=0, atol=1e-13 * size.max())
    if K == 0.0:
        np.testing.assert_allclose(p, [1, 0, 0, 0, 3, 0, 4, 0, 0], atol=1e-13)


@pytest.mark.parametrize("K", [0.0, 5.99, 6.01, 9.0])
def test_characteristic_polynomial_eq36(three_equal, K):
    # Eq. (35)-(36), three equal masses, equal spacing. Verified symbolically in
    # test_symbolic.py: the printed coefficients are right.
    n = three_equal.n
    ref, size = _eval(EQ36, K)
    p = mx.characteristic_polynomial(three_equal, K * n**2) / n ** np.arange(13)
    np.testing.assert_allclose(p, ref, rtol=0, atol=1e-13 * size.max())


# ---------------------------------------------------------------- paper thresholds
@pytest.mark.parametrize("m1, m2, d", [(1000.0, 100.0, 110.0), (1.0, 1.0, 5.0),
                                       (1.0, 1e4, 0.3), (250.0, 3.0, 900.0)])
def test_eq32_two_craft_any_masses(leo, m1, m2, d):
    # Eq. (32): Kp > 4n^2, independent of the mass ratio (Eq. 26: psi1 + psi2 = n^2).
    eq = mx.chain_equilibrium([m1, m2], [d], leo)
    n = leo.n
    kc = mx.critical_gain(eq)
    assert kc / n**2 == pytest.approx(4.0, rel=1e-12)
    assert mx.two_craft_gain_bound(n) == pytest.approx(4 * n**2, rel=1e-15)
    # Sec. V, Fig. 4/5: 4.01 n^2 stable, 3.99 n^2 unstable (here with kd = 0.5 n for
    # asymptotic stability; the near-critical real root is ~1e-2 n away from 0).
    kd = 0.5 * n
    assert abscissa_nd(mx.inplane_matrices(eq, 4.01 * n**2, kd)[0], n) < -1e-4
    assert abscissa_nd(mx.inplane_matrices(eq, 3.99 * n**2, kd)[0], n) > 1e-4
    # and with kd = 0 the 4.01 n^2 motion is periodic (Fig. 4: "neutrally stable")
    assert _all_on_axis(mx.inplane_matrices(eq, 4.01 * n**2)[0], n)


def test_eq37_three_equal_equal_spacing(three_equal):
    # Eq. (37): 6 n^2 for three equal masses with equal spacing (G eigenvalues 0, 1, 3 n^2).
    n = three_equal.n
    assert mx.critical_gain(three_equal) / n**2 == pytest.approx(6.0, rel=1e-12)
    assert mx.three_craft_gain_bound(n) == pytest.approx(6 * n**2, rel=1e-15)
    np.testing.assert_allclose(mx.coupling_eigenvalues(three_equal) / n**2, [0, 1, 3], atol=1e-12)


def test_eq47_five_craft_13(five_craft):
    # Eq. (38) with N = 5: (6 - 5 + 3 + 4 + 5) n^2 = 13 n^2 (Sec. V).
    n = five_craft.n
    assert mx.critical_gain(five_craft) / n**2 == pytest.approx(13.0, rel=1e-12)
    # Fig. 8 / Fig. 9: 13.01 n^2 stable, 12.99 n^2 unstable (with kd > 0)
    kd = 0.5 * n
    assert abscissa_nd(mx.inplane_matrices(five_craft, 13.01 * n**2, kd)[0], n) < -1e-5
    assert abscissa_nd(mx.inplane_matrices(five_craft, 12.99 * n**2, kd)[0], n) > 1e-5


@pytest.mark.parametrize("N", range(2, 11))
def test_eq38_equal_masses_equal_spacing(leo, N):
    # Eq. (38) typed from the paper: Kp > (6 - N + sum_{i=3}^{N} i) n^2.
    bound = 6 - N + sum(range(3, N + 1))
    eq = mx.chain_equilibrium([700.0] * N, [15.0] * (N - 1), leo)
    n = leo.n
    # stebz bisection and dense eigensolvers agree to ~eps * lambda_max
    assert mx.critical_gain(eq) / n**2 == pytest.approx(bound, rel=1e-12)
    assert mx.paper_gain_bound(N, n) / n**2 == pytest.approx(bound, rel=1e-14)
    # second method: lambda_max of the dense G (numpy) + 3 n^2
    lam = np.linalg.eigvals(mx.coupling_matrix(eq)).real.max()
    assert (lam + 3 * n**2) / n**2 == pytest.approx(bound, rel=1e-12)


# --------------------------------------------------------- full model vs critical gain
def _cases(leo):
    return {
        "eq45": mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], leo),
        "eq47": mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, leo),
        "three_equal": mx.chain_equilibrium([1.0] * 3, [1.0, 1.0], leo),
        "unequal_spacing": mx.chain_equilibrium([1.0] * 3, [1.0, 2.0], leo),
        "unequal_masses": mx.chain_equilibrium([50.0, 2.0, 300.0, 9.0], [3.0, 0.5, 8.0], leo),
        "light_middle": mx.chain_equilibrium([1.0, 0.01, 1.0], [1.0, 1.0], leo),
        "two_chains": mx.combine_equilibria([
            mx.chain_equilibrium([5.0, 1.0, 2.0], [2.0, 3.0], leo, y=0.0),
            mx.chain_equilibrium([1.0, 1.0], [4.0], leo, y=20.0)]),
    }


@pytest.mark.parametrize("name", ["eq45", "eq47", "three_equal", "unequal_spacing",
                                  "unequal_masses", "light_middle", "two_chains"])
@pytest.mark.parametrize("kd_n", [0.1, 1.0, 5.0])
def test_critical_gain_vs_full_eigenvalues(leo, name, kd_n):
    # critical_gain vs the spectral abscissa of the full 4N model (numpy eigvals) just
    # above / below it. Near kc the critical real root is s ~ -a0/a1 with
    # |a0| ~ 3n^2 * 1e-3 kc and a1 ~ 3 n^2 kd, i.e. |s|/n ~ 1e-3 (kc/n^2)/(kd/n) >= 8e-4
    # here (kc = 4 n^2, kd = 5 n), far above the ~1e-12 eigenvalue error.
    eq = _cases(leo)[name]
    n = leo.n
    kc = mx.critical_gain(eq)
    kd = kd_n * n
    above = abscissa_nd(mx.inplane_matrices(eq, kc * (1 + 1e-3), kd)[0], n)
    below = abscissa_nd(mx.inplane_matrices(eq, kc * (1 - 1e-3), kd)[0], n)
    assert above < -1e-5
    assert below > 1e-5
    # python-control's poles() on the StateSpace agree (second eigen-solver path)
    sys = mx.inplane_model(eq, kc * (1 - 1e-3), kd)
    assert (sys.poles().real.max() / n) == pytest.approx(below, rel=1e-6)
    # kd = 0 just above kc: Lyapunov stable, every eigenvalue on the imaginary axis
    assert _all_on_axis(mx.inplane_matrices(eq, kc * (1 + 1e-3))[0], n)
    # spectral_abscissa on the same matrix (SI units) agrees with the dimensionless one
    A = mx.inplane_matrices(eq, kc * (1 - 1e-3), kd)[0]
    assert mx.spectral_abscissa(A) / n == pytest.approx(below, rel=1e-6)
    assert mx.spectral_abscissa(mx.inplane_model(eq, kc * (1 - 1e-3), kd)) / n == \
        pytest.approx(below, rel=1e-6)


def test_critical_gain_three_craft_closed_form(leo):
    # Three craft, any masses: G has eigenvalues 0, n^2 (translation, tilt) and, from
    # the trace, tr(G) - n^2 with tr(G) = sum_i sum_j alpha_ij/(m_i d_ij). So
    # kc = 3n^2 + max(n^2, tr(G) - n^2) (closed form; G's entries from Eq. 25/34).
    n2 = leo.n**2
    for m, dz in (([1.0, 1.0, 1.0], [1.0, 2.0]), ([3.0, 1.0, 7.0], [2.0, 0.4]),
                  ([1.0, 0.01, 1.0], [1.0, 1.0]), ([10.0, 20.0, 1.0], [5.0, 5.0])):
        eq = mx.chain_equilibrium(m, dz, leo)
        a12, a23 = eq.alpha
        tr = a12 / (m[0] * dz[0]) + a12 / (m[1] * dz[0]) + a23 / (m[1] * dz[1]) + a23 / (m[2] * dz[1])
        ref = 3 * n2 + max(n2, tr - n2)
        assert mx.critical_gain(eq) == pytest.approx(ref, rel=1e-12)


# ---------------------------------------------------- where the paper's bounds fail
def test_eq37_not_sufficient_unequal_spacing(leo):
    # Three equal masses, gaps d and 2d: z = 4/3, 1/3, -5/3 d (Eq. 18), psi_a =
    # alpha12/(m d) = 4/3 n^2, psi_b = alpha23/(m 2d) = 5/6 n^2; the non-trivial G
    # eigenvalues solve l^2 - 2(a+b) l + 3ab = 0: l = (a+b) +- sqrt(a^2 - ab + b^2)
    # = 13/6 +- 7/6, i.e. 1 and 10/3 (n^2). Hence kc = 3 + 10/3 = 19/3 n^2 > 6 n^2.
    eq = mx.chain_equilibrium([100.0] * 3, [4.0, 8.0], leo)
    n = leo.n
    kc = mx.critical_gain(eq)
    assert kc / n**2 == pytest.approx(19 / 3, rel=1e-12)
    assert kc > mx.three_craft_gain_bound(n)
    np.testing.assert_allclose(mx.coupling_eigenvalues(eq) / n**2, [0, 1, 10 / 3], atol=1e-12)
    # kp = 6.01 n^2 satisfies Eq. (37) but the full model has an eigenvalue with
    # positive real part for any kd > 0: at k = 6.01 - 10/3 = 2.677 < 3 the block
    # constant k(k - 3) < 0 gives a positive real root (~0.3 n for kd = 0.5 n).
    for kd_n in (0.1, 0.5, 2.0):
        s = eigs_nd(mx.inplane_matrices(eq, 6.01 * n**2, kd_n * n)[0], n)
        assert s.real.max() > 1e-3
    rep = mx.stability_report(eq, kd=0.5 * n).summary()
    assert rep["paper_bound_sufficient"] is False and rep["paper_bound_valid"] is False
    assert rep["critical_gain_n2"] == pytest.approx(19 / 3, rel=1e-12)


# -------------------------------------------------------------- kd = 0 stable sets
def test_five_craft_lyapunov_window(five_craft):
    # Module docstring / block analysis: G eigenvalues 0, 1, 3, 6, 10 n^2 (k(k+1)/2),
    # kd = 0 stable set = (10 - 1/16, 10) U (13, inf) n^2 = (159/16, 10) U (13, inf).
    n = five_craft.n
    sets = np.array(mx.stable_gains(five_craft)) / n**2
    np.testing.assert_allclose(sets, [[159 / 16, 10], [13, np.inf]], rtol=1e-12)
    for K in (9.94, 9.96875, 9.99, 13.01, 20.0):          # inside the set
        assert _all_on_axis(mx.inplane_matrices(five_craft, K * n**2)[0], n), K
    for K in (9.9, 10.05, 11.5, 12.99, 4.0):              # outside
        assert abscissa_nd(mx.inplane_matrices(five_craft, K * n**2)[0], n) > 1e-3, K
    # with kd > 0 the window disappears: only (13, inf)
    sets_d = np.array(mx.stable_gains(five_craft, kd=0.2 * n)) / n**2
    np.testing.assert_allclose(sets_d, [[13, np.inf]], rtol=1e-12)
    assert abscissa_nd(mx.inplane_matrices(five_craft, 9.96875 * n**2, 0.2 * n)[0], n) > 1e-4


def _probe_points(sets):
    """Midpoints of the finite intervals, 1.5x the last lower end, and midpoints of the
    gaps plus a point below the first interval."""
    inside = [(lo + hi) / 2 for lo, hi in sets if np.isfinite(hi)] + [sets[-1][0] * 1.5]
    gaps = [(sets[k][1] + sets[k + 1][0]) / 2 for k in range(len(sets) - 1)]
    lo0 = sets[0][0]
    gaps.append(lo0 - 0.25 * abs(lo0))
    return inside, gaps


def test_unequal_chains_kd0_sets_checked_by_eigenvalues(leo):
    # Unequal chains: the kd = 0 set is a union of intervals; in at least one case
    # (a light middle satellite: G eigenvalues 0, 1, 201 n^2 by the trace argument)
    # it is not one interval. Each interval's interior is stable, each gap unstable.
    n = leo.n
    cases = _cases(leo)
    n_intervals = {}
    for name in ("unequal_spacing", "unequal_masses", "light_middle", "two_chains"):
        eq = cases[name]
        sets = mx.stable_gains(eq)
        n_intervals[name] = len(sets)
        inside, gaps = _probe_points(sets)
        for kp in inside:
            assert _all_on_axis(mx.inplane_matrices(eq, kp)[0], n), (name, kp / n**2)
        for kp in gaps:
            assert abscissa_nd(mx.inplane_matrices(eq, kp)[0], n) > 1e-4, (name, kp / n**2)
    assert max(n_intervals.values()) >= 2
    # light middle: exactly (201 - 1/16, 201) U (204, inf) n^2
    sets = np.array(mx.stable_gains(cases["light_middle"])) / n**2
    np.testing.assert_allclose(sets, [[201 - 1 / 16, 201], [204, np.inf]], rtol=1e-12)


def test_relative_along_track_two_craft(paper_pair):
    # Relative along-track control (variant after Eq. 28): the centroid mode's y
    # feedback is removed, its x part is s^2 + kp + n^2 (needs kp > -n^2), and the
    # relative mode (lambda = n^2) keeps (15/16, 1) U (4, inf) n^2: the union is
    # (15/16, 1) U (4, inf) n^2.
    eq = paper_pair
    n = eq.n
    sets = np.array(mx.stable_gains(eq, along_track="relative")) / n**2
    np.testing.assert_allclose(sets, [[15 / 16, 1], [4, np.inf]], rtol=1e-12)
    assert mx.critical_gain(eq, along_track="relative") / n**2 == pytest.approx(4, rel=1e-12)

    def drift_free(kp, kd=0.0):
        A = mx.inplane_matrices(eq, kp * n**2, kd * n, along_track="relative")[0]
        s = eigs_nd(A, n)
        s = s[np.argsort(np.abs(s))]
        # the along-track drift of the centroid is a double zero, the centroid block
        # being s^2 (s^2 + kd s + kp + n^2): a Jordan block, error ~ sqrt(eps) ~ 1e-8;
        # set it aside
        assert np.abs(s[:2]).max() < 1e-6
        assert np.abs(s[2:]).min() > 1e-2
        return s[2:]

    for K in (0.96875, 0.99, 4.01, 6.0):                   # inside the set
        assert np.abs(drift_free(K).real).max() < MARGINAL, K
    for K in (0.5, 0.93, 1.01, 2.5, 3.99):                 # outside
        assert drift_free(K).real.max() > 1e-3, K
    # With kd > 0 the window closes: asymptotically stable (apart from the drift)
    # exactly above 4 n^2.
    sets_d = np.array(mx.stable_gains(eq, kd=0.3 * n, along_track="relative")) / n**2
    np.testing.assert_allclose(sets_d, [[4, np.inf]], rtol=1e-12)
    assert drift_free(4.01, 0.3).real.max() < -1e-4
    assert drift_free(3.99, 0.3).real.max() > 1e-4
    assert drift_free(0.96875, 0.3).real.max() > 1e-4


def test_relative_along_track_without_links(leo):
    # No link: every satellite is its own chain, so under the relative law each one is a
    # chain centroid whose y drift is set aside and whose x is s^2 + kd s + kp + n^2
    # (variant after Eq. 28): stable iff kp > -n^2, whatever the masses. The generic
    # lambda_max + 3 n^2 (= 3 n^2 here) would contradict stable_gains.
    eq = mx.solve_equilibrium([100.0, 300.0, 50.0], [[0, 0, 0], [0, 10.0, 0], [0, -25.0, 0]],
                              [], leo)
    n = eq.n
    assert eq.links.shape[0] == 0 and len(eq.chains()) == eq.nsats == 3
    assert mx.critical_gain(eq, along_track="relative") == pytest.approx(-n**2, rel=1e-15)
    assert mx.critical_gain(eq) == pytest.approx(3 * n**2, rel=1e-15)      # absolute law
    for kd in (0.0, 0.3 * n):
        sets = np.array(mx.stable_gains(eq, kd=kd, along_track="relative")) / n**2
        np.testing.assert_allclose(sets, [[-1.0, np.inf]], rtol=1e-15)
    # the consistent reference: eigenvalues of the 12-state model, the 3 y drifts (a
    # double zero each, s^2) set aside; x then has roots of s^2 + kd s + (K + 1) n^2
    kd = 0.3
    for K, stable in ((-0.99, True), (-0.5, True), (2.0, True), (-1.01, False), (-2.0, False)):
        A = mx.inplane_matrices(eq, K * n**2, kd * n, along_track="relative")[0]
        s = eigs_nd(A, n)
        s = s[np.argsort(np.abs(s))]
        assert np.abs(s[:6]).max() < 1e-6
        x_roots = np.roots([1.0, kd, K + 1.0])
        ref = np.repeat(x_roots, 3)
        for part in (np.real, np.imag):    # triple roots: compare the parts as sorted sets
            np.testing.assert_allclose(np.sort(part(s[6:])), np.sort(part(ref)), atol=1e-9)
        assert (s[6:].real.max() < -1e-4) == stable, K
        assert (s[6:].real.max() > 1e-4) == (not stable), K


def test_negative_kd_never_stable(paper_pair):
    # s^3 coefficient 2 kd < 0: no block is Hurwitz (Routh's necessary condition).
    n = paper_pair.n
    assert mx.stable_gains(paper_pair, kd=-0.1 * n) == []
    assert abscissa_nd(mx.inplane_matrices(paper_pair, 10 * n**2, -0.1 * n)[0], n) > 0


# ------------------------------------------------------------------- report and input
def test_stability_report_eq47(five_craft):
    rep = mx.stability_report(five_craft).summary()
    assert rep["critical_gain_n2"] == pytest.approx(13.0, rel=1e-12)       # Eq. (38)
    assert rep["paper_bound_n2"] == pytest.approx(13.0, rel=1e-14)
    assert rep["paper_bound_valid"] is True and rep["paper_bound_sufficient"] is True
    np.testing.assert_allclose(rep["coupling_eigenvalues_n2"], [0, 1, 3, 6, 10], atol=1e-12)
    np.testing.assert_allclose(rep["stable_gains_n2"], [[159 / 16, 10], [13, np.inf]], rtol=1e-12)


def test_block_polynomial_matches_4x4_block(leo):
    # The modal block x'' = 2n y' + (3n^2 + l - kp) x - kd x', y'' = -2n x' + (l - kp) y
    # - kd y': numpy.poly of its 4x4 matrix (nondimensional, n = 1).
    for lam, kp, kd in ((0.0, 4.0, 0.0), (1.0, 2.5, 0.7), (10.0, 13.01, 0.1), (3.0, 0.0, 2.0)):
        A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                      [3 + lam - kp, 0, -kd, 2], [0, lam - kp, -2, -kd]])
        np.testing.assert_allclose(mx.block_polynomial(lam, 1.0, kp, kd), np.poly(A).real,
                                   rtol=0, atol=1e-11 * max(1.0, kp) ** 2)


def test_stability_bad_input(paper_pair):
    with pytest.raises(InputError, match=r"N = 1: must be an integer >= 2") as err:
        mx.paper_gain_bound(1, 1e-3)
    assert err.value.field == "N"
    with pytest.raises(InputError, match=r"n = -1\.0: must be > 0"):
        mx.two_craft_gain_bound(-1.0)
    with pytest.raises(InputError, match=r"kd = nan: must be finite"):
        mx.stable_gains(paper_pair, kd=np.nan)
    with pytest.raises(InputError, match=r"along_track = 'both'"):
        mx.critical_gain(paper_pair, along_track="both")
    with pytest.raises(InputError, match=r"A has shape \(2, 3\): must be square"):
        mx.spectral_abscissa(np.ones((2, 3)))
    with pytest.raises(InputError, match=r"equilibrium = .*must be an Equilibrium"):
        mx.critical_gain(None)


def test_free_flyer_3n2(leo):
    # Sec. III.A: "a free-flying satellite without momentum exchange yields a minimum
    # gain of 3 n^2" (Hill's equations with PD feedback, block lambda = 0).
    eq = mx.chain_equilibrium([10.0], [], leo)
    n = leo.n
    assert mx.critical_gain(eq) / n**2 == pytest.approx(3.0, rel=1e-14)
    assert abscissa_nd(mx.inplane_matrices(eq, 3.003 * n**2, 0.5 * n)[0], n) < -1e-4
    assert abscissa_nd(mx.inplane_matrices(eq, 2.997 * n**2, 0.5 * n)[0], n) > 1e-4
    # kd = 0: (-1/16, 0) U (3, inf) n^2
    sets = np.array(mx.stable_gains(eq)) / n**2
    np.testing.assert_allclose(sets, [[-1 / 16, 0], [3, np.inf]], rtol=1e-12, atol=1e-15)


def test_stability_report_is_a_frozen_result(five_craft):
    # the report's fields are the analysis functions' own results, in SI
    import dataclasses
    rep = mx.stability_report(five_craft, kd=0.1 * five_craft.n)
    assert rep.critical_gain == mx.critical_gain(five_craft)
    assert list(rep.stable_gains) == [tuple(iv) for iv in
                                      mx.stable_gains(five_craft, kd=0.1 * five_craft.n)]
    np.testing.assert_array_equal(rep.coupling_eigenvalues, mx.coupling_eigenvalues(five_craft))
    assert rep.summary()["critical_gain_n2"] == rep.critical_gain / five_craft.n**2
    with pytest.raises(dataclasses.FrozenInstanceError):
        rep.critical_gain = 0.0


# ------------------------------------- gaps found by mutation testing (issue 13)
def test_block_polynomial_default_kd_is_zero():
    # kd defaults to 0: s^4 + (2k + n^2) s^2 + k (k - 3n^2), k = kp - lam (Eq. 30)
    lam, n, kp = 1.0, 1.0, 4.5
    k = kp - lam
    np.testing.assert_array_equal(mx.block_polynomial(lam, n, kp),
                                  [1.0, 0.0, 2 * k + n * n, 0.0, k * (k - 3 * n * n)])


def test_input_errors_name_their_field(paper_pair):
    # each public function names the argument it refuses (field and message)
    cases = [
        (lambda: mx.characteristic_polynomial(paper_pair, "x"), InputError, "kp", r"^kp "),
        (lambda: mx.characteristic_polynomial(paper_pair, 1e-6, np.inf), InputError, "kd",
         r"^kd = inf: must be finite"),
        (lambda: mx.spectral_abscissa(np.ones(3)), DimensionError, "A", r"^A has shape \(3,\)"),
        (lambda: mx.spectral_abscissa(np.ones((2, 3))), InputError, "A", r"^A has shape \(2, 3\)"),
        (lambda: mx.three_craft_gain_bound(-1.0), InputError, "n", r"^n = -1\.0: must be > 0"),
        (lambda: mx.three_craft_gain_bound(0.0), InputError, "n", r"^n = 0\.0: must be > 0"),
        (lambda: mx.paper_gain_bound(4, -2.0), InputError, "n", r"^n = -2\.0: must be > 0"),
        (lambda: mx.paper_gain_bound(4, 0.0), InputError, "n", r"^n = 0\.0: must be > 0"),
        (lambda: mx.paper_gain_bound(2.5, 1e-3), InputError, "N", r"^N = 2\.5: must be an integer"),
        (lambda: mx.paper_gain_bound(3.0, 1e-3), InputError, "N", r"^N = 3\.0: must be an integer"),
        (lambda: mx.paper_gain_bound(True, 1e-3), InputError, "N", r"^N = True: must be an integer"),
    ]
    for call, exc, field, msg in cases:
        with pytest.raises(exc, match=msg) as err:
            call()
        assert err.value.field == field, msg
    for f in (mx.critical_gain, mx.stable_gains, mx.stability_report,
              lambda e: mx.characteristic_polynomial(e, 1.0)):
        with pytest.raises(InputError, match=r"^equilibrium = None: must be an Equilibrium") as err:
            f(None)
        assert err.value.field == "equilibrium"
    # an integer of numpy's kind is an integer: Eq. (38) for N = 3 is 6 n^2
    assert mx.paper_gain_bound(np.int64(3), 2.0) == 6 * 4.0


def _no_links(leo):
    return mx.solve_equilibrium([100.0, 300.0, 50.0], [[0, 0, 0], [0, 10.0, 0], [0, -25.0, 0]],
                                [], leo)


def test_stability_report_fields_and_summary_keys(leo, paper_pair):
    eq = _no_links(leo)
    n = eq.n
    rep = mx.stability_report(eq, kd=0.25 * n, along_track="relative")
    # the along-track law reaches both analyses: -n^2 and (-n^2, inf), not 3 n^2
    assert rep.critical_gain == pytest.approx(-n**2, rel=1e-15)
    assert rep.stable_gains == ((pytest.approx(-n**2, rel=1e-15), np.inf),)
    assert rep.nsats == 3 and isinstance(rep.nsats, int)
    assert rep.kd == 0.25 * n and isinstance(rep.kd, float)
    assert rep.along_track == "relative" and rep.mean_motion == n
    # three chains: Eq. (38) is for a single chain, so no paper keys
    assert rep.paper_bound is None and rep.paper_bound_valid is None
    s = rep.summary()
    assert s == {"nsats": 3, "mean_motion_rad_s": n, "kd_per_s": 0.25 * n,
                 "along_track": "relative", "coupling_eigenvalues_n2": [0.0, 0.0, 0.0],
                 "critical_gain_per_s2": rep.critical_gain,
                 "critical_gain_n2": pytest.approx(-1.0, rel=1e-15),
                 "stable_gains_per_s2": [[rep.critical_gain, np.inf]],
                 "stable_gains_n2": [[pytest.approx(-1.0, rel=1e-15), np.inf]]}
    # two craft, unequal masses: Eq. (32) applies (N = 2), 4 n^2, exact
    rep2 = mx.stability_report(paper_pair)
    assert rep2.paper_bound == pytest.approx(4 * n**2, rel=1e-15)
    assert rep2.paper_bound_valid is True and rep2.paper_bound_sufficient is True
    s2 = rep2.summary()
    assert set(s2) == set(s) | {"paper_bound_n2", "paper_bound_valid", "paper_bound_sufficient"}
    assert s2["paper_bound_n2"] == pytest.approx(4.0, rel=1e-15)


@pytest.mark.parametrize("masses, separations, valid", [
    ([500.0, 500.0, 500.0], [10.0, 10.0], True),
    ([500.0, 500.0 * (1 + 1e-6), 500.0], [10.0, 10.0], False),   # within allclose's default
    ([500.0, 500.0, 500.0], [10.0, 10.0 * (1 + 1e-6)], False),   # rtol 1e-5, not 1e-12
    ([300.0, 80.0, 150.0], [4.0, 9.0], False),
    ([500.0, 500.0, 500.0], [5.0, 15.0], False),
])
def test_paper_bound_valid_only_for_equal_masses_and_spacing(leo, masses, separations, valid):
    eq = mx.chain_equilibrium(masses, separations, leo)
    n = eq.n
    rep = mx.stability_report(eq)
    assert rep.paper_bound == pytest.approx(6 * n**2, rel=1e-15)        # Eq. (37)
    assert rep.paper_bound_valid is valid
    # sufficiency against the reference critical gain: top eigenvalue of G (numpy) + 3 n^2
    kc = float(np.linalg.eigvals(mx.coupling_matrix(eq)).real.max()) + 3 * n**2
    assert rep.paper_bound_sufficient is bool(6 * n**2 >= kc * (1 - 1e-9))
    if separations == [5.0, 15.0]:
        assert rep.paper_bound_sufficient is False      # unequal spacing: not sufficient


@pytest.mark.parametrize("N, listed", [(50, True), (51, False)])
def test_summary_lists_eigenvalues_up_to_50_satellites(leo, N, listed):
    eq = mx.chain_equilibrium([100.0] * N, [1.0] * (N - 1), leo)
    s = mx.stability_report(eq).summary()
    if listed:
        lam = np.sort(np.linalg.eigvals(mx.coupling_matrix(eq)).real) / eq.n**2
        np.testing.assert_allclose(s["coupling_eigenvalues_n2"], lam, rtol=0,
                                   atol=1e-9 * lam.max())
    else:
        assert s["coupling_eigenvalues_n2"] is None
