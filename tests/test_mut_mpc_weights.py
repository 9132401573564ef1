"""MPCController's weight checks and the alpha_control refusal, both sides of each
tolerance (mutation survivors of issue 13, momex_opt.mpc.controller).

The rules (MPCController docstring, _weight): Q, R symmetric within 1e-12 of their
largest |entry|; R positive definite (smallest eigenvalue > 1e-12 of the largest
|entry|); Q positive semidefinite (>= -1e-12 of it). The values are typed here;
diagonal matrices have their entries as exact eigenvalues.
"""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCController

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0
ELL, N = PAIR.length_scale, PAIR.n
SX = np.array([ELL] * 4 + [ELL * N] * 4 + [ELL] * 2 + [ELL * N] * 2)


def _asym(scale, d):
    """scale * identity-like SPD matrix (12, 12) with Q[0, 1] - Q[1, 0] = d."""
    Q = scale * (np.eye(12) + 0.1 * np.eye(12, k=1) + 0.1 * np.eye(12, k=-1))
    Q[0, 1] += d
    return Q


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
def test_symmetry_tolerance_is_relative_to_the_largest_entry(scale):
    # largest |entry| = scale: 0.5e-12 scale accepted, 2e-12 scale refused
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, Q=_asym(scale, 2e-12 * scale))
    assert e.value.field == "Q"
    assert str(e.value) == (f"Q is not symmetric (largest |Q - Q'| = {2e-12 * scale:.3g}): "
                            f"a weight must be symmetric")
    ctrl = MPCController(PAIR, DT, horizon=2, Q=_asym(scale, 0.5e-12 * scale))
    Q = _asym(scale, 0.5e-12 * scale)
    np.testing.assert_array_equal(ctrl.Q, 0.5 * (Q + Q.T))      # the symmetric part is used


def test_symmetry_is_not_judged_relative_to_each_entry():
    # an asymmetry of 1e-8 of the entry itself (numpy's default rtol would pass it)
    Q = np.eye(12)
    Q[0, 1], Q[1, 0] = 0.5, 0.5 * (1 + 1e-8)
    with pytest.raises(mx.InputError, match="not symmetric") as e:
        MPCController(PAIR, DT, horizon=2, Q=Q)
    assert e.value.field == "Q"


@pytest.mark.parametrize("scale", [1.0, 1e4])
def test_R_definiteness_threshold_both_sides(scale):
    # smallest eigenvalue exactly 1e-12 of the largest entry: refused (must be >)
    R = np.diag([scale] * 5 + [1e-12 * scale])
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, R=R)
    assert e.value.field == "R"
    assert str(e.value) == (f"R is not positive definite (smallest eigenvalue "
                            f"{1e-12 * scale:.3g}): the input weight must be > 0")
    assert MPCController(PAIR, DT, horizon=2,
                         R=np.diag([scale] * 5 + [1e-9 * scale])).R[5, 5] == 1e-9 * scale


def test_R_refusal_names_the_smallest_eigenvalue():
    R = np.diag([3.0, 2.0, -0.5, 4.0, 5.0, -0.25])
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, R=R)
    assert "(smallest eigenvalue -0.5)" in str(e.value)


def test_Q_semidefinite_threshold_both_sides():
    Q = np.diag(1.0 / SX**2)
    Q[5, 5] = 0.0                                     # PSD with a zero eigenvalue: accepted
    assert MPCController(PAIR, DT, horizon=2, Q=Q).Q[5, 5] == 0.0
    scale = float(np.abs(Q).max())
    Q[5, 5] = -2e-12 * scale
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, Q=Q)
    assert e.value.field == "Q"
    assert str(e.value) == (f"Q is not positive semidefinite (smallest eigenvalue "
                            f"{-2e-12 * scale:.3g}): the state weight must be >= 0")
    Q[5, 5], Q[6, 6] = -0.5e-12 * scale, -3.0
    with pytest.raises(mx.InputError, match=r"smallest eigenvalue -3\)"):
        MPCController(PAIR, DT, horizon=2, Q=Q)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_weight_names_its_field(bad):
    for name in ("Q", "R"):
        w = np.ones(12 if name == "Q" else 6)
        w[0] = bad
        with pytest.raises(mx.InputError) as e:
            MPCController(PAIR, DT, horizon=2, **{name: w})
        assert e.value.field == name and str(e.value).startswith(name)


@pytest.mark.parametrize("f", [1 - 1e-6])
def test_alpha_control_near_n_dt_pi_is_accepted(f):
    """Near n dt = pi the z-rate rows of the held force's B vanish with sin(n dt) but the
    z-position rows do not (1 - cos -> 2): the forces still move z, and the controller is
    built. (At exactly pi the z-rate mode, eigenvalue -1 of A, has no input left: no
    stabilizing LQR exists in exact arithmetic, and whether the design survives depends
    on the rounding of sin(pi): it did on the hosts of the earlier CI runs, not on the AMD
    EPYC host of 2026-12-17, so that point is not asserted.)"""
    dt = f * math.pi / N
    ctrl = MPCController(PAIR, dt, horizon=2, alpha_control=True)
    Bz = ctrl.model.B[8:, 4:]
    big = np.abs(ctrl.model.B).max()
    assert np.abs(Bz[:2]).max() > 1e-3 * big
    assert 1e-8 * big < np.abs(Bz[2:]).max() < 1e-5 * big      # ~ |sin(n dt)| ~ 3e-6


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("off, field", [(0.0, "dt"), (1e-10, "dt"), (-1e-10, "dt"),
                                        (1e-8, "dt"), (-1e-8, "dt"),
                                        (-1e-6, "Q"), (1e-3, "Q"), (-1e-3, "Q")])
def test_lqr_failure_near_a_multiple_of_pi_names_dt(k, off, field):
    # n dt near k pi (|sin(n dt)| <= NEAR_PI_SIN = 1e-6): the held inputs cancel on the
    # out-of-plane motion there, so a failed design is dt's fault, not the weights'. Off
    # that band a failure with well-scaled weights names Q, or for n dt > pi the aliasing.
    from momex_opt.mpc.controller import NEAR_PI_SIN
    ctrl = MPCController(PAIR, (1 - 1e-6) * math.pi / N, horizon=2, alpha_control=True)
    ctrl.dt = k * (1 + off) * math.pi / N
    ndt = N * ctrl.dt
    assert (abs(math.sin(ndt)) <= NEAR_PI_SIN) == (field == "dt")
    m = ctrl.model
    Qs, Rs = ctrl.Q * np.outer(m.Sx, m.Sx), ctrl.R * np.outer(m.Su, m.Su)
    err = ctrl._lqr_failure(Qs, Rs, RuntimeError("no finite solution"))
    assert isinstance(err, mx.InputError) and "no finite solution" in str(err)
    if field == "dt":
        what = "half the orbital period" if k == 1 else f"{k} half orbital periods"
        assert err.field == "dt"
        assert str(err).startswith(f"dt = {ctrl.dt!r} s is {what} (the period is "
                                   f"{2 * math.pi / N:.6g} s) "
                                   f"to within {abs(ndt / (k * math.pi) - 1):.1e} relative "
                                   f"(n dt = {ndt!r}, sin(n dt) = {math.sin(ndt):.1e})")
    elif ndt > math.pi:
        assert err.field == "dt" and "longer than half the orbital period" in str(err)
    else:
        assert err.field == "Q" and str(err).startswith("Q: the LQR problem")


@pytest.mark.parametrize("f", [1.0, 1 + 1e-8, 1 - 1e-8, 1 + 1e-10, 2.0, 2 * (1 + 1e-8), 3.0])
@pytest.mark.parametrize("alpha_control", [True, False])
def test_near_multiples_of_pi_are_built_stable_or_refused_naming_dt(f, alpha_control):
    # whether dlqr fails, or returns an indefinite P, there depends on the last bits
    # (red team 2026-12-17: OSQP then raised a bare OSQPException on the nonconvex
    # terminal cost, and at 2 pi the refusal blamed alpha_control): either the controller
    # is built with a positive semidefinite P and a stable closed loop, or the refusal
    # names dt
    dt = f * math.pi / N
    try:
        ctrl = MPCController(PAIR, dt, horizon=2, alpha_control=alpha_control)
    except mx.InputError as e:
        assert e.field == "dt", str(e)
        assert "orbital period" in str(e)
        return
    m = ctrl.model
    assert np.abs(np.linalg.eigvals(m.A - m.B @ ctrl._Ks)).max() <= 1.0 + 1e-9


def test_an_indefinite_riccati_solution_is_refused(monkeypatch):
    # dlqr returning without raising but with an indefinite P (seen near n dt = pi) goes
    # the way of a failed design: far from pi and with well-scaled weights that names Q,
    # with the numbers of the bad solution
    import control
    real = control.dlqr

    def bad(A, B, Q, R):
        K, P, E = real(A, B, Q, R)
        P = np.array(P)
        P[0, 0] = -abs(P).max()
        return K, P, E

    monkeypatch.setattr(control, "dlqr", bad)
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2)
    assert e.value.field == "Q"
    assert "not a stabilizing solution" in str(e.value) and "smallest eigenvalue -" in str(e.value)


def test_alpha_control_at_a_whole_period_names_dt_not_the_links():
    # at n dt = 2 pi the sampled B of a held force is zero on z (1 - cos = sin = 0) for
    # any links; the links themselves move z (continuous B), so alpha_control is not
    # refused for them, and the failed design names dt
    # (since n dt > pi is refused outright, the refusal is the sampling rule's; the
    # diagnosis of a failed design there is asserted through _lqr_failure above)
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, 2 * math.pi / N, horizon=2, alpha_control=True)
    assert e.value.field == "dt" and "longer than half the orbital period" in str(e.value)
    MPCController(PAIR, 60.0, horizon=2, alpha_control=True)          # the links move z


@pytest.mark.parametrize("eq", ["pair", "five"])
@pytest.mark.parametrize("f", [0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 0.999, 0.99999])
@pytest.mark.parametrize("terminal", ["lqr", "none"])
def test_alpha_control_designs_with_their_marginal_mode_are_built(eq, f, terminal):
    # the link forces are internal: they cannot move the centre of mass out of plane, a
    # mode on the unit circle in every alpha_control design (|lambda| = 1 to a few ulps).
    # A closed-loop check that asked for |lambda| < 1 refused about half of all dt by
    # round-off, naming Q (red team 2026-12-17); only growth (> 1 + 1e-9) is refused
    e = PAIR if eq == "pair" else mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT)
    ctrl = MPCController(e, f * math.pi / e.n, horizon=2, alpha_control=True,
                         terminal=terminal)
    rho = np.abs(np.linalg.eigvals(ctrl.model.A - ctrl.model.B @ ctrl._Ks)).max()
    assert abs(rho - 1.0) <= 1e-9          # the centre of mass's out-of-plane mode
