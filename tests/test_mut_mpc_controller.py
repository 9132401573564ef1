"""MPCController: the causes named when the Riccati step fails, on both sides of each
threshold (mutation survivors of issue 13, momex_opt.mpc.controller).

python-control's ``dlqr`` is made to fail so that only the diagnosis is tested. The
scaled weights are set through the SI weights with the scales of the module docstring
of momex_opt.mpc.model, computed here: thrust in units of ``l n^2`` (l the formation's
length scale), positions in ``l``, rates in ``l n``.
"""

import math

import numpy as np
import pytest

import control

import momex_opt as mx
from momex_opt.mpc import MPCController

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
N = PAIR.n
ELL = PAIR.length_scale
ACC = ELL * N**2
SX = np.array([ELL] * 4 + [ELL * N] * 4 + [ELL] * 2 + [ELL * N] * 2)
DETAIL = "the LQR problem of (A, B, Q, R) has no stabilizing solution (forced)"


@pytest.fixture
def failing_dlqr(monkeypatch):
    def dlqr(*args, **kw):
        raise ValueError("forced")

    monkeypatch.setattr(control, "dlqr", dlqr)


def _refusal(**kw):
    kw.setdefault("dt", 60.0)
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, horizon=3, **kw)
    return e.value


def _scaled_R(r):
    """SI input weight whose scaled form is diag(r): R_s = Su R Su, Su = l n^2."""
    return np.diag(np.asarray(r, float) / ACC**2)


def test_exact_n_dt_boundary_is_not_named_too_short(failing_dlqr):
    dt = 1e-4 / N
    assert N * dt == 1e-4                        # exactly the threshold
    err = _refusal(dt=dt)
    assert err.field == "Q"
    assert str(err) == f"Q: {DETAIL}; the unstable in-plane modes must be seen by Q"
    dt = 0.999e-4 / N
    err = _refusal(dt=dt)
    assert err.field == "dt"
    assert str(err) == (f"dt = {dt:g} s is too short against the orbital time scale 1/n = "
                        f"{1 / N:.4g} s (n dt = {N * dt:.3g} < 0.0001): the discrete model is "
                        f"nearly the identity; {DETAIL}")
    assert f"1/n = {2 * math.pi / N / (2 * math.pi):.4g} s" in str(err)


def test_exact_n_dt_pi_is_not_named_aliasing(failing_dlqr):
    # exactly pi: "half the orbital period" (the held inputs cancel there), not the
    # aliasing message of n dt > pi
    dt = math.pi / N
    assert N * dt == math.pi
    err = _refusal(dt=dt)
    assert err.field == "dt" and "is half the orbital period" in str(err)
    assert "aliases" not in str(err)
    dt = 1.001 * math.pi / N
    ctrl = object.__new__(MPCController)     # the diagnosis alone: the constructor
    ctrl.equilibrium, ctrl.dt = PAIR, dt     # refuses n dt > pi before any design
    err = ctrl._lqr_failure(np.eye(2), np.eye(2), ValueError("forced"))
    assert err.field == "dt"
    assert str(err) == (f"dt = {dt:g} s is longer than half the orbital period "
                        f"{2 * math.pi / N:.6g} s (n dt = {N * dt:.3g} > pi): the sampled "
                        f"model aliases the orbital modes; {DETAIL}")


@pytest.mark.parametrize("top, ill", [(2e12, True), (0.5e12, False)])
def test_ill_conditioned_R_both_sides(failing_dlqr, top, ill):
    # with alpha_control the inputs are 4 thrusts (unit l n^2) and one link force (unit
    # F = m_max n^2 l): scaled eigenvalues 1, 3, 3, 3, top are an SI R that is positive
    # definite (a spread of top / 1e6), but the scaled spread is top / 1 (not top / 3)
    F = 1000.0 * N**2 * ELL
    R = np.diag(np.array([1.0, 3.0, 3.0, 3.0, top]) / np.array([ACC] * 4 + [F]) ** 2)
    err = _refusal(R=R, alpha_control=True)
    if ill:
        assert err.field == "R"
        assert str(err) == (f"R is ill-conditioned (eigenvalues 1..{top:.3g} in scaled units, "
                            f"ratio above 1e+12); {DETAIL}")
    else:
        assert err.field == "Q"


@pytest.mark.parametrize("c, flagged", [(4e12, True), (1e12, False), (3e-12, False),
                                        (1e-12, True)])
def test_R_against_Q_both_sides(failing_dlqr, c, flagged):
    # Q = 2 in scaled units (largest |eigenvalue| 2); R scaled = c (0.1, ..., 0.1, 1):
    # the size compared is c / 2 (largest R eigenvalue over Q's), the bounds 1e-12..1e12
    Q = np.diag(2.0 / SX**2)
    err = _refusal(Q=Q, R=_scaled_R(c * np.array([0.1] * 5 + [1.0])))
    if flagged:
        assert err.field == "R"
        assert str(err) == (f"R is {c / 2:.3g} times Q in scaled units (outside "
                            f"1/1e+12..1e+12): the weights are badly scaled against each other; "
                            f"{DETAIL}")
    else:
        assert err.field == "Q" and str(err).startswith(f"Q: {DETAIL}")
