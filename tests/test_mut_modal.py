"""Modal-block certificates (momex_opt.certify.modal): what the mutation run of issue 13
found unpinned.

References are independent of the modal code: the in-plane model of
``momex_opt.linear.inplane_matrices`` (Eq. 34) for the Lyapunov identity of the
assembled dense P, numpy eigenvalues of that model, and the exact critical gain
``critical_gain`` (lambda_max(G) + 3 n^2, Routh-Hurwitz, checked in test_stability).
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify.modal import pd_modal_certificate


def _unequal4(leo):
    # unequal masses and spacings: four different coupling eigenvalues, so four blocks
    # of different stiffness (and a different largest entry each)
    return mx.chain_equilibrium([300.0, 1200.0, 80.0, 500.0], [7.0, 22.0, 13.0], leo)


def test_lyapunov_blocks_are_invariants_each_scaled_to_unit_largest_entry(leo):
    eq = _unequal4(leo)
    n = eq.n
    kp = 1.05 * mx.critical_gain(eq)
    cert = pd_modal_certificate(eq, kp, 0.0)
    assert cert.kind == "lyapunov" and cert.decay_rate == 0.0 and cert.verify()
    P = np.asarray(cert.P)
    assert P.shape == (4, 4, 4)
    # every block is stored with its largest |entry| exactly 1 (nondimensional), so the
    # file's numbers are O(1) whatever a block's stiffness; the blocks differ
    np.testing.assert_array_equal(np.abs(P).max(axis=(1, 2)), np.ones(4))
    np.testing.assert_array_equal(P, np.transpose(P, (0, 2, 1)))
    assert np.all(np.linalg.eigvalsh(P)[:, 0] > 0)
    # the assembled V = x^T P x (SI) is an exact quadratic invariant of the closed loop of
    # Eq. (34) with kd = 0: A^T P + P A = 0 to round-off, on the nondimensional form
    A, _ = mx.inplane_matrices(eq, kp, 0.0)
    Pd = cert.dense_P()
    N = eq.nsats
    w = np.concatenate([np.ones(2 * N), np.full(2 * N, n)])   # x = diag(1, n) [q, q'/n]
    An = A * w[None, :] / w[:, None] / n                     # time in 1/n
    Pn = Pd * w[:, None] * w[None, :]
    R = An.T @ Pn + Pn @ An
    assert np.abs(R).max() <= 1e-9 * np.linalg.norm(An, 2) * np.linalg.norm(Pn, 2)
    assert np.linalg.eigvalsh(0.5 * (Pn + Pn.T))[0] > 0


# ------------------------------------------------------- the Eq. (45) pair, by hand
#: RATE_FRACTIONS of the module docstring, typed here
FRACTIONS = (0.99, 0.9, 0.5)


def _pair(leo):
    """Eq. (45): m = 1000, 100 kg, z = 10, -100 m. Eq. (10): alpha = m1 n^2 z1 on the
    d = 110 m link, so w = alpha / d and the coupling eigenvalues are 0 and
    w (1/m1 + 1/m2) = n^2 (z1 / d) (1 + m1 / m2) = n^2 (exactly 1 in units of n^2)."""
    return mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], leo, y=10.0)


def _blocks(kp_n2, kd_n, lam=(0.0, 1.0)):
    """The nondimensional closed-loop blocks [x, y, x'/n, y'/n] written out (Hill with
    the coupling eigenvalue lam on both axes, u = -kp q - kd q')."""
    return np.array([[[0, 0, 1, 0], [0, 0, 0, 1], [3 + l - kp_n2, 0, -kd_n, 2],
                      [0, l - kp_n2, -2, -kd_n]] for l in lam], float)


def _abscissa(eq, kp, kd):
    A, _ = mx.inplane_matrices(eq, kp, kd)
    w = np.linalg.eigvals(A)
    return float(w.real.max()), float(np.abs(w).max())


@pytest.mark.parametrize("kp_n2", [6.0, 40.0])
def test_pair_exponential_certificate_field_by_field(leo, kp_n2):
    from momex_opt.certify import certificate as cm
    eq = _pair(leo)
    n = eq.n
    kp, kd = kp_n2 * n**2, 1.0 * n
    cert = pd_modal_certificate(eq, kp, kd)
    alpha, rho = _abscissa(eq, kp, kd)
    assert cert.kind == "exponential" and cert.form == "modal" and cert.status == "optimal"
    assert cert.success is True and cert.solver == "numpy (modal blocks)"
    assert cert.spectral_abscissa == pytest.approx(alpha, abs=1e-9 * rho)
    # the first fraction verifies here: 0.99 (-alpha)
    sigma = FRACTIONS[0] * -cert.spectral_abscissa
    assert cert.decay_rate == pytest.approx(sigma, rel=1e-12)
    assert cert.message == (f"decay rate {cert.decay_rate:.6g} 1/s = "
                            f"{FRACTIONS[0]:.4g} x (-spectral abscissa)")
    assert cert.scaling == {"t0": 1.0 / n}
    assert cert.gains == {"type": "pd", "kp": [kp, kp], "kd": [kd, kd],
                          "along_track": "absolute"}
    np.testing.assert_array_equal(cert.K, [[-kp, 0, -kd, 0], [0, -kp, 0, -kd]])
    np.testing.assert_allclose(cert.modal["eigenvalues"], [0.0, 1.0], rtol=1e-12, atol=1e-12)
    assert cert.modal["masses"] == [1000.0, 100.0] and cert.modal["links"] == [[0, 1]]
    assert cert.modal["n"] == n and cert.problem is None
    assert cert.model_hash == cm.model_hash(None, cert.modal, None)
    assert cert.solve_time > 0
    # each block solves (A_k + s I)^T P_k + P_k (A_k + s I) = -D_k^-2,
    # D_k = diag(a, a, 1, 1), a = 2^-round(0.5 log2 max(|A_k[2,0]|, |A_k[3,1]|, 1))
    s = cert.decay_rate / n
    P = np.asarray(cert.P)
    for Ak, Pk in zip(_blocks(kp_n2, 1.0), P):
        a = 2.0 ** -np.round(0.5 * np.log2(max(abs(Ak[2, 0]), abs(Ak[3, 1]), 1.0)))
        Ah = Ak + s * np.eye(4)
        want = -np.diag([a**-2, a**-2, 1.0, 1.0])
        np.testing.assert_allclose(Ah.T @ Pk + Pk @ Ah, want, rtol=0, atol=1e-9 * a**-2)
        np.testing.assert_array_equal(Pk, Pk.T)
    assert cert.verify() is True


def test_pair_requested_rate_and_the_rates_refused(leo):
    from momex_opt import NotCertifiable
    eq = _pair(leo)
    n = eq.n
    kp, kd = 6.0 * n**2, 1.0 * n
    alpha, _ = _abscissa(eq, kp, kd)
    half = pd_modal_certificate(eq, kp, kd, decay_rate=0.5 * -alpha)
    assert half.decay_rate == 0.5 * -alpha
    assert half.message.startswith(f"decay rate {0.5 * -alpha:.6g} 1/s = 0.5 x")
    top = -pd_modal_certificate(eq, kp, kd).spectral_abscissa
    with pytest.raises(NotCertifiable) as err:
        pd_modal_certificate(eq, kp, kd, decay_rate=top)
    msg = (f"decay_rate {top:.6g} 1/s >= -spectral abscissa {top:.6g} 1/s: no certificate "
           f"can exist for that rate")
    assert str(err.value) == msg
    res = err.value.result
    assert res.status == "not_certifiable" and res.success is False and res.message == msg
    assert res.kind == "exponential" and res.decay_rate == 0.0
    np.testing.assert_array_equal(res.P, np.zeros((2, 4, 4)))
    assert res.spectral_abscissa == -top and res.solve_time >= 0


@pytest.mark.parametrize("kd_n", [1.0, 0.0])
def test_pair_below_the_critical_gain_is_refused(leo, kd_n):
    # Eq. (32): kc = 4 n^2 for any pair; 3.9 n^2 leaves an eigenvalue in the RHP
    from momex_opt import NotCertifiable
    eq = _pair(leo)
    n = eq.n
    with pytest.raises(NotCertifiable) as err:
        pd_modal_certificate(eq, 3.9 * n**2, kd_n * n)
    res = err.value.result
    alpha, rho = _abscissa(eq, 3.9 * n**2, kd_n * n)
    assert alpha > 0 and res.spectral_abscissa == pytest.approx(alpha, abs=1e-9 * rho)
    sa = res.spectral_abscissa
    if kd_n:
        assert str(err.value) == (f"closed loop not asymptotically stable: spectral abscissa "
                                  f"{sa:.3e} 1/s >= 0, so no decay rate sigma > 0 exists")
        assert res.kind == "exponential"
    else:
        assert str(err.value) == (f"closed loop unstable: spectral abscissa {sa:.3e} 1/s > 0 "
                                  f"(a modal block has an eigenvalue in the right "
                                  f"half-plane)")
        assert res.kind == "lyapunov"
    assert res.status == "not_certifiable" and not res.success


def test_pair_lyapunov_certificate_and_a_matrix_gain(leo):
    from momex_opt.certify.modal import modal_certificate
    from momex_opt.certify.models import pd_block_gain
    eq = _pair(leo)
    n = eq.n
    kp = 6.0 * n**2
    problem = {k: v for k, v in eq.to_dict().items() if k != "max_residual_N"}
    problem["name"] = "pair"          # the problem record certify() stores
    cert = pd_modal_certificate(eq, kp, 0.0, problem=problem)
    assert cert.kind == "lyapunov" and cert.decay_rate == 0.0 and cert.status == "optimal"
    assert cert.message == "marginal (Lyapunov) stability: V' <= 0, no decay rate"
    assert cert.problem == problem and cert.gains["kd"] == [0.0, 0.0]
    from momex_opt.certify.certificate import model_hash
    assert cert.model_hash == model_hash(None, cert.modal, problem)
    for Ak, Pk in zip(_blocks(6.0, 0.0), np.asarray(cert.P)):
        R = Ak.T @ Pk + Pk @ Ak
        assert np.abs(R).max() <= 1e-12 * np.abs(Ak).max()
        assert np.linalg.eigvalsh(Pk)[0] > 0
    # the generic entry point: a matrix gain is stored as {"type": "matrix"}
    m = modal_certificate(eq, pd_block_gain(kp, n))
    assert m.gains == {"type": "matrix"} and m.kind == "exponential" and m.verify()
    # lyapunov=True with kd > 0: P = Re(V^-H V^-1) is |V^-1 x|^2, which decays for a
    # damped diagonalizable block, so the non-strict claim still holds and verifies
    lm = modal_certificate(eq, pd_block_gain(kp, n), lyapunov=True)
    assert lm.kind == "lyapunov" and lm.decay_rate == 0.0 and lm.verify()
    np.testing.assert_array_equal(np.abs(np.asarray(lm.P)).max(axis=(1, 2)), [1.0, 1.0])


@pytest.mark.parametrize("kx_n2, ky_n2", [(40.0, 5.0), (5.0, 40.0)])
def test_pair_balance_follows_the_stiffer_axis(leo, kx_n2, ky_n2):
    # a matrix gain with different x and y stiffness: a_k = 2^-round(0.5 log2 max(|A_k[2,0]|,
    # |A_k[3,1]|, 1)) is set by the stiffer axis, 1/8 for 37..40 here (1 for the softer)
    from momex_opt.certify.modal import modal_certificate
    eq = _pair(leo)
    n = eq.n
    K1 = np.array([[-kx_n2 * n**2, 0.0, -n, 0.0], [0.0, -ky_n2 * n**2, 0.0, -n]])
    cert = modal_certificate(eq, K1)
    assert cert.kind == "exponential" and cert.verify()
    s = cert.decay_rate / n
    for lam, Pk in zip((0.0, 1.0), np.asarray(cert.P)):
        Ak = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [3 + lam - kx_n2, 0, -1, 2],
                       [0, lam - ky_n2, -2, -1]])
        a = 2.0 ** -np.round(0.5 * np.log2(max(abs(Ak[2, 0]), abs(Ak[3, 1]), 1.0)))
        assert a == 0.125
        Ah = Ak + s * np.eye(4)
        np.testing.assert_allclose(Ah.T @ Pk + Pk @ Ah, -np.diag([64.0, 64.0, 1.0, 1.0]),
                                   rtol=0, atol=1e-9 * 64)


def test_solve_time_is_the_time_of_the_call(leo):
    # solve_time (s) is measured from the call's start: between 0 and the wall time around it
    import time
    from momex_opt import NotCertifiable
    eq = _pair(leo)
    n = eq.n
    for kp_n2, kd_n in ((6.0, 1.0), (6.0, 0.0), (3.9, 1.0)):
        t0 = time.perf_counter()
        try:
            cert = pd_modal_certificate(eq, kp_n2 * n**2, kd_n * n)
        except NotCertifiable as e:
            cert = e.result
        t1 = time.perf_counter()
        assert 0 < cert.solve_time <= t1 - t0, (kp_n2, kd_n)


def test_integer_gain_is_stored_as_floats(leo):
    # K1 = [[-1, 0, -1, 0], [0, -1, 0, -1]] (1/s^2, 1/s): far above the critical gain
    from momex_opt.certify.modal import modal_certificate
    cert = modal_certificate(_pair(leo), [[-1, 0, -1, 0], [0, -1, 0, -1]])
    assert cert.K.dtype == np.float64 and cert.verify()
    np.testing.assert_array_equal(cert.K, [[-1.0, 0, -1, 0], [0, -1, 0, -1]])


def test_lyapunov_abscissa_tolerance_is_relative_to_the_spectral_radius(leo):
    # negative damping kd = -3e-9 n: the blocks' eigenvalues move right by ~1.5e-9 n, below
    # the documented 1e-9 x spectral radius (~2.4 n here, nondimensional radius ~2.4) but
    # above 1e-9 n itself: still certified (marginal, with its growth bound), not refused
    from momex_opt.certify.modal import modal_certificate
    from momex_opt.certify.models import pd_block_gain
    eq = _pair(leo)
    n = eq.n
    kp, kd = 6.0 * n**2, -3e-9 * n
    alpha, rho = _abscissa(eq, kp, kd)
    assert 1e-9 * n < alpha < 1e-9 * rho
    cert = modal_certificate(eq, pd_block_gain(kp, kd), lyapunov=True)
    assert cert.kind == "lyapunov" and cert.verify()
    assert cert.spectral_abscissa == pytest.approx(alpha, abs=1e-12 * rho)
    assert 0 < cert.margins["growth_bound"] <= 1e-3 * rho


def test_double_integrator_blocks_are_refused_both_ways(leo):
    # u = [-3 n^2 x - 2 n y', 2 n x'] cancels Hill's terms: a lone satellite becomes two
    # double integrators (all eigenvalues exactly 0, defective)
    from momex_opt import NotCertifiable
    from momex_opt.certify.modal import modal_certificate
    lone = mx.solve_equilibrium([5.0], [[0.0, 0.0, 0.0]], np.zeros((0, 2), int), leo)
    n = lone.n
    K1 = np.array([[-3 * n**2, 0.0, 0.0, -2 * n], [0.0, 0.0, 2 * n, 0.0]])
    with pytest.raises(NotCertifiable) as err:
        modal_certificate(lone, K1)
    assert str(err.value) == ("closed loop not asymptotically stable: spectral abscissa "
                              "0.000e+00 1/s >= 0, so no decay rate sigma > 0 exists")
    import warnings
    with warnings.catch_warnings():
        # V^-1 of the defective block overflows in numpy (a RuntimeWarning from
        # invariant_blocks, left alone here) before verify() refuses the non-finite P
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(NotCertifiable) as err:
            modal_certificate(lone, K1, lyapunov=True)
    assert str(err.value).startswith("no Lyapunov certificate: ")
    assert str(err.value).endswith(" (repeated or defective modes?)")
    assert err.value.result.kind == "lyapunov" and err.value.result.message == str(err.value)


def test_no_candidate_rate_verifies(leo):
    # a rate within 1e-12 of -spectral abscissa leaves no margin above rounding: refused
    # with the reason of the last failed check
    from momex_opt import NotCertifiable
    eq = _pair(leo)
    n = eq.n
    top = -pd_modal_certificate(eq, 6.0 * n**2, n).spectral_abscissa
    with pytest.raises(NotCertifiable) as err:
        pd_modal_certificate(eq, 6.0 * n**2, n, decay_rate=(1 - 1e-12) * top)
    assert str(err.value).startswith("no modal certificate verified: modal: LMI residual not "
                                     "negative definite: block ")
    assert err.value.result.status == "not_certifiable"
