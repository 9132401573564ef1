"""Property tests (hypothesis) over random feasible chains: N = 2..8 satellites,
masses 1..1e4 kg, gaps 0.1..1e3 m (both log-uniform), orbit radii 6.6e6..4.3e7 m."""

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings, strategies as st  # noqa: E402

import momex_opt as mx  # noqa: E402

from conftest import abscissa_nd, eigs_nd, mean_motion  # noqa: E402

SETTINGS = settings(max_examples=50, deadline=None)


@st.composite
def chains(draw):
    N = draw(st.integers(2, 8))
    log_m = draw(st.lists(st.floats(0.0, 4.0), min_size=N, max_size=N))
    log_d = draw(st.lists(st.floats(-1.0, 3.0), min_size=N - 1, max_size=N - 1))
    radius = draw(st.floats(6.6e6, 4.3e7))
    y = draw(st.floats(-1e3, 1e3))
    return 10.0 ** np.array(log_m), 10.0 ** np.array(log_d), radius, y


@SETTINGS
@given(chains())
def test_chain_equilibrium_residual_at_roundoff(chain):
    # Eq. (3) residual relative to the force scale m_max n^2 L (L = max |z|). The
    # positions and Eq. (18) forces are cumulative sums of <= 8 terms, each rounded to
    # eps ~ 2.2e-16 of a quantity <= N m_max n^2 L, so the residual is a few
    # N eps ~ 1e-14 of the scale; 1e-12 is a 50x margin and still 1e6 below the
    # constructor's own acceptance threshold (1e-6).
    m, dz, radius, y = chain
    orbit = mx.Orbit(radius=radius)
    eq = mx.chain_equilibrium(m, dz, orbit, y=y)
    n2 = mean_motion(radius) ** 2                       # independent n (Kepler)
    z = eq.positions[:, 2]
    L = np.abs(z).max()
    # Eq. (3) evaluated here (not with Equilibrium.residual): x and y rows are zero
    # for x = 0, equal y; z row m n^2 z_i - sum_j alpha_ij sign(z_i - z_j).
    fz = m * n2 * z
    fz[:-1] -= eq.alpha                                  # link (i, i+1) pushes i up
    fz[1:] += eq.alpha                                   # ... and i+1 down
    scale = m.max() * n2 * L
    assert np.abs(fz).max() < 1e-12 * scale
    assert np.abs(eq.residual()).max() < 1e-12 * scale
    # Eq. (9)/(18) centre of mass on the reference and the gaps reproduced
    assert abs(np.dot(m, z)) < 1e-13 * m.sum() * L
    np.testing.assert_allclose(-np.diff(z), dz, rtol=0, atol=1e-13 * L)
    # Eq. (2): every link repulsive
    assert (eq.alpha > 0).all()


@SETTINGS
@given(chains())
def test_solve_equilibrium_reproduces_alpha(chain):
    # The general solver (leaf peeling over the link graph) on the chain's positions and
    # links must find the same forces as the Eq. (18) recursion: both are exact
    # solutions of the same nonsingular triangular system, differing by round-off. The
    # round-off is that of the sums n^2 sum_j m_j z_j, whose terms can be far larger
    # than their result (a heavy satellite near the centre of mass carries z rounded
    # at eps * the chain length): bound it by 64 eps n^2 sum(m) max|z|, which for equal
    # masses is within a factor N of the old 1e-12 * max alpha.
    m, dz, radius, y = chain
    orbit = mx.Orbit(radius=radius)
    eq = mx.chain_equilibrium(m, dz, orbit, y=y)
    # links listed in a shuffled order and orientation must not matter
    links = eq.links[::-1][:, ::-1]
    sol = mx.solve_equilibrium(m, eq.positions, links, orbit)
    scale = orbit.n**2 * m.sum() * np.abs(eq.positions[:, 2]).max()
    np.testing.assert_allclose(sol.alpha[::-1], eq.alpha, rtol=0,
                               atol=64 * np.finfo(float).eps * scale)


@SETTINGS
@given(chains(), st.floats(-1.0, 1.0))
def test_critical_gain_vs_full_model(chain, log_kd):
    # critical_gain vs eigenvalues of the full 4N model just above / below it, kd > 0,
    # relative margin 1e-3, dimensionless matrices. The critical real root moves by
    # ~1e-3 kc / kd >= 1e-3 * 4 / 10 = 4e-4 n (at least ~min(that, 1) n), while the
    # eigenvalue error is <= eps * ||A/n|| * cond(V) ~ 1e-16 * 1e8 * 1e2 = 1e-6 in the
    # worst drawn chain (where the margin itself is ~1e5 n^2, so the root is O(1)).
    m, dz, radius, _ = chain
    orbit = mx.Orbit(radius=radius)
    eq = mx.chain_equilibrium(m, dz, orbit)
    n = orbit.n
    kc = mx.critical_gain(eq)
    # independent reference for kc: lambda_max of the dense G (numpy) + 3 n^2
    lam = np.linalg.eigvals(mx.coupling_matrix(eq)).real.max()
    assert kc == pytest.approx(lam + 3 * n**2, rel=1e-10)
    assert kc >= 4 * n**2 * (1 - 1e-12)                  # the tilt mode lambda = n^2
    kd = 10.0**log_kd * n
    assert abscissa_nd(mx.inplane_matrices(eq, kc * (1 + 1e-3), kd)[0], n) < 0
    assert abscissa_nd(mx.inplane_matrices(eq, kc * (1 - 1e-3), kd)[0], n) > 0


@SETTINGS
@given(chains())
def test_stable_set_brackets_critical_gain(chain):
    # With kd > 0 the stable set is exactly (kc, inf); with kd = 0 it contains
    # (kc, inf) and any extra window lies below kc, inside (lambda - n^2/16, lambda) of
    # the top eigenvalue (module docstring / block analysis).
    m, dz, radius, _ = chain
    orbit = mx.Orbit(radius=radius)
    eq = mx.chain_equilibrium(m, dz, orbit)
    n2 = orbit.n**2
    kc = mx.critical_gain(eq)
    assert mx.stable_gains(eq, kd=0.3 * orbit.n) == [(pytest.approx(kc, rel=1e-12), np.inf)]
    sets = mx.stable_gains(eq)
    assert sets[-1] == (pytest.approx(kc, rel=1e-12), np.inf)
    lam_max = kc - 3 * n2
    # lambda_max can reach ~1e6 n^2 here, so the interval ends carry round-off of
    # ~eps * kc (not of n^2/16): slack 1e-12 * kc
    slack = 1e-12 * kc
    for lo, hi in sets[:-1]:
        assert lam_max - n2 / 16 - slack <= lo < hi <= lam_max + slack


@SETTINGS
@given(chains())
def test_kd0_stable_set_vs_eigenvalues(chain):
    # Lyapunov-stable set with kd = 0 checked by eigenvalues of the full model: inside
    # each interval (its midpoint, or 1.5 kc for the last) every eigenvalue is on the
    # imaginary axis (|Re s|/n < 1e-8, vs an eigenvalue error ~1e-16 * ||A/n|| <= 1e-9
    # for the semisimple spectrum); in each gap one has Re s/n > 1e-6 (the gap
    # midpoints sit >= n^2/32 from every block boundary, where Re s/n >= ~1e-2).
    m, dz, radius, _ = chain
    orbit = mx.Orbit(radius=radius)
    eq = mx.chain_equilibrium(m, dz, orbit)
    n = orbit.n
    sets = mx.stable_gains(eq)
    inside = [(lo + hi) / 2 for lo, hi in sets if np.isfinite(hi)] + [1.5 * sets[-1][0]]
    gaps = [(sets[k][1] + sets[k + 1][0]) / 2 for k in range(len(sets) - 1)]
    for kp in inside:
        s = eigs_nd(mx.inplane_matrices(eq, kp)[0], n)
        assert np.abs(s.real).max() < 1e-8
    for kp in gaps:
        s = eigs_nd(mx.inplane_matrices(eq, kp)[0], n)
        assert s.real.max() > 1e-6
