"""MPCController (issue 10) against independent references.

* With no active constraint, the first MPC move is the finite-horizon LQR law of a
  Riccati recursion written here in numpy on a ZOH model built here with
  ``scipy.linalg.expm`` (independent of momex_opt.mpc and of linear.discretize).
* In closed loop (nonlinear simulation, J2) the applied thrust, read from
  ``SimulationResult.thrust``, stays within the bound at every sample.
* A QP stopped at one iteration is logged and the fallback acts.
"""

import numpy as np
import pytest
import scipy.linalg

import momex_opt as mx
from momex_opt.mpc import LOG_FIELDS, STATUSES, MPCController, state_vector
from momex_opt.sim import PDController, SimContext, simulate

ORBIT = mx.Orbit(radius=6800e3)
#: Eq. (45): m = (1000, 100) kg, z* = (10, -100) m, y* = 10 m
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0
#: OSQP far tighter than the controller's defaults (the alpha-controlled terminal weight
#: spans eigenvalues 3e4..3e11 in scaled units, so 1e-8 is about what ADMM reaches)
TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-8, "max_iter": 100000}


def pert(scale=1.0):
    """Eq. (46) offsets times ``scale``, shape (2, 6)."""
    p = np.zeros((2, 6))
    p[0, 1], p[0, 2], p[1, 0] = 0.01, 0.01, 0.01
    return p * scale


def hill_of(eq, p):
    h = np.zeros((eq.nsats, 6))
    h[:, :3] = eq.positions
    return h + p


def zoh(A, B, dt):
    """Zero-order hold by the block exponential (Van Loan), the reference model."""
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx], M[:nx, nx:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:]


def reference_model(eq, alpha_control):
    """SI continuous model in the controller's state order, from momex_opt.linear."""
    N = eq.nsats
    Ai, Bi = mx.inplane_matrices(eq)
    Ao, Bo = mx.outofplane_matrices(eq)
    Bo = Bo[:, N:] if alpha_control else Bo[:, :N]
    return scipy.linalg.block_diag(Ai, Ao), scipy.linalg.block_diag(Bi, Bo)


def riccati_first_gain(A, B, Q, R, H, P_terminal):
    """K_0 of the finite-horizon LQR by the backward Riccati recursion."""
    P = P_terminal
    for _ in range(H):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
    return K


def si_weights(eq, alpha_control):
    """Q, R in SI: 1/(1 cm)^2 on positions, 1/(1 mm/s)^2 on rates, thrust per (1e-6 m/s^2)^2."""
    N, L = eq.nsats, eq.nlinks
    q = np.concatenate([np.full(2 * N, 1e4), np.full(2 * N, 1e6), np.full(N, 1e4),
                        np.full(N, 1e6)])
    r = np.concatenate([np.full(2 * N, 1e12),
                        np.full(L, 1e4) if alpha_control else np.full(N, 1e12)])
    return np.diag(q), np.diag(r)


@pytest.mark.parametrize("alpha_control", [False, True])
@pytest.mark.parametrize("terminal, H", [("none", 8), ("lqr", 20)])
def test_first_move_is_finite_horizon_lqr(alpha_control, terminal, H):
    eq = PAIR
    Q, R = si_weights(eq, alpha_control)
    # the exchange-force model with the LQR terminal cost at H = 20: on the AMD EPYC host
    # of 2026-12-17 OSQP did not meet eps_abs 1e-10 / eps_rel 1e-8 in 1e5 iterations
    # (it had on the earlier hosts; the data differ there in the last bits); at eps_rel
    # 1e-7 it stops "solved" 3.5e-3 of the move from the Riccati gain
    hard = alpha_control and terminal == "lqr"
    opts, tol = (dict(TIGHT, eps_rel=1e-7), 1e-2) if hard else (TIGHT, 1e-5)
    ctrl = MPCController(eq, DT, horizon=H, Q=Q, R=R, terminal=terminal,
                         alpha_control=alpha_control, solver_options=opts)
    A, B = zoh(*reference_model(eq, alpha_control), DT)
    P_end = (np.zeros_like(Q) if terminal == "none"
             else scipy.linalg.solve_discrete_are(A, B, Q, R))
    K0 = riccati_first_gain(A, B, Q, R, H, P_end)
    x = state_vector(eq, hill_of(eq, pert(10.0)))
    res = ctrl.solve(x)
    assert res.status == "solved"
    u_mpc, u_lqr = ctrl.first_input(res), -K0 @ x
    # OSQP at eps_rel 1e-8 against a dense recursion: measured 5e-7 of the move at worst
    np.testing.assert_allclose(u_mpc, u_lqr, rtol=0, atol=tol * np.abs(u_lqr).max())
    if terminal == "lqr":   # the LQR fallback gain is the infinite-horizon gain
        # (the two Riccati solutions, python-control's on the scaled model and scipy's on
        # the SI one, differed by 1e-5 of the gain in the hard case on that host)
        np.testing.assert_allclose(ctrl.K, K0, rtol=0,
                                   atol=(1e-4 if hard else 1e-6) * np.abs(K0).max())


def test_casadi_backend_gives_the_same_move():
    x = state_vector(PAIR, hill_of(PAIR, pert(10.0)))
    moves = [MPCController(PAIR, DT, horizon=10, solver=s, solver_options=TIGHT)
             for s in ("osqp", "casadi")]
    u = [c.first_input(c.solve(x)) for c in moves]
    np.testing.assert_allclose(u[1], u[0], rtol=0, atol=1e-5 * np.abs(u[0]).max())


@pytest.mark.parametrize("norm", ["axis", "euclidean"])
def test_closed_loop_thrust_within_bound(norm):
    T = 2e-6            # m/s^2: below what the 1 m offsets ask for, so the bound is active
    ctrl = MPCController(PAIR, DT, horizon=20, thrust_max=T, thrust_norm=norm)
    res = simulate(PAIR, orbits=1, controller=ctrl, perturbation=pert(100.0), j2=True,
                   control_period=DT)
    assert res.success
    u = res.thrust
    mag = np.abs(u).max(axis=2) if norm == "axis" else np.linalg.norm(u, axis=2)
    assert mag.max() <= T * (1 + 1e-6)
    assert mag.max() >= 0.9 * T        # the bound was reached: the test tests it
    log = res.controller_logs["mpc"]
    assert log is ctrl.log and len(log) == int(np.ceil(PAIR.orbit.period / DT))
    assert set(log.status) <= set(STATUSES)


def test_injected_failure_follows_lqr_fallback():
    ctrl = MPCController(PAIR, DT, horizon=10, solver_options={"max_iter": 1},
                         fallback="lqr")
    res = simulate(PAIR, t_span=600.0, controller=ctrl, perturbation=pert(), j2=True,
                   control_period=DT, t_eval=np.arange(0.0, 600.0, DT))
    log = res.controller_logs["mpc"]
    assert log.status == ["max_iter"] * 10
    assert log.fallback == [True] * 10 and log.action == ["lqr"] * 10
    assert np.isnan(log.objective).all() and log.iterations == [1] * 10
    # what was applied is the LQR law at each sampled state (independent: -K x)
    for k in range(10):
        x = state_vector(PAIR, res.hill[k])
        u = -ctrl.K @ x
        np.testing.assert_allclose(res.thrust[k, :, :2].ravel(), u[:4], rtol=1e-9, atol=0)
        np.testing.assert_allclose(res.thrust[k, :, 2], u[4:], rtol=1e-9, atol=1e-30)


def test_shift_fallback_uses_the_last_plan_then_raise():
    ctrl = MPCController(PAIR, DT, horizon=10)
    ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    hill = hill_of(PAIR, pert(10.0))
    ctrl.command(0.0, hill)
    plan = ctrl._plan.copy()
    ctrl.backend.solver.update_settings(max_iter=1)
    for k in (1, 2):
        cmd = ctrl.command(k * DT, hill)
        np.testing.assert_array_equal(cmd.thrust[:, :2].ravel(), plan[k, :4])
    assert ctrl.log.action == ["mpc", "shift", "shift"]
    assert ctrl.log.fallback == [False, True, True]
    assert ctrl.log.status[1:] == ["max_iter"] * 2
    ctrl.fallback = "raise"
    with pytest.raises(mx.SolveFailed, match="max_iter") as e:
        ctrl.command(3 * DT, hill)
    assert e.value.result.status == "max_iter"
    assert ctrl.log.action[-1] == "raise"


def test_shift_fallback_ends_in_lqr_when_the_plan_runs_out():
    ctrl = MPCController(PAIR, DT, horizon=2)
    ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    hill = hill_of(PAIR, pert(10.0))
    ctrl.command(0.0, hill)
    ctrl.backend.solver.update_settings(max_iter=1)
    for k in (1, 2, 3):
        ctrl.command(k * DT, hill)
    assert ctrl.log.action == ["mpc", "shift", "lqr", "lqr"]


def test_log_fields_and_new_log_each_run():
    ctrl = MPCController(PAIR, DT, horizon=5)
    r1 = simulate(PAIR, t_span=300.0, controller=ctrl, control_period=DT, perturbation=pert())
    r2 = simulate(PAIR, t_span=120.0, controller=ctrl, control_period=DT, perturbation=pert())
    a, b = r1.controller_logs["mpc"], r2.controller_logs["mpc"]
    assert a is not b and len(a) == 5 and len(b) == 2
    arr = a.as_arrays()
    assert tuple(arr) == LOG_FIELDS
    np.testing.assert_allclose(arr["t"], np.arange(5) * DT)
    assert (arr["solve_time"] > 0).all() and (arr["iterations"] >= 1).all()
    assert np.isfinite(arr["objective"]).all()
    assert a.summary()["steps"] == 5
    # controllers without a log leave the field empty
    r3 = simulate(PAIR, t_span=120.0, controller=PDController(4.01 * PAIR.n**2))
    assert r3.controller_logs == {}


def test_alpha_control_moves_z_by_the_forces_within_limits():
    amax = 1.5 * PAIR.alpha
    ctrl = MPCController(PAIR, DT, horizon=20, alpha_control=True, alpha_max=amax)
    p = pert(100.0)
    p[:, 2] = [0.1, -1.0]         # m1 dz1 + m2 dz2 = 0: no centre-of-mass offset
    res = simulate(PAIR, orbits=1, controller=ctrl, perturbation=p, j2=False,
                   control_period=DT)
    assert res.success
    assert (res.thrust[:, :, 2] == 0).all()
    assert (res.alpha >= 0).all() and (res.alpha <= amax * (1 + 1e-12)).all()
    assert np.ptp(res.alpha) > 0
    # internal forces cannot move the centre of mass (its z oscillation is free), but
    # without a centre-of-mass offset they damp the whole z motion (undamped in the
    # open loop, Eq. 23) within the orbit
    z = np.abs(res.deviation[:, :, 2]).max(axis=1)
    o = res.orbits
    assert z[o > 0.75].max() < 0.2 * z[o < 0.25].max()


def test_reference_tracking_moves_the_hold_point():
    """A constant reference of +0.5 m along-track on both satellites: the closed loop
    settles there (the along-track offset of a pair is an equilibrium of Eq. 1)."""
    K = 10
    xr = np.zeros((K, 12))
    xr[:, 1] = xr[:, 3] = 0.5
    ctrl = MPCController(PAIR, DT, horizon=30, reference=xr)
    res = simulate(PAIR, orbits=2, controller=ctrl, j2=False, control_period=DT)
    assert res.success
    dy = res.deviation[-1, :, 1]
    np.testing.assert_allclose(dy, 0.5, atol=0.02)


def test_deadband_spends_less_propellant_than_quadratic():
    """Eq. (45)-(46), J2, 3 orbits, same horizon, weights and thrust bound. Measured:
    quadratic 0.01540 m/s, deadband 1 m 0.01462 m/s (-5 %), peak in-plane deviation
    0.34 m and 0.45 m: most of the delta-v holds the formation against the J2
    differential, which no deadband avoids, so the saving is small."""
    from momex_opt.section5 import eq45_case
    eq, p = eq45_case()
    T = 3e-5
    runs = {}
    for name, kw in (("quadratic", {}), ("deadband", {"deadband": 1.0})):
        ctrl = MPCController(eq, DT, horizon=20, thrust_max=T, thrust_norm="euclidean", **kw)
        runs[name] = simulate(eq, orbits=3, controller=ctrl, perturbation=p, j2=True,
                              control_period=DT, max_thrust=T)
        assert runs[name].success
        assert not any(runs[name].controller_logs["mpc"].fallback)
    dv_q, dv_d = runs["quadratic"].delta_v.sum(), runs["deadband"].delta_v.sum()
    assert dv_d < 0.97 * dv_q, (dv_q, dv_d)
    assert np.abs(runs["deadband"].deviation[:, :, :2]).max() < 1.0   # inside the box


def test_non_finite_state_is_a_numerical_error_not_a_stale_solution():
    """osqp's update() only prints on NaN data and keeps the previous QP; the stale
    solution must not be logged "solved" and applied."""
    ctrl = MPCController(PAIR, DT, horizon=10)
    ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    hill = hill_of(PAIR, pert(10.0))
    ctrl.command(0.0, hill)
    plan = ctrl._plan.copy()
    bad = hill.copy()
    bad[1, 3] = np.nan
    res = ctrl.solve(state_vector(PAIR, bad), 1)
    assert res.status == "numerical_error" and not res.success
    assert "not finite" in res.message and res.w is None
    cmd = ctrl.command(DT, bad)
    assert ctrl.log.status == ["solved", "numerical_error"]
    assert ctrl.log.fallback == [False, True] and ctrl.log.action == ["mpc", "shift"]
    np.testing.assert_array_equal(cmd.thrust[:, :2].ravel(), plan[1, :4])
    # bounds with l > u reach neither solver
    p = ctrl.parameters(state_vector(PAIR, hill), 0)
    l, u = ctrl.qp.bounds(p)
    l[0] = u[0] + 1.0
    for backend in (ctrl.backend, MPCController(PAIR, DT, horizon=10,
                                                solver="casadi").backend):
        r = backend.solve(ctrl.qp.q(p), l, u)
        assert r.status == "numerical_error" and "l[0]" in r.message and "> u[0]" in r.message


def test_reused_controller_repeats_the_run_bitwise():
    """A second run with the same controller object starts cold: no OSQP iterate of the
    first run carries over."""
    ctrl = MPCController(PAIR, DT, horizon=10)
    runs = [simulate(PAIR, t_span=600.0, controller=ctrl, perturbation=pert(10.0), j2=True,
                     control_period=DT, t_eval=np.arange(0.0, 600.0, DT)) for _ in range(2)]
    np.testing.assert_array_equal(runs[1].thrust, runs[0].thrust)
    a, b = (r.controller_logs["mpc"] for r in runs)
    assert a.iterations == b.iterations and a.status == b.status


def test_the_same_controller_twice_is_refused():
    """[m, m] would call one MPC twice per step and double its thrust."""
    m = MPCController(PAIR, DT, horizon=5)
    pd = PDController(4.01 * PAIR.n**2)
    for listed in ([m, m], [pd, m, pd]):
        with pytest.raises(mx.InputError, match="the same controller object appears twice") as e:
            simulate(PAIR, t_span=120.0, controller=listed, control_period=DT)
        assert e.value.field == "controller"
    # two distinct objects of the same law are fine
    res = simulate(PAIR, t_span=120.0, controller=[pd, PDController(4.01 * PAIR.n**2)],
                   control_period=DT)
    assert res.success


def test_casadi_backend_reports_no_iteration_count_as_none():
    """CasADi's osqp interface gives iter_count = -1: logged as None, not -1."""
    ctrl = MPCController(PAIR, DT, horizon=5, solver="casadi")
    ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    ctrl.command(0.0, hill_of(PAIR, pert(10.0)))
    assert ctrl.last_result.success and ctrl.log.iterations == [None]
    assert ctrl.log.summary()["iterations_median"] is None
