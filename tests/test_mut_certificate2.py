"""The numeric guards of ``momex_opt.certify.certificate`` (issue 13, eighth pass).

``verify()`` rests on a few helpers whose whole point is behaviour at the edges of
floating point: norms that neither overflow nor underflow (exact power-of-two
prescaling), a normalization of P by an exact power of two, an overflow guard at a
stated limit, a symmetry test at a stated relative tolerance, a floor on tiny entries.
The certify suite exercises them only with well-scaled matrices, where a wrong exponent
sign or a loosened comparison changes nothing. References: ``math.hypot`` (a correctly
rounded Euclidean norm that cannot overflow), plain numpy on rescaled copies, and the
documented thresholds, each probed on both sides.
"""

import json
import math

import numpy as np
import pytest

from momex_opt.certify import CertificateError
from momex_opt.certify.certificate import (EPS, OVERFLOW_LIMIT, TINY, _finite_margins, _gamma,
                                           _no_tiny, _norm, _norms, _overflow_guard,
                                           _pow2_normalize, _sym_check)

RNG = np.random.default_rng(20261217)
X0 = RNG.normal(size=(4, 4))


# ------------------------------------------------------------------ norms
@pytest.mark.parametrize("e", [-1000, -600, 0, 600, 1000])
def test_norm_neither_overflows_nor_underflows(e):
    X = X0 * 2.0 ** e
    ref = math.hypot(*X.ravel())
    assert math.isfinite(ref) and ref > 0
    assert _norm(X) == pytest.approx(ref, rel=4 * EPS)
    # the spectral norm scales exactly with a power of two
    assert _norm(X, 2) == pytest.approx(np.linalg.norm(X0, 2) * 2.0 ** e, rel=8 * EPS)
    # the naive norm does fail there: the test is not vacuous
    if abs(e) >= 600:
        with np.errstate(over="ignore", under="ignore"):
            naive = np.sqrt(np.sum(X * X))
        assert naive == 0.0 or not math.isfinite(naive)


def test_norm_is_numpy_exactly_in_range_and_handles_edge_inputs():
    for X in (X0, X0[:1], 3.0 * X0 + 1.0):
        # prescaling by a power of two is exact: bit for bit numpy's norm
        assert _norm(X) == np.linalg.norm(X)
        assert _norm(X, 2) == np.linalg.norm(X, 2)
    assert _norm([[1, 2], [2, 1]]) == math.hypot(1, 2, 2, 1)    # lists of ints
    assert _norm(np.zeros((0, 3))) == 0.0
    assert _norm(np.zeros((2, 2))) == 0.0
    assert _norm(np.array([[1.0, np.inf]])) == math.inf
    assert math.isnan(_norm(np.array([[1.0, np.nan]])))
    # entries below 1: the prescale is up, not pinned at 1
    small = X0 * 2.0 ** -1000
    assert _norm(small) == pytest.approx(math.hypot(*small.ravel()), rel=4 * EPS)


def test_norms_of_a_stack_with_every_scale():
    scales = [2.0 ** 1000, 2.0 ** -1000, 0.0, 1.0, 0.5]
    S = np.stack([X0 * s for s in scales])
    got = _norms(S)
    assert got.shape == (len(scales),)
    for g, X in zip(got, S):
        assert g == pytest.approx(math.hypot(*X.ravel()), rel=4 * EPS, abs=0.0)
    # in range: bit for bit numpy's per-matrix norm (the prescale is an exact power of 2)
    R = RNG.normal(size=(50, 3, 3)) * RNG.uniform(0.1, 10.0, size=(50, 1, 1))
    np.testing.assert_array_equal(_norms(R), np.linalg.norm(R, axis=(1, 2)))


# ------------------------------------------------------------------ P normalization
@pytest.mark.parametrize("e", [-1000, -3, 0, 7, 1000])
def test_pow2_normalize_scales_by_an_exact_power_of_two(e):
    P = (X0 @ X0.T + np.eye(4)) * 2.0 ** e
    Q = _pow2_normalize(P)
    ratio = Q / P
    assert np.all(ratio == ratio.flat[0])
    m, k = np.frexp(ratio.flat[0])
    assert m == 0.5                                  # a power of two
    assert 2 ** -0.5 <= _norm(Q) <= 2 ** 0.5          # to norm ~1 (round of log2)


def test_pow2_normalize_accepts_the_smallest_normal_norm():
    t = np.finfo(float).tiny                      # 2^-1022: the norm is normal, accepted
    np.testing.assert_array_equal(_pow2_normalize(np.diag([t, 0.0])), np.diag([1.0, 0.0]))
    with pytest.raises(CertificateError, match="subnormal"):
        _pow2_normalize(np.diag([t * (1 - EPS), 0.0]))


@pytest.mark.parametrize("P", [np.zeros((2, 2)), np.array([[np.inf, 0], [0, 1.0]]),
                               np.array([[np.nan, 0], [0, 1.0]]), np.array([[5e-324, 0], [0, 0]])])
def test_pow2_normalize_refuses_zero_nonfinite_and_subnormal(P):
    with pytest.raises(CertificateError, match=r"^P is zero, subnormal or not finite$"):
        _pow2_normalize(P)


# ------------------------------------------------------------------ overflow guard
def test_overflow_guard_at_its_limit():
    A = np.diag([1.0, 0.0])                # m = 2, max|A| = 1
    P = np.diag([OVERFLOW_LIMIT / 4, 0.0])
    _overflow_guard("x", A, P, 1.0)        # 2 (1 + 1) L/4 = L: accepted (<=)
    _overflow_guard("x", A, 2 * P)         # 2 (1 + 0) L/2 = L: sigma defaults to 0
    with pytest.raises(CertificateError) as e:
        _overflow_guard("closed loop 3", A, np.nextafter(2 * P, np.inf))
    assert str(e.value).startswith("closed loop 3: entries too large: m (max|A| + |sigma t0|) "
                                   "max|P| = 1.000e+300 > 1e+300 (nondimensional")
    with pytest.raises(CertificateError):
        _overflow_guard("x", A, P, -1.0 - 1e-15)       # |sigma|
    # max|A| below 1 counts as itself (no floor at 1)
    _overflow_guard("x", 0.5 * A, 4 * P)   # 2 (0.5) L = L
    with pytest.raises(CertificateError):
        _overflow_guard("x", A, np.diag([np.nan, 0.0]))  # not <= : refused


# ------------------------------------------------------------------ symmetry, tiny entries
def test_sym_check_relative_tolerance_on_both_sides():
    for scale in (1.0, 2.0 ** 500, 2.0 ** -500):
        ok = np.array([[1.0, 1e-12 * (1 - 1e-6)], [0.0, 1.0]]) * scale
        np.testing.assert_array_equal(_sym_check("P", ok), 0.5 * (ok + ok.T))
        bad = np.array([[1.0, 1e-12 * (1 + 1e-6)], [0.0, 1.0]]) * scale
        with pytest.raises(CertificateError, match=r"^P is not symmetric \(max \|X - X\^T\| = "):
            _sym_check("P", bad)
    # all-tiny matrix: the tolerance's floor is the smallest normal number
    t = np.finfo(float).tiny
    with pytest.raises(CertificateError, match="not symmetric"):
        _sym_check("P", np.array([[0.0, 1e-11 * t], [0.0, 0.0]]))


@pytest.mark.parametrize("X, msg", [
    (np.zeros((2, 3)), r"^Q has shape \(2, 3\): must be square$"),
    (np.zeros((2, 2, 2)), r"^Q has shape \(2, 2, 2\): must be square$"),
    (np.zeros(3), r"^Q has shape \(3,\): must be square$"),
    (np.array([[1.0, np.nan], [np.nan, 1.0]]), r"^Q has non-finite entries$"),
    (np.array([[np.inf, 0.0], [0.0, 1.0]]), r"^Q has non-finite entries$"),
])
def test_sym_check_refusals(X, msg):
    with pytest.raises(CertificateError, match=msg):
        _sym_check("Q", X)


def test_no_tiny_floor_on_both_sides():
    _no_tiny("P", [[TINY, 0.0], [0.0, -TINY]])          # at the floor, and zero: accepted
    for v in (TINY * (1 - EPS), -TINY / 2, 5e-324):
        with pytest.raises(CertificateError, match=r"^P has entries below 2\^-900 in magnitude"):
            _no_tiny("P", [[1.0, v]])


def test_gamma_is_highams_bound():
    for k in (1, 3, 100, 10 ** 6):
        assert _gamma(k) == k * EPS / (1 - k * EPS)
    assert _gamma(2) > 2 * EPS


def test_finite_margins_names_every_bad_key_sorted():
    m = {"b": math.inf, "a": math.nan, "c": 1.0, "s": "text"}
    with pytest.raises(CertificateError) as e:
        _finite_margins(m)
    assert str(e.value).startswith("non-finite margins ['a', 'b']: ")
    ok = {"c": 1.0, "s": "text", "k": 3}
    assert _finite_margins(ok) is ok


def test_norms_of_subnormal_matrices_do_not_overflow():
    # the prescale of a subnormal matrix is 2^1074: as a factor it overflowed
    # (OverflowError from _norm, inf * 0 = nan from _norms)
    X = np.array([[5e-324, 0.0], [0.0, 1e-310]])
    assert _norm(X) == math.hypot(5e-324, 1e-310)
    np.testing.assert_array_equal(_norms(X[None]), [math.hypot(5e-324, 1e-310)])


# ------------------------------------------------------------------ the normwise LMI test
# Diagonal P and closed loops: every eigenvalue is a diagonal entry, exact in binary
# (P's Frobenius norm is 1.097, so the power-of-two normalization leaves it as is).
P3 = np.diag([0.5, 0.625, 0.75])
NP3 = math.sqrt(0.25 + 0.390625 + 0.5625)
A_FAST = np.diag([-1.0, -2.0, -4.0])
A_SLOW = np.diag([-4.0, -2.0, -1.0])


def _lam(A, sn):
    """max eig of A^T P + P A + 2 sn P for diagonal A and P3: 2 (a_i + sn) p_i."""
    return max(2 * (a + sn) * p for a, p in zip(np.diag(A), np.diag(P3)))


def _tr(A, sn, ab=0.0):
    """The rounding bound: 16 m eps (2 ||A||_F + 2 |sn|) ||P||_F + 2 ||P||_2 Abound."""
    return 16 * 3 * EPS * (2 * math.hypot(*np.diag(A)) + 2 * abs(sn)) * NP3 + 2 * 0.75 * ab


def test_normwise_margins_are_the_closed_form():
    from momex_opt.certify.certificate import _check_lmi_normwise
    sn = 0.25
    assert _lam(A_FAST, sn) == -0.75 and _lam(A_SLOW, sn) == -1.125
    m = _check_lmi_normwise(P3, [A_FAST, A_SLOW], sn, "exponential", [1e-3, 0.0])
    assert m["min_eig_P"] == 0.5 and m["max_eig_P"] == 0.75      # eigenvalue order (3 x 3)
    assert m["cond_P"] == 1.5
    assert m["tol_P"] == pytest.approx(16 * 3 * EPS * NP3, rel=1e-15)
    # the worst vertex is the one with the largest lam + tol: A_FAST here
    assert m["max_eig_residual"] == -0.75
    # (abs=0: the rounding term is ~1e-14, below approx's default absolute tolerance)
    assert m["tol_residual"] == pytest.approx(_tr(A_FAST, sn, 1e-3), rel=1e-13, abs=0)
    assert m["residual_margin"] == pytest.approx(0.75 - _tr(A_FAST, sn, 1e-3), rel=1e-13,
                                                 abs=0)
    assert m["growth_bound_nd"] == 0.0
    ml = _check_lmi_normwise(P3, [A_FAST, A_SLOW], 0.0, "lyapunov", None)
    assert ml["max_eig_residual"] == -1.0                             # 2 (-1) 0.5
    tl = 1e-7 * 4.0 * 0.75                                            # RTOL ||A||_2 ||P||_2
    assert ml["tol_residual"] == pytest.approx(tl, rel=1e-13)
    assert ml["residual_margin"] == pytest.approx(tl + 1.0, rel=1e-13)
    assert ml["growth_bound_nd"] == 0.0


def test_normwise_worst_vertex_counts_its_tolerance():
    from momex_opt.certify.certificate import _check_lmi_normwise
    sn = 0.25
    # A_SLOW has the lower residual (-1.125 against -0.75) but, with a rounding bound of
    # 0.5 (Abounds 1/3 of ||P||_2 = 0.75 twice), the smaller margin: it is the worst
    lam_f, lam_s = _lam(A_FAST, sn), _lam(A_SLOW, sn)
    ab = [0.0, 0.5 / 1.5]
    m = _check_lmi_normwise(P3, [A_FAST, A_SLOW], sn, "exponential", ab)
    assert lam_s + _tr(A_SLOW, sn, ab[1]) > lam_f + _tr(A_FAST, sn)
    assert lam_s < lam_f
    assert m["max_eig_residual"] == lam_s
    assert m["tol_residual"] == pytest.approx(_tr(A_SLOW, sn, ab[1]), rel=1e-13, abs=0)
    # and in the other order of the vertices, the same one
    m2 = _check_lmi_normwise(P3, [A_SLOW, A_FAST], sn, "exponential", ab[::-1])
    assert m2["max_eig_residual"] == lam_s
    # a vertex whose sum is below the worst's, though above worst - tol: not taken
    m3 = _check_lmi_normwise(P3, [A_FAST, A_SLOW], sn, "exponential", [0.5 / 1.5, 0.0])
    assert m3["max_eig_residual"] == lam_f


def test_normwise_p_definiteness_threshold_on_both_sides():
    from momex_opt.certify.certificate import _check_lmi_normwise
    A = -np.eye(2)
    tol = 16 * 2 * EPS * 1.0                  # ||diag(1, tol)||_F rounds to 1
    with pytest.raises(CertificateError, match=r"^P is not positive definite: min eig "):
        _check_lmi_normwise(np.diag([1.0, tol]), [A], 0.0, "lyapunov", None)
    m = _check_lmi_normwise(np.diag([1.0, tol * (1 + 4 * EPS)]), [A], 0.0, "lyapunov", None)
    assert m["min_eig_P"] > m["tol_P"] == tol


def test_normwise_decay_rate_enters_the_overflow_guard():
    from momex_opt.certify.certificate import _check_lmi_normwise
    # m (max|A| + |sn|) max|P| = 3 (4 + 1e300) 0.75 > 1e300 only through sn
    with pytest.raises(CertificateError, match=r"^closed loop 0: entries too large"):
        _check_lmi_normwise(P3, [A_FAST], 1e300, "exponential", None)


def test_normwise_non_finite_tolerance_is_refused_as_such():
    from momex_opt.certify.certificate import _check_lmi_normwise
    for kind in ("exponential", "lyapunov"):
        with pytest.raises(CertificateError, match=r"^vertex 1: the residual or its tolerance "
                                                   r"is not finite \(overflow\), refused$"):
            _check_lmi_normwise(P3, [A_FAST, A_SLOW], 0.25 if kind == "exponential" else 0.0,
                                kind, [0.0, math.inf])


def test_scaled_test_reports_the_vertex_with_the_smallest_margin():
    from momex_opt.certify.certificate import _check_lmi_scaled
    A = np.diag([-1.0, -2.0])
    zero, err = np.zeros((2, 2)), np.full((2, 2), 1e-2)
    alone = _check_lmi_scaled(np.eye(2), [A], 0.1, [err])
    clean = _check_lmi_scaled(np.eye(2), [A], 0.1, [zero])
    assert alone["residual_margin"] < clean["residual_margin"]
    for Aerr in ([zero, err], [err, zero]):
        both = _check_lmi_scaled(np.eye(2), [A, A], 0.1, Aerr)
        # several vertices: the margins of the worst one alone
        for k in ("max_eig_residual", "tol_residual", "residual_margin"):
            assert both[k] == alone[k], (k, Aerr[0] is zero)
        assert both["residual_margin"] == -both["max_eig_residual"] - both["tol_residual"]


# ------------------------------------------------------------------ verify, from_dict, save, load
def _model_cert():
    """A genuine certificate for the user's own matrices (as tests/test_certify_redteam)."""
    from momex_opt.certify import certify_model
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    return certify_model(A, np.zeros((2, 1)), np.zeros((1, 2))).to_dict()


def test_verify_names_a_non_finite_field_through_the_schema():
    import dataclasses
    from momex_opt.certify import Certificate
    c = Certificate.from_dict(_model_cert())
    assert c.verify()
    bad = dataclasses.replace(c, P=np.array([[np.nan, 0.0], [0.0, 1.0]]))
    with pytest.raises(CertificateError) as e:
        bad.verify()
    assert str(e.value) == "P has non-finite entries"        # the field, not the JSON writer


def test_verify_refuses_a_model_that_is_not_the_hashed_one():
    from momex_opt.certify import Certificate
    d = _model_cert()
    d["models"][0]["A"][1][1] = -1.0000001      # a stable model, but not the certified one
    with pytest.raises(CertificateError) as e:
        Certificate.from_dict(d).verify()
    assert str(e.value) == ("model hash mismatch: the stored model or problem is not the one "
                            "this certificate was issued for")


def test_from_dict_refusal_and_float_arrays():
    from momex_opt.certify import Certificate
    for x in ([1, 2], "certificate", None):
        with pytest.raises(CertificateError) as e:
            Certificate.from_dict(x)
        assert str(e.value) == "not a certificate (a JSON object expected)"
    d = _model_cert()
    d["K"] = [[0, 0]]                            # integer lists in a hand-written file
    d["models"][0]["B"] = [[0], [0]]
    d["models"][0]["A"] = [[0, 1], [-1, -1]]
    c = Certificate.from_dict(d)
    assert c.P.dtype == c.K.dtype == c.models[0]["A"].dtype == c.models[0]["B"].dtype == float
    assert c.verify()


def test_save_overwrite(tmp_path):
    from momex_opt.certify import Certificate
    c = Certificate.from_dict(_model_cert())
    p = tmp_path / "c.json"
    c.save(p)
    with pytest.raises(FileExistsError):
        c.save(p)
    c.save(p, overwrite=True)
    assert Certificate.load(p).verify()


def test_load_of_a_directory_is_an_isadirectoryerror_with_its_fields(tmp_path):
    import errno
    import os
    from momex_opt.certify import Certificate
    with pytest.raises(IsADirectoryError) as e:
        Certificate.load(tmp_path)
    assert e.value.errno == errno.EISDIR
    assert e.value.strerror == os.strerror(errno.EISDIR)
    assert e.value.filename == str(tmp_path)


# ------------------------------------------------------------------ the stored model
def _pair_cert(method):
    import momex_opt as mx
    from momex_opt.certify import certify
    orbit = mx.Orbit(radius=6800e3)
    eq = mx.chain_equilibrium([1000.0, 1000.0], [10.0], orbit)
    return certify(eq, 1.5 * mx.critical_gain(eq), 2 * orbit.n, method=method)


def _rehash(c):
    from momex_opt.certify.certificate import model_hash
    c.model_hash = model_hash(c.models if c.form == "dense" else None,
                              c.modal if c.form == "modal" else None, c.problem)
    return c


@pytest.mark.parametrize("name", ["A", "B"])
def test_dense_model_mismatch_names_the_worst_entry(name):
    import copy
    cert = _pair_cert("lmi")
    assert cert.verify()
    X = cert.models[0][name]
    nz = [tuple(int(i) for i in ix) for ix in np.argwhere(X != 0)]     # row-major order
    # two bad entries: the worst (relative 1e-9) after the other (1e-10) in index order,
    # and, where the sizes allow, on an entry 10x smaller
    big = max(nz, key=lambda ix: abs(X[ix]))
    later = [ix for ix in nz if ix > big] or nz[1:]
    small = min(later, key=lambda ix: abs(X[ix]))
    if small < big:
        big = nz[0]
    assert big < small
    if name == "A":
        assert np.abs(X[big]) > 10 * np.abs(X[small])
    forged = copy.deepcopy(cert)
    Y = forged.models[0][name]
    Y[big] *= 1 + 1e-10
    Y[small] *= 1 + 1e-9
    _rehash(forged)
    with pytest.raises(CertificateError) as e:
        forged.verify()
    want = (f"vertex 0: the stored {name} is not the in-plane model of the stored formation "
            f"(problem): entry {tuple(int(i) for i in small)} is {Y[small]!r}, the formation "
            f"gives {X[small]!r} (rule: relative difference <= 1e-12 per entry)")
    assert str(e.value) == want
    # within the rule (relative 5e-13 on every nonzero entry): the same certificate
    ok = copy.deepcopy(cert)
    ok.models[0][name] = ok.models[0][name] * (1 + 5e-13)
    _rehash(ok)
    assert ok.verify()


def test_modal_data_must_be_the_formations():
    import copy
    cert = _pair_cert("modal")
    assert cert.verify()
    n = float(cert.modal["n"])
    for change, ok in ((1 + 5e-13, True), (1 + 2e-12, False)):
        forged = copy.deepcopy(cert)
        forged.modal["n"] = n * change
        forged.scaling["t0"] = 1.0 / (n * change)        # modal certificates use t0 = 1/n
        _rehash(forged)
        if ok:
            assert forged.verify()
            continue
        with pytest.raises(CertificateError) as e:
            forged.verify()
        assert str(e.value) == ("the modal data (masses, links, stiffness alpha/d per link, n) "
                                "are not those of the stored formation (problem)")


def test_load_limits_reach_the_schema_and_errors_name_the_file(tmp_path):
    from momex_opt.certify import Certificate
    from momex_opt.certify.certificate import model_hash
    d = _model_cert()
    d["models"] = d["models"] * 2                  # two (equal) vertices
    d["model_hash"] = model_hash(d["models"], None, d["problem"])
    p = tmp_path / "two.json"
    p.write_text(json.dumps(d))
    assert Certificate.load(p).verify()
    with pytest.raises(CertificateError, match=r"models has 2 vertices: above the limit of 1"):
        Certificate.load(p, max_vertices=1)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CertificateError) as e:
        Certificate.load(bad)
    assert str(bad) in str(e.value)


def test_load_reads_at_most_max_bytes_of_a_file_that_misreports_its_size():
    import os
    from momex_opt.certify import Certificate
    if not os.path.exists("/proc/self/status"):
        pytest.skip("no /proc")
    # st_size 0, content ~1 kB: only the read limit can refuse it
    with pytest.raises(CertificateError) as e:
        Certificate.load("/proc/self/status", max_bytes=10)
    assert str(e.value) == ("/proc/self/status: more than 10 bytes, above the limit (raise "
                            "max_bytes to read it)")


def test_lyapunov_growth_bound_of_a_marginal_certificate():
    from momex_opt.certify.certificate import _check_lmi_normwise
    # A skew: A^T + A = 0 exactly with P = I, a marginal (Lyapunov) certificate whose
    # growth bound is the rounding bound over (min eig P - tol_P)
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    m = _check_lmi_normwise(np.eye(2), [A], 0.0, "lyapunov", None)
    assert m["max_eig_residual"] == 0.0
    tr = 16 * 2 * EPS * (2 * math.sqrt(2.0) + 0.0) * math.sqrt(2.0)
    tol_p = 16 * 2 * EPS * math.sqrt(2.0)
    assert m["growth_bound_nd"] == pytest.approx(tr / (1.0 - tol_p), rel=1e-15, abs=0)


def test_model_hash_is_the_documented_canonical_json():
    import hashlib
    from momex_opt.certify import Certificate
    d = _model_cert()
    text = json.dumps({"models": d["models"] or [], "modal": d["modal"] or {},
                       "problem": d["problem"] or {}}, sort_keys=True, separators=(",", ":"))
    assert d["model_hash"] == hashlib.sha256(text.encode()).hexdigest()
    cert = _pair_cert("modal").to_dict()             # with a problem and modal data
    text = json.dumps({"models": [], "modal": cert["modal"], "problem": cert["problem"]},
                      sort_keys=True, separators=(",", ":"))
    assert cert["model_hash"] == hashlib.sha256(text.encode()).hexdigest()
    assert Certificate.from_dict(cert).verify()


def test_verify_and_from_dict_pass_their_size_limits():
    from momex_opt.certify import Certificate
    from momex_opt.certify.certificate import model_hash
    d = _model_cert()
    d["models"] = d["models"] * 2
    d["model_hash"] = model_hash(d["models"], None, d["problem"])
    c = Certificate.from_dict(d)
    assert c.verify()
    with pytest.raises(CertificateError, match=r"models has 2 vertices: above the limit of 1"):
        c.verify(max_vertices=1)
    # 2 vertices of 2 states and 1 input: 2 (4 + 2) = 12 entries of A and B
    with pytest.raises(CertificateError, match=r"are 12 entries of A and B, above the limit "
                                               r"of 11"):
        c.verify(max_vertex_entries=11)
    with pytest.raises(CertificateError, match=r"above the limit of 11"):
        Certificate.from_dict(d, max_vertex_entries=11)
    assert c.verify(max_vertices=2, max_vertex_entries=12)


def test_from_dict_makes_an_integer_P_float():
    from momex_opt.certify import Certificate
    d = _model_cert()
    d["P"] = [[2, 1], [1, 2]]
    assert Certificate.from_dict(d).P.dtype == float


def test_load_closes_its_file(tmp_path):
    import os
    from momex_opt.certify import Certificate
    if not os.path.isdir("/proc/self/fd"):
        pytest.skip("no /proc")
    p = tmp_path / "c.json"
    Certificate.from_dict(_model_cert()).save(p)
    before = len(os.listdir("/proc/self/fd"))
    for _ in range(20):
        Certificate.load(p)
    assert len(os.listdir("/proc/self/fd")) == before


# ------------------------------------------------------------------ gains
def test_decentralized_claim_is_checked():
    import copy
    import momex_opt as mx
    from momex_opt.certify import synthesize_gains
    orbit = mx.Orbit(radius=6800e3)
    eq = mx.chain_equilibrium([1000.0, 1000.0], [10.0], orbit)
    cert = synthesize_gains(eq, 0.5 * orbit.n, structure="decentralized")
    assert cert.gains.get("structure") == "decentralized" and cert.verify()
    forged = copy.deepcopy(cert)
    forged.K[0, 3] = 1e-12 * np.abs(forged.K).max()   # satellite 1's x thrust from sat 2
    with pytest.raises(CertificateError) as e:
        forged.verify()
    assert str(e.value) == ("gains.structure = 'decentralized': K couples satellites "
                            "(non-zero entries off the 2 x 4 blocks)")


def test_pd_gains_must_rebuild_k_exactly():
    import copy
    cert = _pair_cert("lmi")
    forged = copy.deepcopy(cert)
    i, j = np.argwhere(forged.K != 0)[0]
    forged.K[i, j] = np.nextafter(forged.K[i, j], np.inf)      # one ulp
    with pytest.raises(CertificateError) as e:
        forged.verify()
    assert str(e.value) == "the PD gains (kp, kd) do not match the gain matrix K"


def test_modal_pd_gains_uniform_and_one_per_satellite():
    import copy
    cert = _pair_cert("modal")
    N = cert.P.shape[0]
    for key in ("kp", "kd"):
        forged = copy.deepcopy(cert)
        g = np.array(forged.gains[key], float)
        g[-1] *= 1.5
        forged.gains[key] = g
        with pytest.raises(CertificateError) as e:
            forged.verify()
        assert str(e.value) == "modal certificate with non-uniform PD gains", key
    forged = copy.deepcopy(cert)
    forged.gains["kp"] = np.append(np.array(forged.gains["kp"], float), forged.gains["kp"][0])
    forged.gains["kd"] = np.append(np.array(forged.gains["kd"], float), forged.gains["kd"][0])
    with pytest.raises(CertificateError) as e:
        forged.verify()
    assert str(e.value) == f"gains.kp has {N + 1} values: one per satellite ({N})"
