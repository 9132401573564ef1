"""The certify entry points: synthesis, robust and dense analysis, conditioning, bad input.

Certificates found above / refused below the critical gain, save/load and tampering are
in tests/test_certify_certificate.py. References used here, none taken from the code's
own output:

* numpy eigenvalues of closed loops written out by hand (PD law ``u_i = -kp_i q_i -
  kd_i q_i'``, so ``K = [-diag(kp), -diag(kd)]`` in the state order of
  momex_opt.linear) and of the per-mode Hill blocks (CW equations plus the exchange
  coupling, Sec. III);
* the paper's critical gains Eq. (32) (4 n^2, any pair), Eq. (37) (6 n^2, three equal
  craft) and Eq. (38) ((3 + N(N-1)/2) n^2, equal chains), and for unequal chains the
  exact ``critical_gain`` (proven and checked against dense eigenvalues in
  tests/test_stability.py);
* python-control (``lqr``, ``norm(sys, 2)``), scipy (``expm``,
  ``eigvalsh_tridiagonal``), the Lyapunov equation's identity checked in numpy, the
  Hamiltonian test of the bounded-real lemma;
* the nonlinear simulator (Eq. 44) for the closed loops flown with the synthesized gains.
"""

import sys

import numpy as np
import pytest
import scipy.linalg

import momex_opt as mx
from momex_opt.certify import (CertificateError, NotCertifiable, NotStabilizable,
                               SolverNotAvailable, certify, certify_model, certify_robust,
                               full_gain, min_certified_gain, synthesize_gains)
from momex_opt.exceptions import DimensionError, InputError

from conftest import abscissa_nd, nondim

cvxpy = pytest.importorskip("cvxpy")
INSTALLED = set(cvxpy.installed_solvers())


def needs(solver):
    return pytest.mark.skipif(solver not in INSTALLED, reason=f"{solver} not installed")


CLARABEL = pytest.param("CLARABEL", marks=needs("CLARABEL"))
SCS = pytest.param("SCS", marks=needs("SCS"))


# ------------------------------------------------------------------ references
def pd_K(kp, kd, N):
    """(2N, 4N) PD gain: u = [ux0, uy0, ux1, ...] = -kp q - kd q' per satellite."""
    kp = np.broadcast_to(np.asarray(kp, float), (N,))
    kd = np.broadcast_to(np.asarray(kd, float), (N,))
    return np.hstack([-np.diag(np.repeat(kp, 2)), -np.diag(np.repeat(kd, 2))])


def sat_cols(i, N):
    """Columns of satellite i in the in-plane state [dx0, dy0, ..., dx0', dy0', ...]."""
    return [2 * i, 2 * i + 1, 2 * N + 2 * i, 2 * N + 2 * i + 1]


def nd_gain(K, n, N):
    """Gain on the state [q, q'/n] in accelerations of n^2 (time in 1/n): the model of
    conftest.nondim, whose input matrix is B itself."""
    return K * np.concatenate([np.full(2 * N, 1 / n**2), np.full(2 * N, 1 / n)])[None, :]


def hill_blocks(lam, K1, n):
    """Closed-loop 4 x 4 blocks [x, y, x', y'] per coupling eigenvalue lam (1/s^2).

    CW in-plane: x'' = 3 n^2 x + 2 n y', y'' = -2 n x'; a repulsive link pushes a
    transverse displacement outward, +lam on x and y; thrust u = K1 [x, y, x', y']."""
    A0 = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [3 * n**2, 0, 0, 2 * n], [0, 0, -2 * n, 0.0]])
    Bb = np.array([[0, 0], [0, 0], [1, 0], [0, 1.0]])
    E = np.zeros((4, 4))
    E[2, 0] = E[3, 1] = 1.0
    return (A0 + Bb @ K1)[None] + np.asarray(lam, float)[:, None, None] * E[None]


def nondim_blocks(blocks, n):
    """Blocks [x, y, x', y'] in time 1/n (eigenvalues s / n)."""
    out = blocks / n
    out[:, :2, 2:] *= n
    out[:, 2:, :2] /= n
    return out


def equal_chain_eigenvalues(N, n):
    """Coupling eigenvalues of an equal-mass, equally spaced chain, 1/s^2.

    Force balance against the tidal z'' = -n^2 z gives alpha_i = m n^2 sum_{j<=i} z_j, so
    the transverse stiffness of link i is alpha_i / (m d) = n^2 i (N - i) / 2: a weighted
    path Laplacian. Its eigenvalues are n^2 k (k+1) / 2, k = 0..N-1 (the top one is
    Eq. 38's N(N-1)/2); computed here with scipy's tridiagonal solver.
    """
    i = np.arange(1, N)
    w = i * (N - i) / 2.0
    d = np.zeros(N)
    d[:-1] += w
    d[1:] += w
    return scipy.linalg.eigvalsh_tridiagonal(d, -w) * n**2


def chain(leo, name):
    return {
        # Eq. (45)
        "pair": lambda: mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0],
                                                            leo, y=10.0),
        # Eq. (35)-(37)
        "three_equal": lambda: mx.chain_equilibrium([500.0] * 3, [10.0, 10.0], leo),
        # Eq. (47)
        "five": lambda: mx.chain_equilibrium_from_positions(
            [1000.0] * 5, [20.0, 10.0, 0.0, -10.0, -20.0], leo, y=10.0),
        # unequal masses and spacings (no closed form)
        "unequal3": lambda: mx.chain_equilibrium([300.0, 1200.0, 80.0], [7.0, 22.0], leo),
        "unequal4": lambda: mx.chain_equilibrium([300.0, 1200.0, 80.0, 500.0],
                                                 [7.0, 22.0, 13.0], leo),
    }[name]()


# ------------------------------------------------------------------ nonlinear simulation
def _inplane_state(res, eq):
    """(ntimes, 4N) in-plane deviation [dq, dq'] from the nominal positions, m and m/s."""
    nt = res.t.size
    dq = (res.hill[:, :, :2] - eq.positions[None, :, :2]).reshape(nt, -1)
    return np.hstack([dq, res.hill[:, :, 3:5].reshape(nt, -1)])


def test_synthesized_uniform_gain_holds_nonlinear_formation(paper_pair):
    eq, n, N = paper_pair, paper_pair.n, 2
    sigma = 0.5 * n
    cert = synthesize_gains(eq, sigma, structure="uniform")
    assert cert.verify() and cert.form == "modal" and cert.K.shape == (2, 4)
    K = full_gain(cert)
    # full_gain: every satellite applies the 2 x 4 gain to its own [dx, dy, dx', dy']
    assert K.shape == (2 * N, 4 * N)
    for i in range(N):
        for j in range(N):
            blk = K[np.ix_([2 * i, 2 * i + 1], sat_cols(j, N))]
            np.testing.assert_array_equal(blk, cert.K if i == j else 0.0)
    # Eq. (44) without J2 about a circular reference, with and without the Eq. (46)
    # in-plane offsets (1 cm). The difference of the two runs is the response to the
    # perturbation; at 1 cm on a 110 m pair the nonlinear terms are ~1e-4 relative.
    pert = np.zeros((N, 6))
    pert[0, 1] = pert[1, 0] = 0.01
    kw = dict(orbits=2, j2=False, reference_start="circular", samples_per_orbit=40)
    ctl = mx.StateFeedbackController(K)
    r0 = mx.simulate(eq, controller=ctl, **kw)
    r1 = mx.simulate(eq, controller=mx.StateFeedbackController(K), perturbation=pert, **kw)
    assert r0.success and r1.success
    dx = _inplane_state(r1, eq) - _inplane_state(r0, eq)
    # the linear closed loop predicts it (scipy expm of A + B K)
    A, B = mx.inplane_matrices(eq)
    pred = np.array([scipy.linalg.expm((A + B @ K) * t) @ dx[0] for t in r1.t[::10]])
    np.testing.assert_allclose(dx[::10], pred, rtol=0, atol=1e-5 * np.abs(dx[0]).max())
    # the certificate's claim V(t) <= V(0) exp(-2 sigma t) holds along the nonlinear run
    P = cert.dense_P()
    V = np.einsum("ti,ij,tj->t", dx, P, dx)
    assert np.all(V <= V[0] * np.exp(-2 * cert.decay_rate * r1.t) * (1 + 1e-6))
    assert np.abs(dx[-1]).max() < 1e-3 * np.abs(dx[0]).max()


def test_lqr_comparison_and_j2_runs(paper_pair):
    import control
    eq, n, N = paper_pair, paper_pair.n, 2
    sigma = 0.5 * n
    cert = synthesize_gains(eq, sigma, structure="decentralized")
    K = full_gain(cert)
    A, B = mx.inplane_matrices(eq)
    # stats["lqr"]: python-control's LQR with Q = I, R = I on the model in time 1/n
    # (conftest.nondim, input matrix B), mapped back to SI
    Kl, _, _ = control.lqr(nondim(A, n), B, np.eye(4 * N), np.eye(2 * N))
    K_lqr = np.asarray(cert.stats["lqr"]["K"])
    np.testing.assert_allclose(nd_gain(K_lqr, n, N), -np.asarray(Kl), rtol=1e-8, atol=1e-10)
    assert cert.stats["lqr"]["abscissa"] / n == pytest.approx(
        abscissa_nd(A + B @ K_lqr, n), rel=1e-8)
    assert cert.stats["lmi_abscissa"] / n == pytest.approx(abscissa_nd(A + B @ K, n), rel=1e-8)
    # both stabilize the linear model; the LMI gain meets the requested rate
    assert abscissa_nd(A + B @ K, n) <= -0.5 * (1 - 1e-6)
    assert abscissa_nd(A + B @ K_lqr, n) < 0
    # both hold the formation with J2 (Eq. 44, 45 deg, Eq. 46 offsets): the forced
    # response is bounded and does not grow from the second orbit to the third
    pert = np.zeros((N, 6))
    pert[0, 1] = pert[0, 2] = pert[1, 0] = 0.01
    T = 2 * np.pi / n
    for gain in (K, K_lqr):
        res = mx.simulate(eq, orbits=3, controller=mx.StateFeedbackController(gain), j2=True,
                          perturbation=pert, samples_per_orbit=40)
        assert res.success
        dev = np.abs(_inplane_state(res, eq)[:, :2 * N]).max(axis=1)
        second, third = dev[(res.t > T) & (res.t <= 2 * T)].max(), dev[res.t > 2 * T].max()
        assert third < 1.0 and third <= 1.02 * second
    # control case: PD below Eq. (32)'s 4 n^2 diverges in the same setting
    res = mx.simulate(eq, orbits=2, controller=mx.PDController(kp=3.8 * n**2, kd=n), j2=False,
                      perturbation=pert, reference_start="circular", samples_per_orbit=40,
                      collision_distance=None, beam_clearance=None)
    dev = np.abs(_inplane_state(res, eq)[:, :2 * N]).max(axis=1)
    assert dev[-1] > 10 * dev[0]


# ------------------------------------------------------------------ min_certified_gain
@pytest.mark.parametrize("name, kc_n2", [("pair", 4.0),          # Eq. (32)
                                         ("three_equal", 6.0),   # Eq. (37)
                                         ("five", 13.0),         # Eq. (38), N = 5
                                         ("unequal4", None)])    # exact critical_gain
@pytest.mark.parametrize("solver", [None, CLARABEL])
def test_min_certified_gain_is_critical_gain(leo, name, kc_n2, solver):
    eq = chain(leo, name)
    n = eq.n
    kc = kc_n2 * n**2 if kc_n2 is not None else mx.critical_gain(eq)
    assert mx.critical_gain(eq) == pytest.approx(kc, rel=1e-12)
    rtol = 1e-3
    k = min_certified_gain(eq, n, 0.5 * kc, 2 * kc, rtol=rtol, solver=solver)
    # bisection keeps lo refused and hi certified, so kc <= k <= kc / (1 - rtol)
    assert kc < k <= kc / (1 - rtol)


def test_min_certified_gain_bad_brackets(leo):
    eq = chain(leo, "three_equal")
    kc = 6.0 * eq.n**2
    with pytest.raises(InputError, match="kd") as e:
        min_certified_gain(eq, 0.0, 0.5 * kc, 2 * kc)
    assert e.value.field == "kd"
    with pytest.raises(InputError, match="already certified") as e:
        min_certified_gain(eq, eq.n, 1.1 * kc, 2 * kc)
    assert e.value.field == "lo"
    with pytest.raises(InputError, match="not certified") as e:
        min_certified_gain(eq, eq.n, 0.5 * kc, 0.9 * kc)
    assert e.value.field == "hi"


# ------------------------------------------------------------------ bad input
@pytest.fixture
def three(leo):
    eq = chain(leo, "three_equal")
    A, B = mx.inplane_matrices(eq)
    return eq, A, B, pd_K(10 * eq.n**2, eq.n, 3)


@pytest.mark.parametrize("edit, exc, field, match", [
    (lambda A, B, K: (A[:, :11], B, K), DimensionError, "A", r"\(12, 11\): must be square"),
    (lambda A, B, K: (A[0], B, K), DimensionError, "A", "must be square"),
    (lambda A, B, K: (A, B[:11], K), DimensionError, "B", r"expected \(12, ninputs\)"),
    (lambda A, B, K: (A, B, K.T), DimensionError, "K", r"expected \(6, 12\)"),
    (lambda A, B, K: (A, B, K[:, :10]), DimensionError, "K", r"expected \(6, 12\)"),
    (lambda A, B, K: (A, B, None), InputError, "K", "K is required"),
    (lambda A, B, K: ([A, A], [B], K), InputError, "B", "2 A vertices but 1 B"),
    (lambda A, B, K: ([A, A[:8, :8]], [B, B[:8]], K), DimensionError, "A", "all vertices"),
    (lambda A, B, K: (A * np.nan, B, K), InputError, "A", "non-finite"),
])
def test_certify_model_bad_shapes(three, edit, exc, field, match):
    _, A, B, K = three
    with pytest.raises(exc, match=match) as e:
        certify_model(*edit(A, B, K))
    assert e.value.field == field


def test_certify_model_bad_scaling(three):
    _, A, B, K = three
    with pytest.raises(InputError, match="scaling") as e:
        certify_model(A, B, K, scaling="unit")
    assert e.value.field == "scaling"


@pytest.mark.parametrize("kp, kd, exc, field", [
    ([1e-5, 1e-5], 1e-3, DimensionError, "kp"),            # two gains, three satellites
    (np.full((3, 1), 1e-5), 1e-3, DimensionError, "kp"),
    (1e-5, [1e-3] * 4, DimensionError, "kd"),
    (1e-5, -1e-3, InputError, "kd"),                       # kd >= 0
    (1e-5, [1e-3, 0.0, 1e-3], InputError, "kd"),           # kd = 0 on some only
])
def test_certify_bad_gains(three, kp, kd, exc, field):
    eq = three[0]
    with pytest.raises(exc, match=field) as e:
        certify(eq, kp, kd)
    assert e.value.field == field


def test_certify_bad_options(three):
    eq = three[0]
    n = eq.n
    kp = 10 * n**2
    with pytest.raises(InputError, match="must be an Equilibrium") as e:
        certify(eq.to_dict(), kp, n)
    assert e.value.field == "equilibrium"
    with pytest.raises(InputError, match="decay_rate given with kd = 0") as e:
        certify(eq, kp, 0.0, decay_rate=0.1 * n)
    assert e.value.field == "decay_rate"
    with pytest.raises(InputError, match="decay_rate") as e:
        certify(eq, kp, n, decay_rate=-0.1 * n)
    assert e.value.field == "decay_rate"
    for kw in ({"kp": [kp, 1.1 * kp, kp], "kd": n}, {"kp": kp, "kd": [n, 2 * n, n]},
               {"kp": kp, "kd": n, "along_track": "relative"}):
        with pytest.raises(InputError, match="method='modal' needs uniform") as e:
            certify(eq, method="modal", **kw)
        assert e.value.field == "method"
    with pytest.raises(InputError, match="method") as e:
        certify(eq, kp, n, method="dense")
    assert e.value.field == "method"
    with pytest.raises(InputError, match="along_track") as e:
        certify(eq, kp, n, along_track="mean")
    assert e.value.field == "along_track"


def test_relative_along_track_refused(three):
    eq = three[0]
    n = eq.n
    kp = 10 * n**2
    # the reason: each chain's along-track drift is a neutral mode, a defective double
    # eigenvalue 0 (computed to ~sqrt(eps)); the closed-loop matrix is singular
    A, _ = mx.inplane_matrices(eq, kp, n, along_track="relative")
    An = nondim(A, n)
    assert np.linalg.svd(An, compute_uv=False).min() < 1e-12 * np.linalg.norm(An, 2)
    assert np.sort(np.abs(np.linalg.eigvals(An)))[1] < 1e-6
    with pytest.raises(NotCertifiable, match="along_track='relative'") as e:
        certify(eq, kp, n, along_track="relative")
    assert not e.value.result.success
    back = certify(eq, kp, n, along_track="relative", check=False)
    assert not back.success and back.status == "not_certifiable"
    with pytest.raises(CertificateError):
        back.verify()


def test_unknown_or_missing_solver(three, monkeypatch):
    eq, A, B, K = three
    n = eq.n
    kp = 10 * n**2
    calls = [lambda s: certify(eq, [kp, 1.1 * kp, kp], n, solver=s),      # dense route
             lambda s: certify(eq, kp, n, method="lmi", solver=s),
             lambda s: certify_model(A, B, K, solver=s),
             lambda s: certify_robust([eq, eq], kp, n, solver=s),
             lambda s: synthesize_gains(eq, 0.1 * n, solver=s),
             lambda s: synthesize_gains(eq, 0.1 * n, structure="full", solver=s)]
    for call in calls:
        with pytest.raises(SolverNotAvailable, match="'NOPE' is not installed") as e:
            call("NOPE")
        assert e.value.field == "solver" and isinstance(e.value, InputError)
    with pytest.raises(SolverNotAvailable, match="semidefinite"):
        certify(eq, kp, n, method="lmi", solver="OSQP")
    with pytest.raises(InputError, match="must be a solver name"):
        certify(eq, kp, n, method="lmi", solver=3)
    # the closed form is for one model with kd > 0 only
    for call in (lambda: certify(eq, kp, 0.0, method="lmi", solver="BARTELS_STEWART"),
                 lambda: certify_robust([eq, eq], kp, n, solver="BARTELS_STEWART"),
                 lambda: synthesize_gains(eq, 0.1 * n, solver="BARTELS_STEWART")):
        with pytest.raises(InputError, match="BARTELS_STEWART") as e:
            call()
        assert e.value.field == "solver"
    # cvxpy missing: the LMI routes say so; the modal route and verify need numpy only
    cert = certify(eq, kp, n, method="modal")
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(SolverNotAvailable, match="cvxpy is not installed"):
        certify_model(A, B, K, solver="CLARABEL")
    assert cert.verify()
    assert certify(eq, kp, n).verify()


def test_not_stabilizable():
    # x1' = x1 (unstable), x2' = -x2 + u: the unstable mode is uncontrollable (PBH)
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(NotStabilizable, match="uncontrollable") as e:
        synthesize_gains((A, B), 0.1, structure="full")
    assert isinstance(e.value, InputError) and e.value.field == "B"
    # a stable but slow uncontrollable mode (-0.1) cannot be pushed below -0.5
    with pytest.raises(NotStabilizable, match="uncontrollable"):
        synthesize_gains((np.diag([-0.1, 0.0]), B), 0.5, structure="full")
    # made controllable by the coupling A[0, 1], the same request succeeds
    Ac = np.array([[1.0, 1.0], [0.0, -1.0]])
    cert = synthesize_gains((Ac, B), 0.1, structure="full")
    assert cert.verify()
    assert np.linalg.eigvals(Ac + B @ cert.K).real.max() <= -0.1 * (1 - 1e-6)


def test_synthesis_bad_options(three):
    eq, A, B, _ = three
    n = eq.n
    for kw, exc, field in [({"structure": "block"}, InputError, "structure"),
                           ({"objective": "h3"}, InputError, "objective"),
                           ({"objective": "h2"}, InputError, "objective"),   # uniform: gain
                           ({"structure": "full", "disturbance": np.ones((5, 2))},
                            DimensionError, "disturbance"),
                           ({"structure": "full", "disturbance": np.ones(12)},
                            DimensionError, "disturbance"),
                           ({"control_weight": 0.0}, InputError, "control_weight")]:
        with pytest.raises(exc, match=field) as e:
            synthesize_gains(eq, 0.1 * n, **kw)
        assert e.value.field == field
    with pytest.raises(InputError, match="decay_rate") as e:
        synthesize_gains(eq, 0.0)
    assert e.value.field == "decay_rate"
    with pytest.raises(InputError, match="needs an Equilibrium") as e:
        synthesize_gains((A, B), 0.1 * n)          # structure "uniform" needs a formation
    assert e.value.field == "structure"
    with pytest.raises(InputError, match="Equilibrium or a tuple") as e:
        synthesize_gains(A, 0.1 * n, structure="full")
    assert e.value.field == "model"
    with pytest.raises(DimensionError, match="square"):
        synthesize_gains((A[:, :5], B), 0.1 * n, structure="full")


def test_robust_bad_input(three, leo):
    eq = three[0]
    n = eq.n
    for args, field in [(([], 1e-5, n), "equilibria"),
                        (([eq, chain(leo, "pair")], 1e-5, n), "equilibria"),
                        (([eq, eq.to_dict()], 1e-5, n), "equilibria[1]"),
                        (([eq, eq], 1e-5, 0.0), "kd"),
                        (([eq, eq], [1e-5] * 2, n), "kp")]:
        with pytest.raises(InputError) as e:
            certify_robust(*args)
        assert e.value.field == field


# ------------------------------------------------------------------ conditioning
# What the solvers do on the raw SI matrices was found by experiment (cvxpy 1.9.3,
# Clarabel 0.11.1, SCS 3.3.2); the tests state it. A failure on the raw problem is a
# numerical one: the closed loops are Hurwitz (numpy), so by Lyapunov's theorem the
# exponential LMI is feasible at every rate below -abscissa.
def _eq47(radius):
    orbit = mx.Orbit(radius=radius)
    return mx.chain_equilibrium_from_positions([1000.0] * 5, [20.0, 10.0, 0.0, -10.0, -20.0],
                                               orbit, y=10.0)


def _raw_case(radius, kd_n):
    eq = _eq47(radius)
    n = eq.n
    A, B = mx.inplane_matrices(eq)            # open loop, SI
    K = pd_K(13.5 * n**2, kd_n * n, 5)
    return eq, A, B, K


def test_raw_si_model_scs_fails_scaled_succeeds():
    """Eq. (47), kp = 13.5 n^2, kd = n, LEO (n^2 = 1.27e-6 1/s^2).

    The closed loop is Hurwitz (numpy), so by Lyapunov's theorem the exponential LMI is
    feasible at every rate below -abscissa. On the raw SI matrices SCS nevertheless
    ends "unbounded" at every rate tried; balanced (scaling="auto") or in formation
    units (certify on the Equilibrium), it certifies. (CLARABEL solves this raw problem:
    see the GEO case below for where it breaks.)
    """
    eq, A, B, K = _raw_case(6800e3, 1.0)
    n = eq.n
    alpha = abscissa_nd(A + B @ K, n) * n
    assert alpha < 0
    raw = certify_model(A, B, K, scaling="none", check=False, solver="SCS")
    assert not raw.success and raw.status != "optimal"
    with pytest.raises(CertificateError):
        raw.verify()
    with pytest.raises(NotCertifiable, match="no certificate"):
        certify_model(A, B, K, scaling="none", solver="SCS")
    for cert in (certify_model(A, B, K, scaling="auto", solver="SCS"),
                 certify(eq, 13.5 * n**2, n, method="lmi", solver="SCS")):
        assert cert.verify() and cert.solver == "SCS"
        assert 0.5 * -alpha <= cert.decay_rate < -alpha


@pytest.mark.parametrize("solver", [CLARABEL, SCS])
def test_raw_si_model_fails_at_geo_scaled_succeeds(solver):
    """The same case on a geostationary-radius orbit (n^2 = 5.3e-9 1/s^2): both solvers
    fail on the raw matrices at every rate of the search (CLARABEL "infeasible", SCS
    "unbounded"), both succeed after scaling, with the rate 0.99 (-abscissa)."""
    eq, A, B, K = _raw_case(42164e3, 1.0)
    n = eq.n
    assert n**2 < 1e-8
    alpha = abscissa_nd(A + B @ K, n) * n
    assert alpha < 0
    raw = certify_model(A, B, K, scaling="none", check=False, solver=solver)
    assert not raw.success and raw.status in ("infeasible", "unbounded", "infeasible_inaccurate",
                                              "unbounded_inaccurate", "optimal_inaccurate",
                                              "solver_error")
    for cert in (certify_model(A, B, K, solver=solver),
                 certify(eq, 13.5 * n**2, n, method="lmi", solver=solver)):
        assert cert.verify() and cert.solver == solver
        assert cert.decay_rate == pytest.approx(0.99 * -alpha, rel=1e-6)


@pytest.mark.parametrize("solver", [CLARABEL, pytest.param("SCS", marks=[needs("SCS"),
                                                                         pytest.mark.slow])])
def test_raw_si_lyapunov_lmi_is_inaccurate(solver):
    """kd = 0 (marginal LMI, all eigenvalues imaginary), Eq. (47) at LEO: on the raw SI
    matrices the conic solver may end "optimal_inaccurate" (as in the CI runs up to
    2026-12-17), and then the certificate comes only from the numpy fallback
    (eigenvector invariant), never from the inaccurate P; if it ends "optimal"
    (Clarabel 0.11.1 with cvxpy 1.9.4), its own P is used and verifies. Balanced, the
    solver's own P verifies."""
    eq, A, B, K = _raw_case(6800e3, 0.0)
    n = eq.n
    assert np.abs(np.linalg.eigvals(nondim(A + B @ K, n)).real).max() < 1e-9   # conservative
    raw = certify_model(A, B, K, lyapunov=True, scaling="none", solver=solver)
    assert raw.verify() and raw.kind == "lyapunov"
    assert raw.stats["status"] in ("optimal", "optimal_inaccurate")
    if raw.stats["status"] == "optimal_inaccurate":
        assert raw.solver.startswith("numpy")
    else:
        assert raw.solver == solver
    scaled = certify_model(A, B, K, lyapunov=True, scaling="auto", solver=solver)
    assert scaled.verify() and scaled.solver == solver and scaled.stats["status"] == "optimal"


# ------------------------------------------------------------------ synthesis
COMBOS = [("uniform", "gain"), ("decentralized", "gain"), ("decentralized", "h2"),
          ("decentralized", "hinf"), ("full", "gain"), ("full", "h2"), ("full", "hinf")]


def _hinf_below(Acl, Bw, C, gamma):
    """Bounded-real lemma (D = 0, Acl Hurwitz): ||C (sI - Acl)^-1 Bw||_inf < gamma iff the
    Hamiltonian [[Acl, Bw Bw^T / gamma^2], [-C^T C, -Acl^T]] has no imaginary eigenvalue."""
    H = np.block([[Acl, Bw @ Bw.T / gamma**2], [-C.T @ C, -Acl.T]])
    return np.abs(np.linalg.eigvals(H).real).min() > 1e-8 * np.abs(H).max()


@pytest.mark.parametrize("structure, objective", COMBOS)
@pytest.mark.parametrize("name", ["pair", "unequal3"])
def test_synthesis_structures_and_objectives(leo, name, structure, objective):
    import control
    eq = chain(leo, name)
    n, N = eq.n, eq.nsats
    sigma = 0.5 * n
    cert = synthesize_gains(eq, sigma, structure=structure, objective=objective)
    assert cert.verify() and cert.success
    # issued at 0.98 sigma for a strict margin (synthesize_gains docstring)
    assert cert.decay_rate == pytest.approx(0.98 * sigma, rel=1e-12)
    K = full_gain(cert)
    A, B = mx.inplane_matrices(eq)
    # the requested rate is met: numpy eigenvalues (non-strict LMI solved to ~1e-8)
    assert abscissa_nd(A + B @ K, n) <= -0.5 * (1 - 1e-6)
    if structure == "uniform":
        assert cert.form == "modal" and cert.K.shape == (2, 4)
    if structure == "decentralized":
        assert K.shape == (2 * N, 4 * N)
        for i in range(N):
            for j in range(N):
                blk = K[np.ix_([2 * i, 2 * i + 1], sat_cols(j, N))]
                if i == j:
                    assert np.abs(blk).max() > 0
                else:
                    np.testing.assert_array_equal(blk, 0.0)
    # the objective is a true bound, checked on the model in time 1/n (nondimensional,
    # z = [x; u] with control_weight 1, disturbance = B)
    Kn = nd_gain(K, n, N)
    An = nondim(A, n) + B @ Kn
    C = np.vstack([np.eye(4 * N), Kn])
    obj = cert.stats["synthesis"]["objective"]
    if objective == "gain":                       # ||Y|| <= sqrt t, ||K|| <= ||Y|| (Q >= I)
        if structure == "uniform":
            assert np.linalg.norm(nd_gain(K, n, N)[:2, sat_cols(0, N)], 2) <= np.sqrt(obj) \
                * (1 + 1e-6)
        else:
            assert np.linalg.norm(Kn, 2) <= np.sqrt(obj) * (1 + 1e-6)
    elif objective == "h2":
        h2 = control.norm(control.ss(An, B, C, 0), p=2)
        assert h2 <= np.sqrt(obj) * (1 + 1e-6)
    else:
        assert _hinf_below(An, B, C, obj * (1 + 1e-6))
        # consistent with a frequency sweep, a lower bound of the same norm (the LMI bound
        # is loose, ~10x here, because of the Q >= I normalization)
        peak = max(np.linalg.svd(C @ np.linalg.solve(1j * w * np.eye(4 * N) - An, B),
                                 compute_uv=False)[0] for w in np.logspace(-2, 2, 200))
        assert 0 < peak <= obj


def test_uniform_synthesis_large_chain(leo):
    """One 2 x 4 gain from 4 x 4 LMIs at the extreme coupling eigenvalues, N = 200."""
    N = 200
    eq = mx.chain_equilibrium([1000.0] * N, [10.0] * (N - 1), leo)
    n = eq.n
    sigma = 0.5 * n
    cert = synthesize_gains(eq, sigma, structure="uniform")
    assert cert.verify() and cert.K.shape == (2, 4)
    lam = equal_chain_eigenvalues(N, n)
    k = np.arange(N)
    np.testing.assert_allclose(lam / n**2, k * (k + 1) / 2, rtol=1e-12, atol=1e-9)
    blocks = hill_blocks(lam, cert.K, n)
    abscissa = np.linalg.eigvals(nondim_blocks(blocks, n)).real.max()
    assert abscissa <= -0.5 * (1 - 1e-6)
    assert "lqr" not in cert.stats                # 800 states: comparison skipped (> 200)


# ------------------------------------------------------------------ robust
def _vertices(leo):
    # three-craft chains, first mass 400/600 kg, first gap 8/12 m (others fixed)
    return [mx.chain_equilibrium([m1, 100.0, 300.0], [s1, 12.0], leo)
            for m1 in (400.0, 600.0) for s1 in (8.0, 12.0)]


@pytest.mark.parametrize("solver", [None, SCS])
def test_robust_certificate(leo, solver):
    verts = _vertices(leo)
    n = leo.n
    kcs = np.array([mx.critical_gain(e) for e in verts])
    assert np.ptp(kcs) > 0.05 * kcs.max()         # the vertices really differ
    kp, kd = 1.3 * kcs.max(), n
    cert = certify_robust(verts, kp, kd, solver=solver)
    assert cert.verify() and len(cert.models) == 4
    alphas = []
    for e, Acl in zip(verts, cert.closed_loops()):
        A, B = mx.inplane_matrices(e)
        np.testing.assert_allclose(Acl, A + B @ pd_K(kp, kd, 3), rtol=0, atol=1e-17)
        alphas.append(abscissa_nd(A + B @ pd_K(kp, kd, 3), n))
    alphas = np.array(alphas)
    assert np.all(alphas < 0)                     # every vertex Hurwitz (numpy)
    assert 0 < cert.decay_rate / n <= -alphas.max()
    # one P for the convex hull: the centroid's closed loop satisfies the same LMI
    d, t0 = np.asarray(cert.scaling["d"]), cert.scaling["t0"]
    Am = sum(cert.closed_loops()) / 4
    Amn = t0 * Am * d[None, :] / d[:, None]
    Pn = cert.P * d[:, None] * d[None, :]
    R = Amn.T @ Pn + Pn @ Amn + 2 * cert.decay_rate * t0 * Pn
    assert np.linalg.eigvalsh(0.5 * (R + R.T)).max() < 0


def test_robust_refuses_unstable_vertex(leo):
    verts = _vertices(leo)
    n = leo.n
    kcs = np.array([mx.critical_gain(e) for e in verts])
    kp = 0.5 * (kcs.min() + kcs.max())
    unstable = [abscissa_nd(mx.inplane_matrices(e, kp, n)[0], n) > 0 for e in verts]
    assert any(unstable) and not all(unstable)
    with pytest.raises(NotCertifiable, match="spectral abscissa") as e:
        certify_robust(verts, kp, n)
    assert not e.value.result.success
    # the stable vertices alone are certified
    stable = [v for v, u in zip(verts, unstable) if not u]
    assert certify_robust(stable, kp, n).verify()


# ------------------------------------------------------------------ closed form vs conic
@pytest.mark.parametrize("solver, rtol", [pytest.param("CLARABEL", 1e-6, marks=needs("CLARABEL")),
                                          pytest.param("SCS", 1e-5, marks=needs("SCS"))])
@pytest.mark.parametrize("name", ["unequal3", "unequal4", "five"])
def test_bartels_stewart_matches_conic_solver(leo, name, solver, rtol):
    eq = chain(leo, name)
    n, N = eq.n, eq.nsats
    kp = mx.critical_gain(eq) * np.linspace(1.2, 1.6, N)
    kd = n * np.linspace(0.8, 1.5, N)
    A, B = mx.inplane_matrices(eq)
    Acl = A + B @ pd_K(kp, kd, N)
    sigma = 0.5 * -abscissa_nd(Acl, n) * n
    bs = certify(eq, kp, kd, decay_rate=sigma, solver="BARTELS_STEWART")
    cv = certify(eq, kp, kd, decay_rate=sigma, solver=solver)
    assert bs.verify() and cv.verify()
    assert bs.form == cv.form == "dense" and bs.solver == "BARTELS_STEWART" and cv.solver == solver
    assert bs.decay_rate == cv.decay_rate == pytest.approx(sigma, rel=1e-12)
    # the closed form: (Acl + sigma I)^T P + P (Acl + sigma I) = -D^-2 / t0 in SI, i.e.
    # the Lyapunov equation with right-hand side -I in the scaled coordinates
    d, t0 = np.asarray(bs.scaling["d"]), bs.scaling["t0"]
    As = Acl + sigma * np.eye(4 * N)
    Pn = bs.P * d[:, None] * d[None, :]
    Ans = t0 * As * d[None, :] / d[:, None]
    np.testing.assert_allclose(Ans.T @ Pn + Pn @ Ans, -np.eye(4 * N), rtol=0,
                               atol=1e-10 * np.linalg.norm(Pn))
    # the conic minimizer of trace P is the same matrix (lmi.py docstring)
    scale = np.linalg.norm(Pn)
    Pcv = cv.P * d[:, None] * d[None, :]
    assert np.linalg.norm(Pcv - Pn) <= rtol * scale
    assert np.trace(Pn) <= np.trace(Pcv) * (1 + rtol)


# ------------------------------------------------------------------ modal, large N
def test_modal_route_thousand_craft(leo):
    N = 1000
    eq = mx.chain_equilibrium([1000.0] * N, [10.0] * (N - 1), leo)
    n = eq.n
    kc = (3 + N * (N - 1) / 2) * n**2               # Eq. (38)
    assert mx.critical_gain(eq) == pytest.approx(kc, rel=1e-9)
    kp, kd = 1.2 * kc, n
    cert = certify(eq, kp, kd, method="modal")
    assert cert.verify() and cert.form == "modal" and cert.P.shape == (N, 4, 4)
    assert cert.nstates == 4 * N
    # spectral abscissa from the Hill blocks of the closed-form coupling eigenvalues
    blocks = hill_blocks(equal_chain_eigenvalues(N, n), np.array([[-kp, 0, -kd, 0],
                                                                  [0, -kp, 0, -kd]]), n)
    alpha = np.linalg.eigvals(nondim_blocks(blocks, n)).real.max()
    assert alpha < 0
    assert cert.spectral_abscissa / n == pytest.approx(alpha, rel=1e-8)
    assert 0.5 * -alpha <= cert.decay_rate / n < -alpha
    # and refused below Eq. (38)
    with pytest.raises(NotCertifiable, match="spectral abscissa"):
        certify(eq, 0.99 * kc, kd, method="modal")
