"""stability and linear: what the ninth mutation pass found unpinned (issue 13).

References: the documented round-off rule of ``stable_gains`` (intervals narrower than
64 N eps (lambda_max + 3 n^2) are dropped), applied to eigenvalues chosen so that the
interval's width is known in closed form; the Eq. (45) pair, whose coupling eigenvalue
is exactly n^2 (so its critical gain is 4 n^2, lambda_max + 3 n^2); a formation with a
link that carries no force.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import stability as st
from momex_opt.exceptions import InputError
from momex_opt.linear import coupling_tridiagonal

EPS = np.finfo(float).eps
LEO = mx.Orbit(radius=6800e3)


@pytest.mark.parametrize("factor, kept", [(0.99, False), (1.005, True), (1.02, True)])
def test_stable_gains_drops_intervals_below_the_eigenvalue_error_bound(monkeypatch, factor,
                                                                      kept):
    """kd = 0: with eigenvalues 0 and 3n^2 + w the stable set has the window
    (3n^2, 3n^2 + w) (block 0 allows kp > 3n^2, block 1 its window (lam - n^2/16,
    lam)), of width w; it is kept iff w > 64 N eps (lambda_max + 3n^2), N = 2."""
    eq = mx.chain_equilibrium([1000.0, 1000.0], [10.0], LEO)
    n2 = eq.n ** 2
    tol = 64 * 2 * EPS * (6 * n2)
    w = factor * tol
    lam = np.array([0.0, 3 * n2 + w])
    monkeypatch.setattr(st, "_modes", lambda e, a: (lam, np.array([True, True])))
    got = st.stable_gains(eq, 0.0)
    assert got[-1] == (lam[1] + 3 * n2, np.inf)
    windows = got[:-1]
    if kept:
        assert len(windows) == 1
        lo, hi = windows[0]
        assert lo == 3 * n2 and hi == lam[1]
        assert hi - lo == pytest.approx(w, rel=1e-3)
    else:
        assert windows == []


@pytest.mark.parametrize("name", ["kp", "kd"])
@pytest.mark.parametrize("bad", ["x", float("nan"), True])
def test_block_polynomial_names_the_gain(name, bad):
    args = {"lam": 0.0, "n": 1e-3, "kp": 1e-5, "kd": 0.0}
    args[name] = bad
    with pytest.raises(InputError) as e:
        st.block_polynomial(**args)
    assert e.value.field == name
    assert str(e.value).startswith(f"{name} = ")


def test_report_repr_quotes_the_critical_gain_in_units_of_n2():
    pair = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], LEO, y=10.0)
    rep = st.stability_report(pair, kd=0.1 * LEO.n)
    # Eq. (45): coupling eigenvalue n^2 exactly, so the critical gain is 4 n^2
    assert rep.critical_gain == pytest.approx(4 * LEO.n ** 2, rel=1e-12)
    assert repr(rep) == (f"<StabilityReport N=2 critical_gain=4 n^2 kd={0.1 * LEO.n:.3g} 1/s "
                         f"along_track=absolute>")


def test_tridiagonal_form_ignores_links_without_force():
    """A third craft on the along-track axis, linked to the first with no force (its
    link is not a beam): the force-carrying links are one chain, and the tridiagonal
    form is that chain's plus a zero row, with G's eigenvalues."""
    eq = mx.solve_equilibrium([1000.0, 100.0, 50.0],
                              [[0.0, 0.0, 10.0], [0.0, 0.0, -100.0], [0.0, 50.0, 0.0]],
                              np.array([[0, 1], [0, 2]]), LEO)
    assert eq.alpha[1] == 0.0 and eq.alpha[0] > 0
    order, d, off = coupling_tridiagonal(eq)
    np.testing.assert_array_equal(order, [0, 1, 2])
    w = eq.alpha[0] / 110.0                       # alpha / d of the active link, N/m
    np.testing.assert_allclose(d, [w / 1000.0, w / 100.0, 0.0], rtol=1e-12)
    np.testing.assert_allclose(off, [-w / np.sqrt(1000.0 * 100.0), 0.0], rtol=1e-12)
    T = np.diag(d) + np.diag(off, 1) + np.diag(off, -1)
    np.testing.assert_allclose(np.linalg.eigvalsh(T), mx.coupling_eigenvalues(eq),
                               rtol=1e-12, atol=1e-12 * LEO.n ** 2)


def test_inplane_matrices_default_is_the_open_loop():
    """Without gains, Eq. (34) is the open loop: A's last 2N rows are the Hill and
    coupling terms alone, and the default equals kp = kd = 0 given explicitly."""
    eq = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], LEO, y=10.0)
    A, B = mx.inplane_matrices(eq)
    A0, B0 = mx.inplane_matrices(eq, 0.0, 0.0)
    np.testing.assert_array_equal(A, A0)
    np.testing.assert_array_equal(B, B0)
    # open loop: the eigenvalues of the block polynomials (lam = 0 and n^2, kp = kd = 0)
    n = eq.n
    want = list(np.concatenate([np.roots(st.block_polynomial(lam, n, 0.0))
                                for lam in (0.0, n * n)]))
    for w in np.linalg.eigvals(A):                 # match each computed eigenvalue once
        i = int(np.argmin([abs(w - v) for v in want]))
        assert abs(w - want.pop(i)) < 1e-6 * n


def test_outofplane_matrices_default_is_the_open_loop():
    """Out of plane (z), the open loop is an oscillator at n per craft: z'' = -n^2 z."""
    eq = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], LEO, y=10.0)
    A, B = mx.outofplane_matrices(eq)
    A0, B0 = mx.outofplane_matrices(eq, 0.0, 0.0)
    np.testing.assert_array_equal(A, A0)
    np.testing.assert_array_equal(B, B0)
    assert np.abs(np.linalg.eigvals(A).real).max() < 1e-9 * eq.n      # undamped
