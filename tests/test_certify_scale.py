"""Certificates at scale and across scales (issue 8, "unbounded time and memory",
"wrong refusals at scale and scaling").

References: dense ``numpy.linalg.eigvalsh`` of the coupling ``S / n^2`` built entry by
entry here (independent of :mod:`momex_opt.certify.spectrum`), dense eigenvalues of the
in-plane closed loop, the closed form ``kp_crit = lambda_max(G) + 3 n^2`` (via
:func:`momex_opt.critical_gain`, itself tested against the paper in test_stability),
and the exact Lyapunov matrix of a diagonal model.
"""

import copy

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import CertificateError, NotCertifiable, certify, \
    certify_model
from momex_opt.certify.certificate import model_hash
from momex_opt.certify.schema import MAX_MODAL_SATS
from momex_opt.certify.spectrum import enclosed_eigenvalues
from momex_opt.exceptions import InputError

ORBIT = mx.Orbit(radius=6800e3)


def _rehash(c):
    c.model_hash = model_hash(c.models if c.form == "dense" else None,
                              c.modal if c.form == "modal" else None, c.problem)
    return c


def _chain(N, spacing=10.0, masses=None):
    return mx.chain_equilibrium([1000.0] * N if masses is None else masses,
                                [spacing] * (N - 1), ORBIT)


def _dense_coupling(masses, links, w, n):
    """S / n^2 = M^-1/2 (D - W) M^-1/2 / n^2, written out here (the reference)."""
    N = len(masses)
    L = np.zeros((N, N))
    for (i, j), wij in zip(links, w):
        L[i, i] += wij
        L[j, j] += wij
        L[i, j] -= wij
        L[j, i] -= wij
    s = 1 / np.sqrt(masses)
    return L * s[:, None] * s[None, :] / n**2


def _graphs():
    rng = np.random.default_rng(8)
    n = ORBIT.n
    out = {}
    N = 200
    out["chain200"] = (np.full(N, 1000.0), [(i, i + 1) for i in range(N - 1)],
                       rng.uniform(0.1, 10, N - 1), n)
    m = rng.uniform(10, 5000, 60)
    perm = rng.permutation(60)          # a chain whose indices are shuffled
    out["shuffled"] = (m, [(int(perm[i]), int(perm[i + 1])) for i in range(59)],
                       rng.uniform(1e-3, 1, 59), n)
    # three chains, an isolated satellite and a zero-stiffness link
    links = [(0, 1), (1, 2), (3, 4), (5, 6), (6, 7), (7, 8), (2, 9)]
    w = [1.0, 2.0, 0.5, 3.0, 0.1, 1.0, 0.0]
    out["several"] = (rng.uniform(100, 2000, 11), links, np.array(w), n)
    # a ring (not a path: dense fallback) beside a chain
    ring = [(i, (i + 1) % 12) for i in range(12)] + [(12, 13), (13, 14)]
    out["ring+chain"] = (rng.uniform(100, 2000, 15), ring, rng.uniform(0.1, 5, 14), n)
    out["single"] = (np.array([1000.0]), [], np.zeros(0), n)
    return out


@pytest.mark.parametrize("name", list(_graphs()))
def test_enclosure_agrees_with_dense_eigenvalues(name):
    m, links, w, n = _graphs()[name]
    lk = np.array(links, int).reshape(-1, 2)
    lam, delta = enclosed_eigenvalues(m, lk, np.asarray(w, float), n)
    ref = np.linalg.eigvalsh(_dense_coupling(m, links, w, n))
    scale = max(float(np.abs(ref).max()), 1e-200)   # single satellite: S = 0
    # LAPACK's dense eigenvalues are within ~N eps ||S|| of the exact ones; delta is the
    # proven bound of the O(N) route: both must agree within their sum
    assert np.all(np.abs(lam - ref) <= delta + 1e-13 * scale)
    assert delta <= 1e-12 * scale            # the bound is not vacuous
    # the dense reference as candidates is accepted; a shifted one is refused
    lam2, d2 = enclosed_eigenvalues(m, lk, np.asarray(w, float), n, candidates=np.sort(ref))
    assert np.array_equal(lam2, np.sort(ref)) and d2 <= 1e-12 * scale
    if ref.size > 2:
        bad = np.sort(ref)
        bad[ref.size // 2] += 1e-6 * scale
        bad = np.sort(bad)
        with pytest.raises(CertificateError, match="modal.eigenvalues are not"):
            enclosed_eigenvalues(m, lk, np.asarray(w, float), n, candidates=bad)


def test_non_chain_component_above_the_dense_limit_is_refused_before_allocation():
    m, links, w, n = _graphs()["ring+chain"]
    with pytest.raises(CertificateError, match=r"component of 12 satellites is not a chain"
                                               r".*limit 10"):
        enclosed_eigenvalues(m, np.array(links), w, n, max_dense=10)


@pytest.mark.parametrize("N, factor", [(50, 1.2), (200, 3.0)])
def test_modal_verify_matches_dense_closed_loop(N, factor):
    eq = _chain(N)
    kp = factor * mx.critical_gain(eq)
    cert = certify(eq, kp, eq.n, method="modal")
    assert cert.verify()
    A, _ = mx.inplane_matrices(eq, kp, eq.n)
    ev = np.linalg.eigvals(A)
    # the certified rate is below the dense closed loop's -abscissa; the recorded
    # abscissa is the dense one
    assert cert.decay_rate < -ev.real.max()
    assert abs(cert.spectral_abscissa - ev.real.max()) <= 1e-9 * np.abs(ev).max()
    # an old file without modal.eigenvalues verifies too (LAPACK route)
    old = copy.deepcopy(cert)
    old.modal = {k: v for k, v in old.modal.items() if k != "eigenvalues"}
    assert _rehash(old).verify()


@pytest.fixture(scope="module")
def cert5000():
    eq = _chain(5000)
    return certify(eq, 1.2 * mx.critical_gain(eq), eq.n, method="modal")


def test_forged_link_stiffness_at_5000_is_refused(cert5000):
    # (a) with the formation stored: not the formation's modal data
    c = copy.deepcopy(cert5000)
    c.modal["stiffness"] = list(c.modal["stiffness"])
    c.modal["stiffness"][2500] *= 1.001
    with pytest.raises(CertificateError, match="not those of the stored formation"):
        _rehash(c).verify()
    # (b) users' own data (problem null): the stored eigenvalues are not the coupling's
    c.problem = None
    with pytest.raises(CertificateError, match="modal.eigenvalues are not the eigenvalues"):
        _rehash(c).verify()
    # (c) and without stored eigenvalues: the verifier's own eigenvalues of the forged
    # coupling, whose largest now exceeds kp - 3 n^2 (an unstable block)
    c.modal = {k: v for k, v in c.modal.items() if k != "eigenvalues"}
    c.modal["stiffness"][2500] = cert5000.modal["stiffness"][2500] * 50
    with pytest.raises(CertificateError, match="modal"):
        _rehash(c).verify()


def test_verify_5000_takes_the_modal_route(cert5000):
    # its speed (0.15 s measured; the old dense route 10 s) is measured in
    # benchmarks/bench_certify.py's scale table, not timed here
    assert cert5000.verify()
    assert MAX_MODAL_SATS >= 100_000


@pytest.mark.parametrize("N, factor", [(2000, 3.0), (3000, 1.1), (4000, 2.0)])
def test_stable_large_chains_are_certified(N, factor):
    # issue 8: refused before ("LMI residual not negative definite") after 13-28 s
    eq = _chain(N)
    kp = factor * mx.critical_gain(eq)
    cert = certify(eq, kp, eq.n, method="modal")
    assert cert.success and cert.verify()
    assert 0 < cert.decay_rate


@pytest.mark.parametrize("N", [3000])
def test_chains_just_below_the_critical_gain_are_refused(N):
    eq = _chain(N)
    with pytest.raises(NotCertifiable, match="not asymptotically stable"):
        certify(eq, 0.999 * mx.critical_gain(eq), eq.n, method="modal")
    with pytest.raises(NotCertifiable):
        certify(eq, 0.999 * mx.critical_gain(eq), 0.0, method="modal")


@pytest.mark.slow
def test_chain_of_10000_is_certified():
    # 10,000 craft 10 m apart: 100 km long, 50 km from the centre, inside the Hill
    # validity bound 0.05 x 6800 km = 340 km. The time it takes (goals: certify under
    # 10 s, verify under 2 s) is measured by benchmarks/bench_certify.py's scale table.
    eq = _chain(10_000)
    cert = certify(eq, 1.1 * mx.critical_gain(eq), eq.n, method="modal")
    assert cert.success and cert.verify()
    assert 0 < cert.decay_rate


# ------------------------------------------------------------------ dense, scaling
def test_stiff_diagonal_model_is_certified():
    # issue 8: "infeasible" before. Exact: eigenvalues -1e15 and -1 1/s, so every rate
    # below 1 1/s is certifiable, with P = diag(1 / (2 (1e15 - s)), 1 / (2 (1 - s)))
    A = np.diag([-1e15, -1.0])
    B, K = np.zeros((2, 1)), np.zeros((1, 2))
    cert = certify_model(A, B, K)
    assert cert.success and cert.verify()
    assert 0.5 <= cert.decay_rate < 1.0
    fixed = certify_model(A, B, K, decay_rate=0.9)
    assert fixed.verify() and fixed.decay_rate == 0.9
    for solver in ("CLARABEL", "BARTELS_STEWART"):
        assert certify_model(A, B, K, solver=solver).verify()


def test_stiff_diagonal_forgeries_are_refused():
    A = np.diag([-1e15, -1.0])
    cert = certify_model(A, np.zeros((2, 1)), np.zeros((1, 2)), decay_rate=0.9)
    for slow in (1e-3, -0.5):      # unstable; stable but slower than the claimed rate
        c = copy.deepcopy(cert)
        c.models = [{"A": np.diag([-1e15, slow]), "B": np.zeros((2, 1))}]
        with pytest.raises(CertificateError):
            _rehash(c).verify()
    c = copy.deepcopy(cert)
    c.decay_rate = 1.0 + 1e-9            # beyond the exact -abscissa 1 1/s
    with pytest.raises(CertificateError):
        _rehash(c).verify()


def test_lyapunov_with_a_decay_rate_is_refused():
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    with pytest.raises(InputError, match="decay_rate = 0.1 with lyapunov=True") as e:
        certify_model(A, np.zeros((2, 1)), np.zeros((1, 2)), lyapunov=True, decay_rate=0.1)
    assert e.value.field == "decay_rate"
    with pytest.raises(InputError, match="lyapunov") as e:
        certify_model(A, np.zeros((2, 1)), np.zeros((1, 2)), lyapunov="yes")
    assert e.value.field == "lyapunov"


@pytest.mark.parametrize("which", ["A", "B", "K"])
def test_complex_matrices_are_refused(which):
    # issue 8: A with eigenvalue +0.9 (complex) was certified by its real part
    mats = {"A": np.array([[0.9 + 1j, 0.0], [0.0, -1.0]]) if which == "A"
            else np.diag([-1.0, -2.0]),
            "B": np.eye(2) * (1 + 1j if which == "B" else 1),
            "K": -np.eye(2) * (1 + 1j if which == "K" else 1)}
    with pytest.raises(InputError, match="must be real, not complex") as e:
        certify_model(mats["A"], mats["B"], mats["K"])
    assert e.value.field == which
