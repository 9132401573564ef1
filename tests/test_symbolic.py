"""Symbolic derivation (sympy) of the paper's characteristic polynomials from its
matrices, Eq. (24)/(29) and Eq. (34), compared coefficient by coefficient with
Eq. (27), (30)-(31), (35)-(36), and numerically with momex_opt and numpy.poly.

Result of the comparison: Eq. (27), (31) and (36) as printed are all correct (no
coefficient typo); the extracted text only runs "a6 = 4Kp" and "a4 = ..." together.
"""

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

import momex_opt as mx  # noqa: E402

from conftest import nondim  # noqa: E402

s, n, Kp, kd = sp.symbols("s n K_p k_d")
psi1 = sp.symbols("psi_1")
psi2 = n**2 - psi1                       # Eq. (26): psi1 + psi2 = n^2


def _gyro(N):
    """Coriolis matrix of Eq. (24): [[0, -2n], [2n, 0]] per satellite, q = [x1, y1, ...]."""
    C = sp.zeros(2 * N, 2 * N)
    for i in range(N):
        C[2 * i, 2 * i + 1] = -2 * n
        C[2 * i + 1, 2 * i] = 2 * n
    return C


def _stiffness(G, N):
    """Stiffness of Eq. (29)/(34): -3n^2 on x, -G on x and y, +Kp on x and y."""
    K = sp.zeros(2 * N, 2 * N)
    for i in range(N):
        for j in range(N):
            K[2 * i, 2 * j] = -G[i, j]
            K[2 * i + 1, 2 * j + 1] = -G[i, j]
        K[2 * i, 2 * i] += -3 * n**2 + Kp
        K[2 * i + 1, 2 * i + 1] += Kp
    return K


def _charpoly(G, N, damping=0):
    M = sp.eye(2 * N)
    C = _gyro(N) + damping * sp.eye(2 * N)
    K = _stiffness(G, N)
    det = (s**2 * M + s * C + K).det(method="berkowitz")
    return sp.Poly(sp.expand(det), s)


@pytest.fixture(scope="module")
def two_craft():
    # Eq. (24)/(29): coupling rows [psi1, -psi1], [-psi2, psi2] (Eq. 21, 25)
    G = sp.Matrix([[psi1, -psi1], [-psi2, psi2]])
    return _charpoly(G, 2)


@pytest.fixture(scope="module")
def three_craft():
    # Eq. (34) with equal masses and equal spacing d: z = d, 0, -d (Eq. 15), alpha12 =
    # alpha23 = m n^2 d, so every psi = alpha/(m d) = n^2.
    p = n**2
    G = sp.Matrix([[p, -p, 0], [-p, 2 * p, -p], [0, -p, p]])
    return _charpoly(G, 3)


def _coeffs(poly, degree):
    """Coefficients of s^degree ... s^0 as expanded sympy expressions."""
    return [sp.expand(poly.coeff_monomial(s**k)) for k in range(degree, -1, -1)]


def test_two_craft_independent_of_mass_ratio(two_craft):
    # Eq. (27)-(31): "This equation is independent of the mass ratio" (no psi1 left).
    assert all(psi1 not in c.free_symbols for c in _coeffs(two_craft, 8))


def test_eq27(two_craft):
    # Eq. (27): s^8 + 3 n^4 s^4 + 4 n^6 s^2 (Kp = 0)
    ref = sp.Poly(s**8 + 3 * n**4 * s**4 + 4 * n**6 * s**2, s)
    assert sp.expand(two_craft.as_expr().subs(Kp, 0) - ref.as_expr()) == 0
    # the roots quoted after Eq. (27): 0, 0, +-n i, (+-1.12 +- 0.87 i) n
    roots = sp.Poly(ref.as_expr().subs(n, 1), s).nroots(n=15)
    quoted = [0, 0, 1j, -1j, 1.12 + 0.87j, 1.12 - 0.87j, -1.12 + 0.87j, -1.12 - 0.87j]
    got = sorted((complex(r) for r in roots), key=lambda z: (round(z.real, 2), round(z.imag, 2)))
    want = sorted(quoted, key=lambda z: (round(z.real, 2), round(z.imag, 2)))
    # the paper prints two decimals: |error| <= 0.005 per part
    np.testing.assert_allclose(np.array(got), np.array(want, dtype=complex), atol=0.006)


def test_eq30_eq31(two_craft):
    # Eq. (30)-(31) typed from the paper.
    ref = [1, 0, 4 * Kp, 0, 6 * Kp**2 - 8 * n**2 * Kp + 3 * n**4, 0,
           4 * Kp**3 - 16 * n**2 * Kp**2 + 6 * n**4 * Kp + 4 * n**6, 0,
           Kp**4 - 8 * n**2 * Kp**3 + 19 * n**4 * Kp**2 - 12 * n**6 * Kp]
    for k, (got, want) in enumerate(zip(_coeffs(two_craft, 8), ref)):
        assert sp.expand(got - want) == 0, f"coefficient of s^{8 - k}"


def test_eq35_eq36(three_craft):
    # Eq. (35)-(36) typed from the paper; all coefficients match the derived ones.
    ref = [1, 0, 6 * Kp - 5 * n**2, 0,
           15 * Kp**2 - 37 * n**2 * Kp + 21 * n**4, 0,
           20 * Kp**3 - 98 * n**2 * Kp**2 + 124 * n**4 * Kp - 11 * n**6, 0,
           15 * Kp**4 - 122 * n**2 * Kp**3 + 294 * n**4 * Kp**2 - 205 * n**6 * Kp + 34 * n**8, 0,
           6 * Kp**5 - 73 * n**2 * Kp**4 + 300 * n**4 * Kp**3 - 457 * n**6 * Kp**2
           + 132 * n**8 * Kp + 72 * n**10, 0,
           Kp**6 - 17 * n**2 * Kp**5 + 109 * n**4 * Kp**4 - 327 * n**6 * Kp**3
           + 450 * n**8 * Kp**2 - 216 * n**10 * Kp]
    for k, (got, want) in enumerate(zip(_coeffs(three_craft, 12), ref)):
        assert sp.expand(got - want) == 0, f"coefficient of s^{12 - k}"


def test_eq36_constant_term_roots(three_craft):
    # a0 factors as Kp (Kp - n^2)(Kp - 3n^2)^2 (Kp - 4n^2)(Kp - 6n^2): its largest root
    # 6 n^2 is the threshold of Eq. (37).
    a0 = sp.factor(three_craft.coeff_monomial(1))
    ref = Kp * (Kp - n**2) * (Kp - 3 * n**2) ** 2 * (Kp - 4 * n**2) * (Kp - 6 * n**2)
    assert sp.expand(a0 - ref) == 0


def test_block_polynomial_with_damping():
    # With a rate term kd on x and y the two-craft determinant equals the product of
    # the modal blocks lambda = 0 and lambda = n^2 (psi1 + psi2), each
    # s^4 + 2kd s^3 + (kd^2 + 2k + n^2) s^2 + kd (2k - 3n^2) s + k (k - 3n^2), k = Kp - lambda.
    G = sp.Matrix([[psi1, -psi1], [-psi2, psi2]])
    det = _charpoly(G, 2, damping=kd).as_expr()

    def block(lam):
        k = Kp - lam
        return s**4 + 2 * kd * s**3 + (kd**2 + 2 * k + n**2) * s**2 + kd * (2 * k - 3 * n**2) * s \
            + k * (k - 3 * n**2)

    assert sp.expand(det - block(0) * block(n**2)) == 0


# --------------------------------------------------- numbers: momex_opt and numpy.poly
def _numeric(poly, K, degree, kd_n=0.0):
    """Coefficients (highest power first) at n = 1, Kp = K n^2, kd = kd_n n: these are
    the SI coefficients of s^(degree-j) divided by n^j."""
    return np.array([float(c.subs({n: 1, Kp: K, kd: kd_n})) for c in _coeffs(poly, degree)])


@pytest.mark.parametrize("K", [0.0, 2.5, 4.01, 7.0])
def test_two_craft_numbers(two_craft, paper_pair, K):
    n_val = paper_pair.n
    ref = _numeric(two_craft, K, 8)
    scale = np.abs(ref).max()
    got = mx.characteristic_polynomial(paper_pair, K * n_val**2) / n_val ** np.arange(9)
    # eigenvalue-product form vs exact rationals: round-off ~1e-15 of the largest term
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * scale)
    A, _ = mx.inplane_matrices(paper_pair, K * n_val**2)
    # numpy.poly goes through eigenvalues. At K = 0 the double zero (Hill drift) is a
    # Jordan block whose computed roots are +-1e-8, but that pair's sum and product,
    # which is all the coefficients see, are O(eps): measured error ~3e-15 of the
    # largest coefficient here, so 1e-12 leaves ample margin.
    np.testing.assert_allclose(np.poly(nondim(A, n_val)).real, ref, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("K", [0.0, 3.5, 6.01, 9.0])
def test_three_craft_numbers(three_craft, three_equal, K):
    n_val = three_equal.n
    ref = _numeric(three_craft, K, 12)
    scale = np.abs(ref).max()
    got = mx.characteristic_polynomial(three_equal, K * n_val**2) / n_val ** np.arange(13)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * scale)
    A, _ = mx.inplane_matrices(three_equal, K * n_val**2)
    # measured ~1e-14 of the largest coefficient (a 12x12 eigenproblem)
    np.testing.assert_allclose(np.poly(nondim(A, n_val)).real, ref, rtol=0, atol=1e-12 * scale)


def test_three_craft_unequal_spacing_symbolic(leo):
    # Eq. (34) for equal masses, gaps 1 and 2 (Eq. 18: z = 4/3, 1/3, -5/3): psi rows
    # 4/3 and 5/6 n^2 (exact rationals). The derived polynomial at n = 1 is compared
    # with momex_opt's, including a rate term kd = 0.4 n.
    a, b = sp.Rational(4, 3) * n**2, sp.Rational(5, 6) * n**2
    G = sp.Matrix([[a, -a, 0], [-a, a + b, -b], [0, -b, b]])
    poly = _charpoly(G, 3, damping=kd)
    eq = mx.chain_equilibrium([100.0] * 3, [3.0, 6.0], leo)
    n_val = leo.n
    for K, kdn in ((6.01, 0.4), (19 / 3, 0.0), (8.0, 1.5)):
        ref = _numeric(poly, K, 12, kdn)
        got = mx.characteristic_polynomial(eq, K * n_val**2, kdn * n_val) / n_val ** np.arange(13)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    # and the constant term vanishes at Kp = 19/3 n^2 = 3n^2 + 10/3 n^2 (critical gain)
    a0 = poly.coeff_monomial(1).subs({n: 1, kd: 0})
    assert sp.simplify(a0.subs(Kp, sp.Rational(19, 3))) == 0
