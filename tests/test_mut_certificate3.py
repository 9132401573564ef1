"""The modal check of ``Certificate.verify``, number by number (issue 13, ninth pass).

The eighth mutation pass left most survivors of ``certify/certificate`` in the
arithmetic of the modal check: the rounding bound ``tol_k``, the coupling-eigenvalue
slack, the Lyapunov tolerance, the balancing powers of two and the keys of the margins
``verify()`` stores. Verdicts only move for certificates near their thresholds, so
the tests here pin the numbers themselves against the check as
``docs/certificate_format.md`` ("The modal check, number by number") specifies it,
recomputed block by block with explicit matrices (``D = diag(a, a, 1, 1)``,
``E4``, the Hill block written out, ``np.linalg.norm``), independently of the
vectorized code; and the thresholds on both sides with blocks whose eigenvalues are
exact (diagonal ``P``).
"""

import copy
import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import certificate as cm
from momex_opt.certify.modal import pd_modal_certificate
from momex_opt.certify.spectrum import enclosed_eigenvalues
from momex_opt.exceptions import CertificateError

EPS = np.finfo(float).eps
U = EPS / 2            # unit roundoff; Higham's gamma_k = k u / (1 - k u)
#: ``docs/certificate_format.md``: the constants of the modal check, typed from the spec
P_FACTOR = 64          # lambda_min(P~) > 64 eps ||P~||_F
LYAPUNOV_RTOL = 1e-7
SLACK_FACTOR = 1 + 1e-12


def gamma(k):
    """Higham's gamma_k with eps the spacing of doubles at 1 (the spec's convention)."""
    return k * EPS / (1 - k * EPS)


def _hill(lam):
    """The nondimensional open-loop block [x, y, x'/n, y'/n], time in 1/n: Hill's
    equations with the coupling eigenvalue lam on both position axes."""
    return np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                     [3.0 + lam, 0.0, 0.0, 2.0], [0.0, lam, -2.0, 0.0]])


B4 = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
E4 = np.zeros((4, 4))
E4[2, 0] = E4[3, 1] = 1.0


def reference_blocks(cert):
    """Per block k, the quantities of the spec, with explicit 4 x 4 matrices."""
    md = cert.modal
    n = float(md["n"])
    m = np.asarray(md["masses"], float)
    lam, delta = enclosed_eigenvalues(m, np.asarray(md["links"], int).reshape(-1, 2),
                                      np.asarray(md["stiffness"], float), n,
                                      candidates=md.get("eigenvalues"))
    K1 = np.asarray(cert.K, float)
    K1n = K1 / np.array([n * n, n * n, n, n])[None, :]     # u / n^2 on [x, y, x'/n, y'/n]
    s = cert.decay_rate / n                                  # sigma t0, t0 = 1/n
    out = []
    for k, l in enumerate(lam):
        A = _hill(l) + B4 @ K1n
        P = np.asarray(cert.P[k], float)
        P = 0.5 * (P + P.T)
        px, pv = P[0, 0] + P[1, 1], P[2, 2] + P[3, 3]
        a = 2.0 ** round(0.5 * math.log2(pv / px)) if px > 0 and pv > 0 else 1.0
        D = np.diag([a, a, 1.0, 1.0])
        Di = np.diag([1 / a, 1 / a, 1.0, 1.0])
        Pb, Ab = D @ P @ D, Di @ A @ D
        Pt = Pb / 2.0 ** round(math.log2(np.linalg.norm(Pb)))
        evp = np.linalg.eigvalsh(Pt)
        nP, nA = np.linalg.norm(Pt), np.linalg.norm(Ab)
        R = Ab.T @ Pt + Pt @ Ab + 2 * s * Pt
        evr = np.linalg.eigvalsh(0.5 * (R + R.T))[-1]
        Aabs = np.abs(_hill(0.0)) + np.abs(B4) @ np.abs(K1n) + abs(l) * E4
        tol = (P_FACTOR * EPS * (2 * nA + 2 * abs(s)) * nP
               + 2 * evp[-1] * gamma(8) * np.linalg.norm(Di @ Aabs @ D))
        slack = 2 * delta * a * np.linalg.norm(Pt @ E4) * SLACK_FACTOR
        out.append(dict(a=a, Pt=Pt, At=Ab, evp=evp, nP=nP, nA=nA, evr=evr, tol=tol,
                        slack=slack))
    return out, lam, delta, s


def reference_margins(cert):
    """The margins ``verify()`` stores for a modal certificate, from the spec."""
    blocks, lam, delta, s = reference_blocks(cert)
    evp = np.array([b["evp"] for b in blocks])
    evr = np.array([b["evr"] for b in blocks])
    tol = np.array([b["tol"] for b in blocks])
    slack = np.array([b["slack"] for b in blocks])
    top = evr + tol + slack
    expo = cert.kind == "exponential"
    tol_l = LYAPUNOV_RTOL * max(b["nA"] for b in blocks) * evp[:, -1].max()
    k, j = int(np.argmax(top)), int(np.argmax(evr + slack))
    n = float(cert.modal["n"])
    return {
        "min_eig_P": evp[:, 0].min(), "max_eig_P": evp[:, -1].max(),
        "cond_P": (evp[:, -1] / evp[:, 0]).max(), "max_eig_residual": evr.max(),
        "tol_P": P_FACTOR * EPS * max(b["nP"] for b in blocks),
        "tol_residual": tol[k] + slack[k] if expo else tol_l,
        "residual_margin": -top[k] if expo else tol_l - evr[j] - slack[j],
        "growth_bound": 0.0 if expo else (np.maximum(top, 0) / evp[:, 0]).max() * n,
        "eig_error_bound": delta,
    }


def _unequal4(leo):
    return mx.chain_equilibrium([300.0, 1200.0, 80.0, 500.0], [7.0, 22.0, 13.0], leo)


def _pair(leo):
    return mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], leo, y=10.0)


def _rehash(cert):
    cert.model_hash = cm.model_hash(None, cert.modal, cert.problem)
    return cert


LEO = mx.Orbit(radius=6800e3)     # the paper's Sec. V orbit (the tests' ``leo``)


@pytest.fixture(scope="module")
def certs():
    """Modal certificates of both kinds, one block and four different blocks."""
    leo = LEO
    n2 = leo.n ** 2
    out = {}
    for name, eq, kp, kd in [("pair_expo", _pair(leo), 6.0, 1.5),
                             ("chain_expo", _unequal4(leo), 40.0, 0.7),
                             ("chain_lyap", _unequal4(leo), None, 0.0),
                             ("pair_stiff", _pair(leo), 4.0e4, 3.0)]:
        kp_si = (1.05 * mx.critical_gain(eq) if kp is None else kp * n2)
        out[name] = pd_modal_certificate(eq, kp_si, kd * leo.n)
    return out


@pytest.mark.parametrize("name", ["pair_expo", "chain_expo", "chain_lyap", "pair_stiff"])
def test_margins_are_the_specified_ones(certs, name):
    cert = copy.deepcopy(certs[name])
    assert cert.verify()
    ref = reference_margins(cert)
    assert sorted(cert.margins) == sorted(ref)
    for key, want in ref.items():
        assert cert.margins[key] == pytest.approx(want, rel=1e-12, abs=1e-300), key
    # the spec's signs: a proven margin, a tolerance that is a rounding bound
    assert cert.margins["residual_margin"] > 0
    assert cert.margins["tol_P"] > 0 and cert.margins["eig_error_bound"] > 0


@pytest.mark.parametrize("name", ["pair_expo", "chain_expo", "chain_lyap", "pair_stiff"])
def test_block_check_numbers_per_block(certs, name):
    """``_block_check``'s arrays block by block (slack to 1e-14: its (1 + 1e-12) factor
    is part of the spec)."""
    from momex_opt.certify.models import closed_loop_blocks
    cert = certs[name]
    blocks, lam, delta, s = reference_blocks(cert)
    Ak, K1n = closed_loop_blocks(np.asarray(cert.K, float), float(cert.modal["n"]), lam)
    for k, b in enumerate(blocks):
        np.testing.assert_allclose(Ak[k], np.diag([b["a"]] * 2 + [1.0, 1.0]) @ b["At"]
                                   @ np.diag([1 / b["a"]] * 2 + [1.0, 1.0]), rtol=1e-15,
                                   atol=1e-15)
    got = cm._block_check(cm._modal_P(np.asarray(cert.P, float)), Ak, s, K1n, lam, delta)
    np.testing.assert_array_equal(cm.block_balance(np.asarray(cert.P, float)),
                                  [b["a"] for b in blocks])
    for key, ref_key, rtol in [("nP", "nP", 1e-14), ("nA", "nA", 1e-14),
                               ("tol_k", "tol", 1e-14), ("slack", "slack", 1e-14)]:
        np.testing.assert_allclose(got[key], [b[ref_key] for b in blocks], rtol=rtol,
                                   err_msg=key)
    np.testing.assert_allclose(got["evp"], [b["evp"] for b in blocks], rtol=1e-13)
    scale = max(np.abs(b["evp"]).max() * b["nA"] for b in blocks)
    np.testing.assert_allclose(got["evr"], [b["evr"] for b in blocks], rtol=0,
                               atol=1e-14 * scale)


# ------------------------------------------------------------ balancing powers of two
def _diag_blocks(*diags):
    return np.array([np.diag(np.asarray(d, float)) for d in diags])


def test_block_balance_powers_of_two_and_their_clip():
    """a_k = 2^clip(round(0.5 log2((P33 + P44) / (P11 + P22))), -400, 400); 1 where
    either sum is not positive and finite (the spec)."""
    t = 2.0 ** -802
    P = _diag_blocks([0.25, 0.25, 4.0, 4.0],        # ratio 16: a = 4 (sums below 1)
                     [1.0, 1.0, t, t],              # ratio 2^-802: round -401, clipped
                     [t, t, 1.0, 1.0],              # ratio 2^802: round 401, clipped
                     [2.0 ** -900, 2.0 ** -900, 1.0, 1.0],   # 2^900: 450, clipped
                     [1.0, 1.0, 2.0 ** -900, 2.0 ** -900])
    np.testing.assert_array_equal(cm.block_balance(P),
                                  [4.0, 2.0 ** -400, 2.0 ** 400, 2.0 ** 400, 2.0 ** -400])
    # the rounding of the exponent: ratio 2^3 -> 1.5 -> 2 (half to even), 2^1 -> 0.5 -> 0
    np.testing.assert_array_equal(
        cm.block_balance(_diag_blocks([1, 1, 8, 8], [1, 1, 2, 2], [1, 1, 32, 32])),
        [4.0, 1.0, 4.0])


@pytest.mark.parametrize("diag", [[0.0, 0.0, 4.0, 4.0], [-1.0, -1.0, 4.0, 4.0],
                                  [1.0, 1.0, 0.0, 0.0], [1.0, 1.0, -3.0, -1.0],
                                  [np.inf, 1.0, 4.0, 4.0], [1.0, 1.0, np.inf, 4.0],
                                  [-np.inf, 1.0, 4.0, 4.0], [np.nan, 1.0, 4.0, 4.0]])
def test_block_balance_is_one_where_a_sum_is_not_positive_and_finite(diag):
    with np.errstate(invalid="ignore"):
        got = cm.block_balance(_diag_blocks(diag))
    np.testing.assert_array_equal(got, [1.0])


# ------------------------------------------------------ forged blocks through verify()
def _forged(cert, P=None, **fields):
    c = copy.deepcopy(cert)
    if P is not None:
        c.P = np.asarray(P, float)
    for k, v in fields.items():
        setattr(c, k, v)
    return c


def _refusal(cert):
    with pytest.raises(CertificateError) as e:
        cert.verify()
    return str(e.value)


def _verdict(cert):
    try:
        return cert.verify()
    except CertificateError as e:
        return str(e)


def _matrix_gain(cert, K):
    """The certificate with the SI gain K (2, 4) stated as a matrix gain (no problem)."""
    assert cert.problem is None
    return _forged(cert, K=np.asarray(K, float), gains={"type": "matrix"})


def test_a_zero_block_is_refused_by_name(certs):
    cert = certs["pair_expo"]
    P = np.array(cert.P, float)
    P[1] = 0.0
    assert _refusal(_forged(cert, P)) == ("modal: a block P_k is zero, or P_k or A_k "
                                          "overflows after balancing")


def test_tiny_entries_refused_by_which_matrix(certs):
    cert = certs["pair_expo"]
    P = np.array(cert.P, float)
    P[1, 0, 1] = P[1, 1, 0] = 1e-280            # below 2^-900 = 1.5e-271 after scaling
    assert _refusal(_forged(cert, P)) == (
        "modal P (balanced, per block) has entries below 2^-900 in magnitude (after "
        "normalization): rounding there is not relative, refused")
    n = float(cert.modal["n"])
    K = np.array(cert.K, float)
    K[0, 1] = 1e-300                             # K1n = K / n^2: 8e-294 in A_k
    assert 0 < 1e-300 / n**2 < 2.0 ** -900
    assert _refusal(_matrix_gain(cert, K)) == (
        "modal closed-loop blocks (balanced) has entries below 2^-900 in magnitude (after "
        "normalization): rounding there is not relative, refused")


def _stiff_x(cert, G, P, decay_nd=None):
    """Gain u_x = -G n^2 x (nondimensional stiffness G on x), blocks P, rate s = decay_nd."""
    n = float(cert.modal["n"])
    K = np.array([[-G * n * n, 0, 0, 0], [0, -G * n * n, 0, 0]])
    c = _forged(_matrix_gain(cert, K), P)
    if decay_nd is not None:
        c.decay_rate = decay_nd * n
    return c


def _too_large(k, top):
    return (f"modal block {k}: entries too large: m (max|A| + |sigma t0|) max|P| = "
            f"{top} > 1e+300 (balanced, normalized): the residual and its tolerances "
            f"would overflow, refused")


def test_overflow_guard_per_block_on_both_sides(certs):
    """4 (max|A~_k| + |s|) max|P~_k| <= 1e300 per block (spec): with P_k = I, P~_k = I/2
    and max|A~_k| = G + 3 + lam_k (the x stiffness), so the product is 2 (G + ...)."""
    cert = certs["pair_expo"]
    I2 = np.array([np.eye(4)] * 2)
    below = _refusal(_stiff_x(cert, 0.45e300, I2))           # 0.9e300: past the guard
    assert below.startswith("modal: LMI residual not negative definite: block ")
    assert _refusal(_stiff_x(cert, 0.55e300, I2)) == _too_large(0, "1.100e+300")
    # per block: block 1 balanced by a = 4 (its A~ entry 4 G; D P D = 16 I, so P~ = I/2),
    # block 0 by a = 1: only block 1 is over the limit (8 G against 2 G)
    P = np.array([np.eye(4), np.diag([1.0, 1.0, 16.0, 16.0])])
    np.testing.assert_array_equal(cm.block_balance(P), [1.0, 4.0])
    assert _refusal(_stiff_x(cert, 0.2e300, P)) == _too_large(1, "1.600e+300")
    # ... and with the same A~ in both, block 1's P~ has largest entry 1 (its norm
    # sqrt(1.74) rounds to 2^0), block 0's 1/2
    P = np.array([np.eye(4), np.diag([1.0, 0.1, 0.8, 0.3])])
    np.testing.assert_array_equal(cm.block_balance(P), [1.0, 1.0])
    assert _refusal(_stiff_x(cert, 0.3e300, P)) == _too_large(1, "1.200e+300")
    # the rate counts with its magnitude: 2 (1 + 3 + 0.6e300) > 1e300
    assert _refusal(_stiff_x(cert, 1.0, I2, decay_nd=0.6e300)) == _too_large(0, "1.200e+300")


def test_p_definiteness_threshold_on_both_sides_and_at_equality(certs):
    """lambda_min(P~) > 64 eps ||P~||_F. P_k = diag(c, 1, 1, 1): a = 1, P~ = P_k / 2
    exactly, so lambda_min = c / 2 and ||P~||_F = sqrt(3) / 2 (c^2 below its ulp)."""
    cert = certs["pair_expo"]
    nP = math.sqrt(3) / 2
    thr = 16 * 4 * EPS * nP
    for c, refused in [(2 * thr, True), (2 * thr * 62 / 64, True), (2 * thr * 66 / 64, False)]:
        P = np.array([np.diag([c, 1.0, 1.0, 1.0])] * 2)
        assert np.linalg.norm(P[0] / 2) == nP and np.linalg.eigvalsh(P[0] / 2)[0] == c / 2
        msg = _refusal(_forged(cert, P))
        want = (f"modal block 0: P_k not positive definite (min eig {c / 2:.3e}, balanced "
                f"and normalized)")
        assert (msg == want) is refused, (c / thr, msg)
        if not refused:        # then the residual check is next
            assert msg.startswith("modal: LMI residual not negative definite: block ")


def test_block_symmetry_threshold_per_block(certs):
    """|P_k - P_k^T| <= 1e-12 max|P_k| per block (the relative rule of the spec)."""
    cert = certs["pair_expo"]
    P0 = np.array(cert.P, float)
    M = np.abs(P0[1]).max()

    def with_asym(P, k, d):
        P = P.copy()
        P[k, 0, 3] = P[k, 3, 0] + d
        return P

    # block 1 at 2e-12 and 0.5e-12 of its own largest entry; exactly at the threshold
    assert _refusal(_forged(cert, with_asym(P0, 1, 2e-12 * M))) == (
        "modal block 1: P_k is not symmetric")
    assert _forged(cert, with_asym(P0, 1, 0.5e-12 * M)).verify()
    # exactly at the threshold: an asymmetry of fl(1e-12 M) against a zero entry is
    # let through (whatever verify says next), 2 ulp more is refused
    exact = P0.copy()
    exact[1, 0, 3], exact[1, 3, 0] = 1e-12 * M, 0.0
    assert abs(exact[1, 0, 3] - exact[1, 3, 0]) == 1e-12 * max(M, 1e-300)
    assert np.abs(exact[1]).max() == M
    assert _verdict(_forged(cert, exact)) != "modal block 1: P_k is not symmetric"
    exact[1, 0, 3] = np.nextafter(np.nextafter(1e-12 * M, 1.0), 1.0)
    assert _verdict(_forged(cert, exact)) == "modal block 1: P_k is not symmetric"
    # scaling one block by 2^-20 scales its threshold, not the other block's
    small = P0.copy()
    small[1] *= 2.0 ** -20
    assert _forged(cert, small).verify()
    assert _refusal(_forged(cert, with_asym(small, 1, 2e-12 * M * 2.0 ** -20))) == (
        "modal block 1: P_k is not symmetric")
    # an asymmetry allowed in the large block 0 is not charged to the small block 1
    assert _forged(cert, with_asym(small, 0, 0.5e-12 * np.abs(P0[0]).max())).verify()
    # blocks scaled by 4: the threshold is 1e-12 x 4 max|P|, not 1e-12 / (4 max|P|)
    big = P0 * 4.0
    assert _forged(cert, with_asym(big, 1, 0.5e-12 * 4 * M)).verify()


def _lyapunov_excess(cert):
    """max_k (lambda_max(R~_k) + slack_k) - tol_l of the spec, and the slack there."""
    blocks, *_ = reference_blocks(cert)
    tol_l = LYAPUNOV_RTOL * max(b["nA"] for b in blocks) * max(b["evp"][-1] for b in blocks)
    j = int(np.argmax([b["evr"] + b["slack"] for b in blocks]))
    return blocks[j]["evr"] + blocks[j]["slack"] - tol_l, blocks[j]["slack"], j


def test_lyapunov_tolerance_at_its_edge(certs):
    """A Lyapunov certificate passes iff lambda_max(R~_k) + slack_k <= 1e-7 max||A~||
    max||P~|| (spec). P_k + e I adds e (A_k + A_k^T) to the residual of an exact
    invariant: bisect e (on the spec's numbers) to within the slack of the edge."""
    cert = certs["chain_lyap"]
    P0 = np.array(cert.P, float)

    def bumped(e):
        P = P0.copy()
        P[2] += e * np.eye(4)
        return _forged(cert, P)

    lo, hi = 0.0, 1e-3
    assert _lyapunov_excess(bumped(lo))[0] < 0 < _lyapunov_excess(bumped(hi))[0]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _lyapunov_excess(bumped(mid))[0] > 0:
            hi = mid
        else:
            lo = mid
        if 0 < _lyapunov_excess(bumped(hi))[0] < _lyapunov_excess(bumped(hi))[1]:
            break
    over, slack, j = _lyapunov_excess(bumped(hi))
    assert j == 2 and 0 < over < slack       # refused by the slack alone, not by evr
    assert bumped(lo).verify()
    msg = _refusal(bumped(hi))
    assert msg.startswith("modal: Lyapunov residual of block 2: max eig ")
    assert "coupling-eigenvalue bound) > " in msg


def _spectrum(eq, kp, kd):
    A, _ = mx.inplane_matrices(eq, kp, kd)
    w = np.linalg.eigvals(A)
    return float(w.real.max()), float(np.abs(w).max())


@pytest.mark.parametrize("form", ["modal", "dense"])
def test_spectral_abscissa_tolerance_is_1e9_of_the_spectral_radius_in_si(form):
    """The recorded spectral abscissa must be within 1e-9 x spectral radius (1/s) of the
    closed loop's (python-control-free reference: numpy eigenvalues of Eq. (34))."""
    from momex_opt.certify import certify
    eq = mx.chain_equilibrium([1000.0, 1000.0], [10.0], LEO)
    kp, kd = 1.5 * mx.critical_gain(eq), 2 * LEO.n
    cert = certify(eq, kp, kd, method="lmi" if form == "dense" else "modal")
    assert cert.form == form
    alpha, rho = _spectrum(eq, kp, kd)
    for k, ok in [(0.1, True), (-0.1, True), (10.0, False), (-10.0, False)]:
        c = _forged(cert, spectral_abscissa=alpha + k * 1e-9 * rho)
        if ok:
            assert c.verify()
        else:
            assert _refusal(c).startswith(f"spectral_abscissa = {alpha + k * 1e-9 * rho!r} "
                                          f"1/s: the closed loop's is ")
            assert _refusal(c).endswith(f"(rule: within 1e-09 x spectral radius {rho:.3e} "
                                        f"1/s)")


@pytest.mark.parametrize("name", ["pair_expo", "chain_lyap"])
def test_verify_raises_no_warning(certs, name):
    """verify() of a valid certificate is silent (no DeprecationWarning, no numpy
    RuntimeWarning) with every warning an error."""
    import warnings
    cert = copy.deepcopy(certs[name])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cert.verify()


# --------------------------------------------------- the coupling's overflow, by name
FIRST = "modal: the coupling S / n^2 overflows (masses, stiffness, n)"
SQUARED = "modal: the coupling S / n^2 overflows when squared (masses, stiffness, n): refused"


@pytest.mark.parametrize("w, m, n, want", [
    (1e300, 1.0, 1e-9, FIRST),          # w / m finite, / n^2 = 1e318
    (1e300, 0.5, 7.07e-5, FIRST),       # w / m / n^2 = 4.0e308, w m / n^2 = 1.0e308
    (1e300, 1.0, 1e-5, FIRST),          # 1e310, while w / m / n * 2 = 2e305
    (1e300, 1.0, 1e-3, SQUARED),        # 1e306: finite, but its square is not
    (1e-3, 1e-300, 1e-5, SQUARED),      # 1e307; 1 / m / n^2 would be 1e310
])
def test_coupling_overflow_is_refused_by_name(certs, w, m, n, want):
    """max(w) / min(m) / n^2 must be finite (the diagonal of S / n^2), then its entries
    squared (the Sturm counts): each refusal names the coupling, with no warning on the
    way (sqrt(m_i) sqrt(m_j) does not underflow where sqrt(m_i m_j) would)."""
    import warnings
    cert = copy.deepcopy(certs["pair_expo"])
    md = cert.modal
    md.pop("eigenvalues")
    md.update(stiffness=[w], masses=[m, m], n=n)
    cert.scaling = {"t0": 1.0 / n}
    _rehash(cert)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _refusal(cert) == want


def test_a_component_that_is_not_a_chain_obeys_verifys_limit(certs):
    """A fourth link closes the chain into a cycle: its check is dense, and verify's
    max_dense_states is the limit (not the module default)."""
    cert = copy.deepcopy(certs["chain_expo"])
    cert.modal["links"] = cert.modal["links"] + [[0, 2]]
    cert.modal["stiffness"] = cert.modal["stiffness"] + [1e-3]
    cert.modal.pop("eigenvalues")
    _rehash(cert)
    assert _refusal_with(cert, max_dense_states=3) == (
        "modal: a connected component of 4 satellites is not a chain; its check is dense, "
        "limit 3 (raise max_dense_states to check it)")
    # within the limit it is checked (and fails: the blocks are the chain's, not the
    # cycle's)
    assert _refusal_with(cert, max_dense_states=4).startswith(
        "modal: LMI residual not negative definite: block ")


def _refusal_with(cert, **limits):
    with pytest.raises(CertificateError) as e:
        cert.verify(**limits)
    return str(e.value)


def test_dense_verify_raises_no_warning():
    import warnings
    from momex_opt.certify import certify
    eq = mx.chain_equilibrium([1000.0, 1000.0], [10.0], LEO)
    cert = certify(eq, 1.5 * mx.critical_gain(eq), 2 * LEO.n, method="lmi")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cert.verify()


# ------------------------------------------- a Jordan block on the axis (Lyapunov)
def _jordan_cert(eq, stiff, eps, c=2.0 ** 14):
    """A Lyapunov modal certificate whose blocks are two equal undamped oscillators
    (x'' = -w^2 x + eps y, y'' = -w^2 y, Hill's terms cancelled by the gain): a Jordan
    pair +-i w in every block. V = w^2 (x^2 + c y^2) + x'^2 + c y'^2 has the residual
    eps (y x' + x' y), within the Lyapunov tolerance for c = 2^14."""
    from momex_opt.certify.modal import modal_certificate
    from momex_opt.certify.models import pd_block_gain
    base = modal_certificate(eq, pd_block_gain(1.5 * mx.critical_gain(eq), 0.0),
                             lyapunov=True)
    assert base.kind == "lyapunov" and base.problem is None
    n = eq.n
    K1n = np.array([[-3.0 - stiff, eps, 0.0, -2.0], [0.0, -stiff, 2.0, 0.0]])
    lam = np.asarray(base.modal["eigenvalues"], float)
    w2 = stiff - lam                       # each block's squared frequency
    P = np.array([np.diag([v, c * v, 1.0, c]) for v in w2])
    return _forged(base, P, K=K1n * np.array([n * n, n * n, n, n])[None, :],
                   gains={"type": "matrix"})


DEFECTIVE = ("Lyapunov certificate, but the closed loop has a defective (Jordan) eigenvalue "
             "{} on the imaginary axis (repeated, parallel eigenvectors): trajectories "
             "drift secularly, not bounded (refused)")


def test_a_defective_modal_block_is_refused_by_its_index():
    lone = mx.solve_equilibrium([5.0], [[0.0, 0.0, 0.0]], np.zeros((0, 2), int), LEO)
    pair = mx.chain_equilibrium([1000.0, 1000.0], [10.0], LEO)
    ok = _jordan_cert(lone, 1.0, 0.0)            # two independent oscillators: verifies
    assert ok.verify() and 0 <= ok.margins["growth_bound"] < 1e-8 * LEO.n   # rounding only
    msg = _refusal(_jordan_cert(lone, 1.0, 3e-4))
    w = complex(msg.split("eigenvalue ")[1].split(" on")[0])
    assert abs(w - 1j) < 1e-6 or abs(w + 1j) < 1e-6
    assert msg == "modal block: " + DEFECTIVE.format(f"{w:.3e}")
    # two blocks (frequencies sqrt(2) and 1): the first defective one is named
    assert _jordan_cert(pair, 2.0, 0.0).verify()
    msg = _refusal(_jordan_cert(pair, 2.0, 3e-4))
    assert msg.startswith("modal block 0: " + DEFECTIVE.split("{}")[0])
    # the same blocks claimed exponential: no rate exists, refused as such
    expo = _jordan_cert(lone, 1.0, 3e-4)
    expo.kind, expo.decay_rate = "exponential", 1e-9 * LEO.n
    assert _refusal(expo).startswith("modal: LMI residual not negative definite: block 0 ")


# ------------------------------------------------ JSON values of to_dict() / save()
@pytest.mark.parametrize("where", ["P array", "K array", "kp list", "stiffness list",
                                   "nested list", "scalar"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_to_dict_refuses_a_non_finite_number_wherever_it_is(certs, where, bad):
    """JSON has no NaN or Infinity: to_dict() (and so save()) refuses them by value,
    in numpy arrays, flat lists, nested dicts and lists and scalars alike."""
    cert = copy.deepcopy(certs["pair_expo"])
    if where == "P array":
        cert.P = np.array(cert.P, float)
        cert.P[1, 2, 2] = bad
    elif where == "K array":
        cert.K = np.array(cert.K, float)
        cert.K[0, 0] = bad
    elif where == "kp list":
        cert.gains = dict(cert.gains, kp=[1.0, bad])
    elif where == "stiffness list":
        cert.modal = dict(cert.modal, stiffness=[bad])
    elif where == "nested list":
        cert.stats = {"history": [[1.0, 2.0], [3.0, bad]]}
    else:
        cert.decay_rate = bad
    with pytest.raises(CertificateError) as e:
        cert.to_dict()
    assert str(e.value) == f"non-finite number {bad} in a certificate"


def test_to_dict_turns_numpy_values_into_plain_json_ones(certs):
    import json
    cert = copy.deepcopy(certs["pair_expo"])
    cert.decay_rate = np.float64(0.25)
    cert.iterations = np.int64(7)
    cert.success = np.bool_(True)
    cert.stats = {"ints": np.arange(3), "flags": np.array([True, False]),
                  "f32": np.float32(0.5), "nested": [np.float64(1.5), (np.int32(2),)]}
    d = cert.to_dict()
    assert type(d["decay_rate"]) is float and d["decay_rate"] == 0.25
    assert type(d["iterations"]) is int and d["iterations"] == 7
    assert d["success"] is True
    assert d["stats"] == {"ints": [0, 1, 2], "flags": [True, False], "f32": 0.5,
                          "nested": [1.5, [2]]}
    assert [type(v) for v in d["stats"]["ints"]] == [int] * 3
    assert type(d["stats"]["nested"][0]) is float and type(d["stats"]["nested"][1][0]) is int
    assert json.loads(json.dumps(d, allow_nan=False)) == d


@pytest.mark.parametrize("value, typename", [(np.array([1 + 2j]), "complex"),
                                             ([1.0, 1j], "complex"), ({1, 2}, "set"),
                                             (np.array([object()]), "object")])
def test_to_dict_refuses_what_json_cannot_hold_by_type(certs, value, typename):
    cert = copy.deepcopy(certs["pair_expo"])
    cert.stats = {"x": value}
    with pytest.raises(CertificateError) as e:
        cert.to_dict()
    assert str(e.value) == (f"a {typename} in a certificate field: JSON holds numbers, "
                            f"strings, booleans, null, lists and objects only")


def test_verify_lets_the_schema_name_a_non_finite_field(certs):
    """verify() converts without refusing non-finite numbers (strict=False), so the
    schema names the field."""
    cert = copy.deepcopy(certs["pair_expo"])
    cert.P = np.array(cert.P, float)
    cert.P[0, 0, 0] = math.nan
    msg = _refusal(cert)
    assert "non-finite number" not in msg and "P" in msg


# ------------------------------------------------------------------- dense refusals
@pytest.fixture(scope="module")
def dense_cert():
    """The dense (LMI) certificate of a two-craft chain, with its problem dropped so
    that the stored models are the ones of record."""
    from momex_opt.certify import certify
    eq = mx.chain_equilibrium([1000.0, 1000.0], [10.0], LEO)
    cert = certify(eq, 1.5 * mx.critical_gain(eq), 2 * LEO.n, method="lmi")
    cert.problem = None
    cert.model_hash = cm.model_hash(cert.models, None, None)
    assert cert.verify()
    return cert


def test_dense_p_must_be_symmetric_by_name(dense_cert):
    c = copy.deepcopy(dense_cert)
    P = np.array(c.P, float)
    d = 1e-9 * np.abs(P).max()
    P[0, 5] += d
    c.P = P
    msg = _refusal(c)
    assert msg.startswith("P is not symmetric (max |X - X^T| = ")
    assert float(msg.split("= ")[1].rstrip(")")) == pytest.approx(d, rel=1e-3)


def test_dense_rounding_bound_overflow_is_refused_by_name(dense_cert):
    """A + B K can be small while |A| + |B| |K| overflows (1e308 cancelled by -1e308):
    the rounding bound of the closed loop is then infinite, and so refused."""
    c = copy.deepcopy(dense_cert)
    A = np.array(c.models[0]["A"], float)
    B = np.array(c.models[0]["B"], float)
    K = np.array(c.K, float)
    assert B[4, 0] == 1.0 and np.count_nonzero(B[4]) == 1
    A[4, 0] += 1e308
    K[0, 0] = -1e308
    with np.errstate(over="ignore"):
        assert np.isfinite(A + B @ K).all()
        assert not np.isfinite(np.abs(A) + np.abs(B) @ np.abs(K)).all()
    c.models = [{"A": A, "B": B}]
    c.K, c.gains = K, {"type": "matrix"}
    c.model_hash = cm.model_hash(cm._jsonable(c.models), None, None)
    assert _refusal(c) == ("the scaled closed loop's rounding bound t0 D^-1 (|A| + |B| |K|) D "
                           "overflows, refused")


@pytest.mark.parametrize("form", ["nested lists", "object array"])
def test_verify_names_a_non_finite_field_in_any_container(certs, form):
    cert = copy.deepcopy(certs["pair_expo"])
    P = np.array(cert.P, float)
    P[0, 0, 0] = math.nan
    cert.P = P.tolist() if form == "nested lists" else P.astype(object)
    msg = _refusal(cert)
    assert "non-finite number" not in msg and "P" in msg
