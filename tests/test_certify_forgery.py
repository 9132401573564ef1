"""Forged certificates that an earlier verify() accepted (found in review); each is refused.

Each forgery states something false about an exactly known model: the references are
exact rational arithmetic (fractions) and dense eigenvalues of the model rebuilt from
the stored formation.
"""

import copy
from fractions import Fraction

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import Certificate, CertificateError, certify
from momex_opt.certify.api import _problem
from momex_opt.certify.certificate import model_hash


def _rehash(c):
    c.model_hash = model_hash(c.models if c.form == "dense" else None,
                              c.modal if c.form == "modal" else None, c.problem)
    return c


def test_subnormal_P_is_refused(tmp_path):
    # unstable A (eigenvalue +1.04e-3); with P in the subnormal range the relative
    # tolerances underflowed to 0 while the residual's rounding stayed absolute
    A = np.array([[-1.0, -0.78413453], [0.0, 0.00104311]])
    assert np.linalg.eigvals(A).real.max() > 0
    P = 5e-324 * np.array([[31.0, 30.0], [30.0, 39.0]])
    for kind, rate in (("exponential", 1e-300), ("lyapunov", 0.0)):
        c = _rehash(Certificate(kind=kind, form="dense", decay_rate=rate, P=P,
                                K=np.zeros((2, 2)), models=[{"A": A, "B": np.eye(2)}],
                                scaling={"t0": 1.0, "d": [1.0, 1.0]}))
        with pytest.raises(CertificateError):
            c.verify()
        f = tmp_path / f"{kind}.json"
        c.save(f)
        with pytest.raises(CertificateError):
            Certificate.load(f).verify()


def test_cancellation_in_A_plus_BK_is_covered():
    # one state, two inputs: the floating-point A + B K is negative, the exact one positive
    rng = np.random.default_rng(3)
    while True:
        b = rng.uniform(0.5, 1, 2)
        k = np.array([1.0, -1.0]) * rng.uniform(1, 2, 2)
        k[1] = -(b[0] * k[0]) / b[1]
        B, K = b[None, :], k[:, None]
        D = float((B @ K)[0, 0])
        err = Fraction(b[0]) * Fraction(k[0]) + Fraction(b[1]) * Fraction(k[1]) - Fraction(D)
        if err > 0 and abs(D) < float(err) * 1e3:
            break
    a = -D - float(err) / 2
    acl = float((np.array([[a]]) + B @ K)[0, 0])
    exact = Fraction(a) + Fraction(b[0]) * Fraction(k[0]) + Fraction(b[1]) * Fraction(k[1])
    assert acl < 0 < exact                       # the computed loop looks stable, is not
    c = _rehash(Certificate(kind="exponential", form="dense", decay_rate=-acl / 4,
                            P=np.array([[1.0]]), K=K.copy(),
                            models=[{"A": np.array([[a]]), "B": B.copy()}],
                            scaling={"t0": 1.0, "d": [1.0]}))
    with pytest.raises(CertificateError, match="not negative definite"):
        c.verify()


@pytest.mark.parametrize("method", ["modal", "lmi"])
def test_formation_must_be_the_checked_model(method):
    orbit = mx.Orbit(radius=6800e3)
    n = orbit.n
    five = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, orbit)
    kp = 1.5 * mx.critical_gain(five)
    cert = certify(five, kp, 2 * n, method=method)
    # same gains on a chain with very unequal masses: unstable (dense eigenvalues)
    other = mx.chain_equilibrium([100.0, 5000, 100, 5000, 100], [10.0] * 4, orbit)
    assert np.linalg.eigvals(mx.inplane_matrices(other, kp, 2 * n)[0]).real.max() > 0
    forged = _rehash(copy.deepcopy(cert))
    forged.problem = _problem(other)
    _rehash(forged)
    with pytest.raises(CertificateError, match="stored formation"):
        forged.verify()
    assert cert.verify()


def test_modal_links_must_be_indices():
    orbit = mx.Orbit(radius=6800e3)
    five = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, orbit)
    cert = certify(five, 1.5 * mx.critical_gain(five), orbit.n, method="modal")
    for links in ([[0.7, 1.2], [1, 2], [2, 3], [3, 4]], [[0, 1], [1, 2], [2, 3], [3, 9]]):
        forged = copy.deepcopy(cert)
        forged.modal["links"] = links
        forged.problem = None
        _rehash(forged)
        with pytest.raises(CertificateError, match="links"):
            forged.verify()
