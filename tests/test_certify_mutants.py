"""Forgeries that pin verify()'s Lyapunov tolerance and its P > 0 test one at a time
(issue 13: the mutants "Lyapunov residual tolerance loosened 100x" and "P > 0 test
looks at the largest eigenvalue" survived the suite).

Each forgery is issued through the public API (``certify_model``), serialized with
``Certificate.to_dict`` and rebuilt with ``Certificate.from_dict`` after only ``P``
is changed, so the tests hold for any verify() that keeps the documented rule. The
references are closed forms typed here:

* A = J = [[0, 1], [-1, 0]] (a rotation, ||J||_2 = 1, balanced: scaling d = 1, t0 = 1)
  and ``P = c (I + delta S)``, ``S = diag(1, -1)``: ``J^T S + S J = [[0, 2], [2, 0]]``,
  so the Lyapunov residual ``A^T P + P A`` has largest eigenvalue ``2 c delta`` and
  ``||P||_2 = c (1 + delta)``. The documented tolerance (module docstring of
  :mod:`momex_opt.certify.certificate`) is ``1e-7 ||A||_2 ||P||_2``, so the residual
  sits on the threshold at ``2 delta = 1e-7 (1 + delta)``.
* A = diag(J, J) and ``P = c diag(1, 1, -1, -1)``: the residual is exactly zero (each
  block of P is a multiple of I, which commutes with J), so the only false statement
  is "P is positive definite"; the largest eigenvalue of P is +c.
"""

import numpy as np
import pytest

from momex_opt.certify import Certificate, CertificateError, certify_model

J = np.array([[0.0, 1.0], [-1.0, 0.0]])
S = np.diag([1.0, -1.0])
#: LYAPUNOV_RTOL of the documented rule, typed from the docstring, not imported
RTOL = 1e-7
#: threshold of 2 delta <= RTOL (1 + delta)
DELTA_STAR = RTOL / (2 - RTOL)


def _issued(A):
    """A Lyapunov certificate for x' = A x issued by the public API (K = 0)."""
    m = A.shape[0]
    cert = certify_model(A, np.zeros((m, 1)), np.zeros((1, m)), lyapunov=True)
    assert cert.kind == "lyapunov" and cert.status == "optimal"
    # the forgery below is written in SI; with d = 1 and t0 = 1 it is also the
    # nondimensional matrix the rule is stated on (J is balanced, spectral radius 1)
    assert cert.scaling["t0"] == 1.0 and np.all(np.asarray(cert.scaling["d"]) == 1.0)
    return cert


def _forge(cert, P):
    data = cert.to_dict()
    data["P"] = np.asarray(P).tolist()
    data["margins"] = {}
    return Certificate.from_dict(data)


def _residual_top(A, P):
    return float(np.linalg.eigvalsh(A.T @ P + P @ A)[-1])


@pytest.mark.parametrize("c", [1.0, 3.0e5])
def test_lyapunov_residual_just_below_threshold_is_accepted(c):
    cert = _issued(J)
    delta = 0.9 * DELTA_STAR
    P = c * (np.eye(2) + delta * S)
    # the reference: residual 2 c delta, below 1e-7 ||A||_2 ||P||_2 by 10 %
    assert _residual_top(J, P) == pytest.approx(2 * c * delta, rel=1e-6)
    assert _residual_top(J, P) < RTOL * 1.0 * c * (1 + delta)
    forged = _forge(cert, P)
    assert forged.verify() is True
    # V' = x^T R x <= 2 c delta |x|^2 <= 2 delta / (1 - delta) V: the reported growth
    # bound is that rate (plus a rounding bound ~1e-13 1/s)
    assert forged.margins["growth_bound"] == pytest.approx(2 * delta / (1 - delta), rel=1e-4)


@pytest.mark.parametrize("c", [1.0, 3.0e5])
@pytest.mark.parametrize("factor", [1.1, 3.0])
def test_lyapunov_residual_just_above_threshold_is_refused(c, factor):
    # 10 % over the documented 1e-7 ||A||_2 ||P||_2: refused by the residual check alone
    # (P = c (I + delta S) is positive definite, min eig c (1 - delta))
    cert = _issued(J)
    delta = factor * DELTA_STAR
    P = c * (np.eye(2) + delta * S)
    assert np.linalg.eigvalsh(P)[0] == pytest.approx(c * (1 - delta), rel=1e-12)
    assert _residual_top(J, P) > RTOL * 1.0 * c * (1 + delta)
    with pytest.raises(CertificateError, match="Lyapunov residual") as err:
        _forge(cert, P).verify()
    assert "positive definite" not in str(err.value)


@pytest.mark.parametrize("c", [1.0, 2.0**-20])
def test_indefinite_P_with_zero_residual_is_refused_by_the_P_check(c):
    A = np.kron(np.eye(2), J)
    cert = _issued(A)
    P = c * np.diag([1.0, 1.0, -1.0, -1.0])
    # the reference: the residual is exactly zero, P has eigenvalues -c and +c
    np.testing.assert_array_equal(A.T @ P + P @ A, np.zeros((4, 4)))
    np.testing.assert_array_equal(np.linalg.eigvalsh(P), c * np.array([-1.0, -1, 1, 1]))
    with pytest.raises(CertificateError, match="P is not positive definite") as err:
        _forge(cert, P).verify()
    assert "residual" not in str(err.value)


def test_issued_certificate_round_trips_and_verifies():
    # the unforged starting point of each forgery above is a valid certificate
    for A in (J, np.kron(np.eye(2), J)):
        cert = _issued(A)
        back = Certificate.from_dict(cert.to_dict())
        assert back.verify() is True
        np.testing.assert_allclose(back.P, cert.P, rtol=0, atol=0)
