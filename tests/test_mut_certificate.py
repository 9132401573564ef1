"""momex_opt.certify.certificate: what the mutation run of issue 13 found unpinned.

References are typed here or derived in the test: the documented text of
``Certificate.summary`` / ``repr`` built from the fields with the format each line
states, closed-form forgeries (``A = J`` a rotation, ``P`` a multiple of I plus a
typed perturbation) whose residual eigenvalues are written out, and plain numpy on
the stored matrices.
"""

import numpy as np
import pytest

from momex_opt.certify import Certificate, CertificateError
from momex_opt.certify.certificate import _check_lmi_normwise, _check_lmi_scaled, check_lmi


def _bare(kind="exponential", form="dense", **kw):
    """A certificate object (never verified: summary and repr read the fields only)."""
    base = dict(kind=kind, form=form, decay_rate=2.5e-3 if kind == "exponential" else 0.0,
                P=np.eye(3), K=np.zeros((1, 3)), solver="CLARABEL", solve_time=0.1234,
                spectral_abscissa=-3.25e-3)
    base.update(kw)
    return Certificate(**base)


MARGINS = {"min_eig_P": 0.5, "max_eig_residual": -0.25, "tol_residual": 1e-13, "cond_P": 4.0}


def test_summary_of_an_exponential_certificate_with_its_mean_motion():
    n = 1.1e-3
    c = _bare(problem={"mean_motion_rad_s": n}, margins=dict(MARGINS))
    want = ["exponential certificate (dense, 3 states): decay rate 0.0025 1/s = "
            f"{2.5e-3 / n:.6g} n",
            "spectral abscissa -0.00325 1/s",
            "status optimal; solver CLARABEL, 0.123 s (informational)",
            "min eig P 5.000e-01, max eig residual -2.500e-01 (tol 1.0e-13), cond P 4"]
    assert c.summary() == "\n".join(want)
    assert str(c) == c.summary()
    assert repr(c) == ("<Certificate exponential dense nstates=3 decay_rate=0.0025 1/s "
                       "status=optimal>")


@pytest.mark.parametrize("problem", [None, {}, {"mean_motion_rad_s": 0.0},
                                     {"mean_motion_rad_s": -1e-3},
                                     {"mean_motion_rad_s": "1e-3"},
                                     {"mean_motion_rad_s": True}, "eq45"])
def test_summary_names_the_rate_in_n_only_for_a_positive_number(problem):
    c = _bare(problem=problem)
    assert c.summary().splitlines()[0] == ("exponential certificate (dense, 3 states): "
                                           "decay rate 0.0025 1/s")


def test_summary_rate_in_n_below_and_above_one():
    # n = 0.5 and n = 2 rad/s (unphysical, any positive number is shown)
    for n in (0.5, 2.0):
        c = _bare(problem={"mean_motion_rad_s": n})
        assert c.summary().splitlines()[0].endswith(f"1/s = {2.5e-3 / n:.6g} n")


def test_summary_without_margins_abscissa_or_time():
    c = _bare(spectral_abscissa=None, solve_time=None, solver=None, status="infeasible",
              margins={})
    assert c.summary() == ("exponential certificate (dense, 3 states): decay rate 0.0025 1/s\n"
                           "spectral abscissa: not recorded\n"
                           "status infeasible; solver None (informational)")
    # margins missing one of the four keys: no margin line
    for drop in MARGINS:
        mg = {k: v for k, v in MARGINS.items() if k != drop}
        assert len(_bare(margins=mg).summary().splitlines()) == 3


@pytest.mark.parametrize("g, first", [
    (None, "no decay rate; V(t) <= V(0) exp(g t), g below"),
    (1e-14, "no decay rate; V(t) <= V(0) exp(g t), g below"),
    (0.0, "Lyapunov (marginal) stability: V' <= 0, no decay rate")])
def test_summary_of_a_lyapunov_certificate(g, first):
    mg = dict(MARGINS)
    if g is not None:
        mg["growth_bound"] = g
    c = _bare(kind="lyapunov", form="modal", P=np.tile(np.eye(4), (2, 1, 1)),
              K=np.zeros((2, 4)), modal={"masses": [1.0, 2.0]}, margins=mg,
              problem={"mean_motion_rad_s": 1e-3})
    lines = c.summary().splitlines()
    assert lines[0] == f"lyapunov certificate (modal, 8 states): {first}"
    assert lines[3] == ("min eig P 5.000e-01, max eig residual -2.500e-01 (tol 1.0e-13), "
                        "cond P 4")
    if g is None:
        assert len(lines) == 4
    else:
        assert lines[4] == (f"growth bound g = {g:.3e} 1/s (V(t) <= V(0) e^(g t), residual "
                            f"plus its rounding bound): bounded motion only over times "
                            f"t << 1/g")
    assert repr(c) == "<Certificate lyapunov modal nstates=8 decay_rate=0 1/s status=optimal>"


# ------------------------------------------------------------ the dense form's helpers
def _dense_bare(P=((2, 0), (0, 1)), A=((0, 1), (-2, -3)), B=((0,), (1,)), K=((-1, -1),)):
    return Certificate(kind="exponential", form="dense", decay_rate=0.1, P=P, K=K,
                       models=[{"A": A, "B": B}])


def test_dense_P_and_closed_loops_of_integer_lists_are_float_arrays():
    # an in-memory certificate made from plain int lists: both return float64 arrays
    c = _dense_bare()
    P = c.dense_P()
    assert isinstance(P, np.ndarray) and P.dtype == np.float64
    np.testing.assert_array_equal(P, [[2.0, 0.0], [0.0, 1.0]])
    (Acl,) = c.closed_loops()
    assert Acl.dtype == np.float64
    # A + B K written out: [[0, 1], [-2 - 1, -3 - 1]]
    np.testing.assert_array_equal(Acl, [[0.0, 1.0], [-3.0, -4.0]])


def test_closed_loops_is_for_the_dense_form_only():
    c = _bare(kind="lyapunov", form="modal", P=np.tile(np.eye(4), (2, 1, 1)),
              K=np.zeros((2, 4)), modal={"masses": [1.0, 2.0]})
    with pytest.raises(CertificateError) as err:
        c.closed_loops()
    assert str(err.value) == "closed_loops() is for the dense form; see dense_P()"


# ------------------------------------------------------------ the componentwise test
EPS = np.finfo(float).eps
LIMIT = 1e300


def _gam(k):
    return k * EPS / (1 - k * EPS)


def _p2(x):
    """2^-round(log2 x), the exact power-of-two scaling the docstring states."""
    return 2.0 ** -np.round(np.log2(x))


def _ref_scaled(P, As, s, Aerr):
    """The componentwise test as the docstring of _check_lmi_scaled states it, written out
    with plain numpy: returns (margins, per-vertex (lam, tr))."""
    m = P.shape[0]
    Pn = P * _p2(np.linalg.norm(P))
    g = np.sqrt(_p2(np.diag(Pn)))                 # 2^-round(0.5 log2 diag P) for these P
    g = 2.0 ** -np.round(0.5 * np.log2(np.diag(Pn)))
    Ps = Pn * np.outer(g, g)
    evp = np.linalg.eigvalsh(Ps)
    tol_p = 16 * m * EPS * np.linalg.norm(Ps)
    out = []
    for A, Ae in zip(As, Aerr):
        R = A.T @ Pn + Pn @ A + 2 * s * Pn
        R = 0.5 * (R + R.T)
        aP, aA = np.abs(Pn), np.abs(A)
        E = _gam(m + 3) * (aA.T @ aP + aP @ aA + 2 * abs(s) * aP) \
            + (1 + _gam(m + 3)) * (Ae.T @ aP + aP @ Ae)
        h = 2.0 ** -np.round(0.5 * np.log2(-np.diag(R)))
        Rs, Es = R * np.outer(h, h), E * np.outer(h, h)
        lam = np.linalg.eigvalsh(Rs)[-1]
        tr = np.linalg.norm(Es) + 16 * m * EPS * np.linalg.norm(Rs)
        out.append((lam, tr))
    k = int(np.argmin([-lam - tr for lam, tr in out]))
    lam, tr = out[k]
    return ({"min_eig_P": evp[0], "max_eig_P": evp[-1], "cond_P": evp[-1] / evp[0],
             "max_eig_residual": lam, "tol_P": tol_p, "tol_residual": tr,
             "residual_margin": -lam - tr, "growth_bound_nd": 0.0,
             "test": "componentwise, diagonally scaled"}, out)


def _multiscale():
    """Two 3-state vertices with time scales 1e12, 1 and 1e-2 (nondimensional) and one
    P for both (the Lyapunov solution of the first at rate s, scipy)."""
    import scipy.linalg
    A1 = np.array([[-1e12, 1e3, 0.0], [0.0, -1.0, 0.1], [0.0, 0.0, -1e-2]])
    A2 = A1.copy()
    A2[0, 1], A2[1, 2] = 1.1e3, 0.12          # the second vertex is the worse one
    s = 1e-3
    P = scipy.linalg.solve_continuous_lyapunov((A1 + s * np.eye(3)).T,
                                               -np.diag([1e12, 1.0, 1e-2]))
    P = 0.5 * (P + P.T)
    Aerr = [_gam(5) * np.abs(A) for A in (A1, A2)]
    return P, [A1, A2], s, Aerr


@pytest.mark.parametrize("worse_first", [False, True])
def test_componentwise_test_margins_are_the_documented_ones(worse_first):
    P, As, s, Aerr = _multiscale()
    if worse_first:
        As, Aerr = As[::-1], Aerr[::-1]
    got = _check_lmi_scaled(P, As, s, Aerr)
    want, per = _ref_scaled(P, As, s, Aerr)
    # the vertex with the smaller margin is the one reported, wherever it stands
    w, b = (0, 1) if worse_first else (1, 0)
    assert -per[w][0] - per[w][1] < -per[b][0] - per[b][1] and per[w][0] < -per[w][1]
    assert got["max_eig_residual"] == pytest.approx(per[w][0], rel=1e-9)
    # residual_margin = -max_eig_residual - tol_residual, as stated
    assert got["residual_margin"] == -got["max_eig_residual"] - got["tol_residual"]
    assert set(got) == set(want)
    assert got.pop("test") == want.pop("test")
    for key, v in want.items():
        assert got[key] == pytest.approx(v, rel=1e-9, abs=1e-300), key
    # the normwise test refuses this P (||A|| ||P|| is far above the margin), the
    # componentwise one proves it: check_lmi falls back to it for kind exponential
    with pytest.raises(CertificateError, match="vertex 0: LMI residual") as err:
        check_lmi(P, As, s, "exponential")
    first = str(err.value)
    back = check_lmi(P, As, s, "exponential", Aerr=Aerr)
    assert back["test"] == "componentwise, diagonally scaled"
    assert back["residual_margin"] == pytest.approx(want["residual_margin"], rel=1e-9)
    # a Lyapunov claim, or no entrywise bound: no fallback, the normwise refusal stands
    with pytest.raises(CertificateError) as err:
        check_lmi(P, As, s, "exponential", Aerr=None)
    assert str(err.value) == first
    # both tests failing: both reasons, in order (a rate above the slow mode's 1e-2)
    with pytest.raises(CertificateError) as err:
        check_lmi(P, As, 0.02, "exponential", Aerr=Aerr)
    with pytest.raises(CertificateError) as e1:
        check_lmi(P, As, 0.02, "exponential")
    with pytest.raises(CertificateError) as e2:
        _check_lmi_scaled(P, As, 0.02, Aerr)
    assert str(err.value) == f"{e1.value}; componentwise scaled test: {e2.value}"


def test_componentwise_test_refuses_a_zero_or_negative_diagonal():
    for d in (0.0, -1.0):
        P = np.diag([1.0, d, 1.0])
        with pytest.raises(CertificateError) as err:
            _check_lmi_scaled(P, [-np.eye(3)], 0.1, [np.zeros((3, 3))])
        assert str(err.value) == "P has a diagonal entry <= 0: not positive definite"


def test_componentwise_test_refuses_an_indefinite_P_with_a_positive_diagonal():
    # P = [[1, 2], [2, 1]]: ||P||_F = sqrt 10 -> P / 4, diag 1/4 -> scaled back by 2: Ps = P,
    # eigenvalues -1 and 3, tolerance 16 m eps ||Ps||_F = 32 eps sqrt(10)
    P = np.array([[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(CertificateError) as err:
        _check_lmi_scaled(P, [-np.eye(2)], 0.1, [np.zeros((2, 2))])
    tol = 32 * EPS * np.sqrt(10.0)
    assert str(err.value) == (f"P (diagonally scaled) is not positive definite: min eig "
                              f"{-1.0:.3e} <= {tol:.3e}")


def test_componentwise_test_refuses_a_residual_diagonal_entry_of_either_sign():
    # vertex 1: A = diag(1, -1), P = I: R = diag(2 + 2 s, -2 + 2 s), a positive diagonal
    good, bad = -np.eye(2), np.diag([1.0, -1.0])
    with pytest.raises(CertificateError) as err:
        _check_lmi_scaled(np.eye(2), [good, bad], 0.1, [np.zeros((2, 2))] * 2)
    assert str(err.value) == ("vertex 1: the residual has a diagonal entry >= 0 (within its "
                              "rounding bound)")
    # a negative diagonal entry within its rounding bound E is refused too: A = diag(-1, -1)
    # with Aerr = 2 |A|: diag E = (1 + gamma) 4 > -diag R = 2 - 2 s
    with pytest.raises(CertificateError, match="vertex 0: the residual has a diagonal"):
        _check_lmi_scaled(np.eye(2), [good], 0.1, [2 * np.abs(good)])


def test_componentwise_test_refuses_an_indefinite_residual_by_its_scaled_eigenvalue():
    # A = [[-1, 3], [3, -1]], P = I: R = 2 A + 2 s I, negative diagonal, eigenvalues
    # -2 + 2 s +- 6: the largest 4 + 2 s > 0
    A = np.array([[-1.0, 3.0], [3.0, -1.0]])
    s = 0.25
    Ae = _gam(5) * np.abs(A)
    _, ((lam, tr),) = _ref_scaled(np.eye(2), [A], s, [Ae])
    # P = I is normalized to I / 2 (log2 ||I||_F = 0.5 + 1 ulp rounds to 1), so R is
    # halved; -diag R = 1 - s = 0.75, h = 2^-round(0.5 log2 0.75) = 1: Rs = R
    assert lam == pytest.approx((4 + 2 * s) / 2, rel=1e-14)
    with pytest.raises(CertificateError) as err:
        _check_lmi_scaled(np.eye(2), [-np.eye(2), A], s, [np.zeros((2, 2)), Ae])
    assert str(err.value) == (f"vertex 1: diagonally scaled residual max eig {lam:.3e} >= "
                              f"-{tr:.3e} (componentwise rounding bound)")


@pytest.mark.parametrize("a, s, k", [(3e300, 0.1, 1), (1.0, 3e300, 0)])
def test_componentwise_test_refuses_overflowing_entries_by_vertex(a, s, k):
    # a large rate overflows at the first vertex already (max|A| = 1 there too)
    # m (max|A| + |s|) max|P| with P = I normalized to I / 2 (as above): (a + s) > 1e300
    A = np.array([[-a, 0.0], [0.0, -1.0]])
    with pytest.raises(CertificateError) as err:
        _check_lmi_scaled(np.eye(2), [-np.eye(2), A], s, [np.zeros((2, 2))] * 2)
    top = 2 * (max(a, 1.0) + s) * 0.5
    assert str(err.value) == (f"closed loop {k}: entries too large: m (max|A| + |sigma t0|) "
                              f"max|P| = {top:.3e} > {LIMIT:g} (nondimensional, P normalized):"
                              f" the residual and its tolerances would overflow, refused")


# ------------------------------------------------------------ verify_file's limits
def _small_files(tmp_path):
    """A dense certificate of x' = A x (2 states, 1 input, one vertex) and a modal one of
    a two-craft pair, saved; both cheap to issue (no conic solver)."""
    import momex_opt as mx
    from momex_opt.certify import certify_model
    from momex_opt.certify.modal import pd_modal_certificate
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])          # eigenvalues -1, -2
    dense = certify_model(A, np.array([[0.0], [1.0]]), np.zeros((1, 2)),
                          solver="BARTELS_STEWART")
    eq = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0],
                                             mx.Orbit(radius=6800e3))
    modal = pd_modal_certificate(eq, 1.5 * mx.critical_gain(eq), eq.n)
    return dense.save(tmp_path / "dense.json"), modal.save(tmp_path / "modal.json")


def test_verify_file_passes_each_limit_to_load_and_verify(tmp_path):
    from momex_opt.certify import verify_file
    fd, fm = _small_files(tmp_path)
    # each limit at the file's own size passes, one below is refused by its own message
    ok = verify_file(fd, max_bytes=fd.stat().st_size, max_dense_states=2, max_modal_sats=0,
                     max_vertices=1, max_vertex_entries=6)
    assert ok.form == "dense" and ok.margins["residual_margin"] > 0
    size = fd.stat().st_size
    for kw, msg in (
            ({"max_bytes": size - 1},
             f"{fd}: {size} bytes, above the limit of {size - 1} (raise max_bytes to read it)"),
            ({"max_dense_states": 1},
             "P has 2 states: above the limit of 1 dense states (raise max_dense_states to "
             "check it)"),
            ({"max_vertices": 0},
             "models has 1 vertices: above the limit of 0 (raise max_vertices to check it)"),
            ({"max_vertex_entries": 5},
             "models: 1 vertices of 2 states and 1 inputs are 6 entries of A and B, above "
             "the limit of 5 (raise max_vertex_entries to check them)")):
        with pytest.raises(CertificateError) as err:
            verify_file(fd, **kw)
        assert str(err.value) == msg, kw
    okm = verify_file(fm, max_modal_sats=2, max_dense_states=1, max_vertices=0,
                      max_vertex_entries=0)
    assert okm.form == "modal" and okm.margins["residual_margin"] > 0
    with pytest.raises(CertificateError) as err:
        verify_file(fm, max_modal_sats=1)
    assert str(err.value) == ("modal.masses has 2 satellites: above the limit of 1 (raise "
                              "max_modal_sats to check it)")


def test_componentwise_test_refuses_a_tiny_entry_of_the_scaled_P():
    # P = [[1, t], [t, 1]], t = 2^-950: normalized to P / 2, unit-order diagonal (g = 1),
    # so the scaled P keeps the entry 2^-951, below 2^-900
    t = 2.0 ** -950
    P = np.array([[1.0, t], [t, 1.0]])
    with pytest.raises(CertificateError) as err:
        _check_lmi_scaled(P, [-np.eye(2)], 0.1, [np.zeros((2, 2))])
    assert str(err.value) == ("P (diagonally scaled) has entries below 2^-900 in magnitude "
                              "(after normalization): rounding there is not relative, refused")


def test_componentwise_test_refuses_a_zero_residual_diagonal():
    # A = 0, s = 0: R = 0 and E = 0, so -diag R - diag E = 0 exactly: not > 0
    with pytest.raises(CertificateError) as err:
        _check_lmi_scaled(np.eye(2), [np.zeros((2, 2))], 0.0, [np.zeros((2, 2))])
    assert str(err.value) == ("vertex 0: the residual has a diagonal entry >= 0 (within its "
                              "rounding bound)")


def test_componentwise_test_refuses_a_residual_inside_its_bound():
    # A = -I, P = I (-> I / 2), s = 0, Aerr = 0.8 I: R = -I, E = (1 + g) 0.8 I + g I, h = 1;
    # max eig -1 while the bound ||E||_F = sqrt(2) (0.8 + ...) > 1: -1 < -tr fails
    Ae = 0.8 * np.eye(2)
    _, ((lam, tr),) = _ref_scaled(np.eye(2), [-np.eye(2)], 0.0, [Ae])
    assert lam == -1.0 and 1.0 < tr < 1.2
    with pytest.raises(CertificateError) as err:
        _check_lmi_scaled(np.eye(2), [-np.eye(2)], 0.0, [Ae])
    assert str(err.value) == (f"vertex 0: diagonally scaled residual max eig {lam:.3e} >= "
                              f"-{tr:.3e} (componentwise rounding bound)")


def test_componentwise_test_refuses_a_bound_that_overflows():
    # an entrywise bound Aerr of 1.5e308 off the diagonal (P = I: it stays off the
    # diagonal of E, which is 0) and A = -I / 1000: h = 2^-round(0.5 log2 1e-3) = 32
    # multiplies it by 1024, to inf. (verify() runs under errstate(over="ignore"))
    Ae = np.array([[0.0, 1.5e308], [0.0, 0.0]])
    with np.errstate(over="ignore", invalid="ignore"):
        with pytest.raises(CertificateError) as err:
            _check_lmi_scaled(np.eye(2), [-1e-3 * np.eye(2)], 0.0, [Ae])
    assert str(err.value) == ("vertex 0: the scaled residual or its bound is not finite "
                              "(overflow), refused")


# ------------------------------------------------------------ the normwise test
#: LYAPUNOV_RTOL of the module docstring, typed here
LYAP_RTOL = 1e-7


def _ref_normwise(P, As, s, kind, Abounds=None):
    """The normwise test as the module docstring states it (plain numpy): margins."""
    m = P.shape[0]
    Pn = P * _p2(np.linalg.norm(P))
    evp = np.linalg.eigvalsh(Pn)
    nP = np.linalg.norm(Pn)
    tol_p = 16 * m * EPS * nP
    rows = []
    for k, A in enumerate(As):
        R = A.T @ Pn + Pn @ A + 2 * s * Pn
        lam = np.linalg.eigvalsh(0.5 * (R + R.T))[-1]
        tr = 16 * m * EPS * (2 * np.linalg.norm(A) + 2 * abs(s)) * nP
        if Abounds is not None:
            tr += 2 * evp[-1] * Abounds[k]
        tl = LYAP_RTOL * np.linalg.norm(A, 2) * evp[-1]
        rows.append((lam, tr, tl))
    k = int(np.argmax([lam + tr for lam, tr, _ in rows]))
    lam, tr, tl = rows[k]
    expo = kind == "exponential"
    return {"min_eig_P": evp[0], "max_eig_P": evp[-1], "cond_P": evp[-1] / evp[0],
            "max_eig_residual": lam, "tol_P": tol_p, "tol_residual": tr if expo else tl,
            "residual_margin": -lam - tr if expo else tl - lam,
            "growth_bound_nd": 0.0 if expo else max(lam + tr, 0.0) / (evp[0] - tol_p)}, rows


def _check_margins(got, want):
    assert set(got) == set(want)
    for key, v in want.items():
        assert got[key] == pytest.approx(v, rel=1e-9, abs=1e-300), key


J2 = np.array([[0.0, 1.0], [-1.0, 0.0]])


@pytest.mark.parametrize("worse_first", [False, True])
@pytest.mark.parametrize("bounds", [None, [1e-3, 2e-3]])
def test_normwise_exponential_margins_are_the_documented_ones(worse_first, bounds):
    # P = diag(1, 2) (-> / 2: ||P||_F = sqrt 5), A1 = -I + J, A2 = -0.5 I: the second
    # vertex has the larger residual eigenvalue at s = 0.25
    P = np.diag([1.0, 2.0])
    As = [-np.eye(2) + J2, -0.5 * np.eye(2)]
    if worse_first:
        As = As[::-1]
    got = _check_lmi_normwise(P, As, 0.25, "exponential", bounds)
    want, rows = _ref_normwise(P, As, 0.25, "exponential", bounds)
    w = 0 if worse_first else 1
    assert want["max_eig_residual"] == rows[w][0]
    _check_margins(got, want)
    assert got["residual_margin"] == -got["max_eig_residual"] - got["tol_residual"]
    assert check_lmi(P, As, 0.25, "exponential", bounds) == got


def test_normwise_lyapunov_margins_and_growth_bound():
    # A = J, P = I + d diag(1, -1): residual eigenvalues +-d (on P / 2), tolerance
    # 1e-7 ||J||_2 ||P / 2||_2 = 1e-7 (1 + d) / 2
    d = 0.4 * LYAP_RTOL
    P = np.eye(2) + d * np.diag([1.0, -1.0])
    got = _check_lmi_normwise(P, [J2], 0.0, "lyapunov", None)
    want, ((lam, tr, tl),) = _ref_normwise(P, [J2], 0.0, "lyapunov")
    assert lam == pytest.approx(d, rel=1e-6) and tl == pytest.approx(LYAP_RTOL * (1 + d) / 2)
    _check_margins(got, want)
    assert got["residual_margin"] == got["tol_residual"] - got["max_eig_residual"]
    # V(t) <= V(0) exp(g t), g = (d + tr) / (min eig P - tol_P), here ~ 2 d / (1 - d)
    assert got["growth_bound_nd"] == pytest.approx(2 * d / (1 - d), rel=1e-6)
    # a zero residual gives g = the rounding bound only
    z = _check_lmi_normwise(np.eye(2), [J2], 0.0, "lyapunov", None)
    assert z["max_eig_residual"] == 0.0
    assert z["growth_bound_nd"] == pytest.approx(
        32 * EPS * 2 * np.sqrt(2) * (np.sqrt(2) / 2) / (0.5 - 32 * EPS * np.sqrt(2) / 2),
        rel=1e-12)


def test_normwise_refusals_by_their_own_messages():
    # P indefinite: P = diag(1, -1) (-> / 2), min eig -0.5
    with pytest.raises(CertificateError) as err:
        _check_lmi_normwise(np.diag([1.0, -1.0]), [-np.eye(2)], 0.1, "exponential", None)
    tol = 32 * EPS * (np.sqrt(2) / 2)
    assert str(err.value) == (f"P is not positive definite: min eig {-0.5:.3e} <= {tol:.3e} "
                              f"(16 m eps ||P||_F, nondimensional)")
    # exponential, vertex 1 not decaying at s: A = -0.1 I, s = 0.25 -> R = 0.15 I / ...
    As = [-np.eye(2), -0.1 * np.eye(2)]
    _, rows = _ref_normwise(np.eye(2), As, 0.25, "exponential")
    lam, tr, _ = rows[1]
    with pytest.raises(CertificateError) as err:
        _check_lmi_normwise(np.eye(2), As, 0.25, "exponential", None)
    assert str(err.value) == (f"vertex 1: LMI residual A^T P + P A + 2 sigma P is not negative "
                              f"definite: max eig {lam:.3e} >= -{tr:.3e} (rounding bound, "
                              f"nondimensional)")
    # Lyapunov, vertex 1 above the tolerance: A = J, P = I + 3e-7 diag(1, -1)
    P = np.eye(2) + 3 * LYAP_RTOL * np.diag([1.0, -1.0])
    _, rows = _ref_normwise(P, [-np.eye(2), J2], 0.0, "lyapunov")
    lam, _, tl = rows[1]
    with pytest.raises(CertificateError) as err:
        _check_lmi_normwise(P, [-np.eye(2), J2], 0.0, "lyapunov", None)
    assert str(err.value) == (f"vertex 1: Lyapunov residual A^T P + P A has max eig {lam:.3e} "
                              f"> {tl:.3e} (= 1e-07 ||A||_2 ||P||_2, nondimensional)")
    # an exponential claim is not held to the Lyapunov tolerance, nor the reverse:
    # -0.1 I at s = 0 is a fine Lyapunov vertex
    assert _check_lmi_normwise(np.eye(2), As, 0.0, "lyapunov", None)["max_eig_residual"] < 0


def test_normwise_refuses_tiny_and_overflowing_entries():
    with pytest.raises(CertificateError) as err:
        _check_lmi_normwise(np.diag([1.0, 2.0 ** -950]), [-np.eye(2)], 0.1, "exponential",
                            None)
    assert str(err.value) == ("P has entries below 2^-900 in magnitude (after normalization): "
                              "rounding there is not relative, refused")
    A = -np.eye(2)
    A[0, 1] = 2.0 ** -950
    with pytest.raises(CertificateError) as err:
        _check_lmi_normwise(np.eye(2), [-np.eye(2), A], 0.1, "exponential", None)
    assert str(err.value) == ("closed loop 1 has entries below 2^-900 in magnitude (after "
                              "normalization): rounding there is not relative, refused")
    with pytest.raises(CertificateError) as err:
        _check_lmi_normwise(np.eye(2), [-np.eye(2), -3e300 * np.eye(2)], 0.1, "exponential",
                            None)
    assert str(err.value).startswith("closed loop 1: entries too large: m (max|A| + |sigma "
                                     f"t0|) max|P| = {2 * (3e300 + 0.1) * 0.5:.3e} > 1e+300")


# ------------------------------------------------------------ header and spectrum rules
def _claim(**kw):
    from types import SimpleNamespace
    base = dict(kind="exponential", decay_rate=0.5, status="optimal", success=True,
                spectral_abscissa=None)
    base.update(kw)
    return SimpleNamespace(**base)


def test_header_rules_one_at_a_time():
    from momex_opt.certify.certificate import _check_header
    _check_header(_claim())
    _check_header(_claim(decay_rate=1e-300))                 # any positive rate
    _check_header(_claim(kind="lyapunov", decay_rate=0.0))
    _check_header(_claim(kind="lyapunov", decay_rate=-0.0))
    for kw, msg in (
            ({"success": False},
             "status = 'optimal' (success=False): only an 'optimal' solve can be a certificate"),
            ({"status": "optimal_inaccurate"},
             "status = 'optimal_inaccurate' (success=True): only an 'optimal' solve can be a "
             "certificate"),
            ({"decay_rate": 0.0},
             "kind 'exponential' needs decay_rate > 0; a zero rate is a 'lyapunov' "
             "certificate"),
            ({"decay_rate": -1.0},
             "kind 'exponential' needs decay_rate > 0; a zero rate is a 'lyapunov' "
             "certificate"),
            ({"kind": "lyapunov", "decay_rate": 1e-3},
             "kind 'lyapunov' certifies no decay rate: decay_rate must be 0"),
            ({"kind": "lyapunov", "decay_rate": -1e-3},
             "kind 'lyapunov' certifies no decay rate: decay_rate must be 0")):
        with pytest.raises(CertificateError) as err:
            _check_header(_claim(**kw))
        assert str(err.value) == msg, kw


RHO = 2.0                      # spectral radius, 1/s
TOL = 1e-9 * RHO               # SPECTRUM_RTOL x spectral radius (module docstring)
GROWTH = 1e-3 * RHO            # GROWTH_RTOL x spectral radius


@pytest.mark.parametrize("f, ok", [(0.5, True), (0.9, True), (1.1, False), (2.0, False)])
def test_recorded_abscissa_within_tolerance_both_sides(f, ok):
    from momex_opt.certify.certificate import _check_spectrum
    alpha = -1.0
    for sign in (1.0, -1.0):
        sa = alpha + sign * f * TOL
        c = _claim(decay_rate=0.5, spectral_abscissa=sa)
        if ok:
            _check_spectrum(c, {"growth_bound": 0.0}, alpha, RHO)
        else:
            with pytest.raises(CertificateError) as err:
                _check_spectrum(c, {"growth_bound": 0.0}, alpha, RHO)
            assert str(err.value) == (f"spectral_abscissa = {sa!r} 1/s: the closed loop's is "
                                      f"{alpha!r} 1/s (rule: within 1e-09 x spectral radius "
                                      f"{RHO:.3e} 1/s)")


@pytest.mark.parametrize("f, ok", [(-1.0, True), (0.9, True), (1.1, False), (2.0, False)])
def test_exponential_rate_against_the_abscissa_both_sides(f, ok):
    # alpha = -sigma + f tol: the rate may exceed -alpha by at most the tolerance
    from momex_opt.certify.certificate import _check_spectrum
    sigma = 1.0
    alpha = -sigma + f * TOL
    c = _claim(decay_rate=sigma)
    if ok:
        # an exponential claim is not held to the Lyapunov growth cap
        _check_spectrum(c, {"growth_bound": 10 * GROWTH}, alpha, RHO)
    else:
        with pytest.raises(CertificateError) as err:
            _check_spectrum(c, {"growth_bound": 0.0}, alpha, RHO)
        assert str(err.value) == (f"decay_rate = {sigma!r} 1/s exceeds -spectral abscissa "
                                  f"{-alpha!r} 1/s: no certificate can hold")


@pytest.mark.parametrize("f, ok", [(-1.0, True), (0.9, True), (1.1, False), (2.0, False)])
def test_lyapunov_abscissa_and_growth_bound_both_sides(f, ok):
    from momex_opt.certify.certificate import _check_spectrum
    c = _claim(kind="lyapunov", decay_rate=0.0)
    alpha = f * TOL
    g = abs(f) * GROWTH
    if ok:
        _check_spectrum(c, {"growth_bound": g}, alpha, RHO)
    else:
        with pytest.raises(CertificateError) as err:
            _check_spectrum(c, {"growth_bound": 0.0}, alpha, RHO)
        assert str(err.value) == (f"Lyapunov certificate, but the closed loop has an eigenvalue "
                                  f"with real part {alpha!r} 1/s > 1e-09 x spectral radius "
                                  f"{RHO:.3e} 1/s: it is not marginally stable")
        with pytest.raises(CertificateError) as err:
            _check_spectrum(c, {"growth_bound": g}, -1.0, RHO)
        assert str(err.value) == (f"Lyapunov certificate with growth bound g = {g:.3e} 1/s: "
                                  f"above 0.001 x spectral radius {RHO:.3e} 1/s, so it does "
                                  f"not show marginal stability (refused)")


def test_spectrum_refuses_non_finite_eigenvalues_and_margins():
    from momex_opt.certify.certificate import _check_spectrum
    c = _claim()
    for alpha, rho in ((np.inf, 1.0), (-1.0, np.inf), (np.nan, 1.0), (-1.0, np.nan)):
        with pytest.raises(CertificateError) as err:
            _check_spectrum(c, {"growth_bound": 0.0}, alpha, rho)
        assert str(err.value) == (f"the closed loop's eigenvalues overflow (spectral abscissa "
                                  f"{alpha!r}, spectral radius {rho!r} 1/s), refused")
    with pytest.raises(CertificateError) as err:
        _check_spectrum(c, {"growth_bound": 0.0, "tol_P": np.inf, "cond_P": np.nan,
                            "test": "x"}, -1.0, RHO)
    assert str(err.value) == ("non-finite margins ['cond_P', 'tol_P']: the numbers of the "
                              "certificate overflow the check, refused")
