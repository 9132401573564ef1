"""The simulator's kernel (dynamics.EnckeKernel) against the reference encke_rhs and
against an independent extended-precision reference; simulate() against a plain
solve_ivp integration of encke_rhs.

Tolerance used throughout (``TOL_TERMS``): every entry of the right-hand side is a
sum of a few terms; two float64 evaluations of the same terms in different orders,
or one float64 evaluation against the exact value, differ by a few dozen roundings
of at most eps/2 = 1.1e-16 of the largest term each, i.e. below ~1e-14 of the sum
of the terms' magnitudes. 1e-13 of that sum leaves a factor 10. A wrong or missing
term is caught: the smallest physical term checked (the frame roll under J2, the
link force of a 0.001 N beam on 1000 kg) is ~1e-6 and more of the sums.
"""

import importlib
import math

import mpmath
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from momex_opt import Equilibrium, Orbit
from momex_opt.constants import J2_EARTH, MU_EARTH, R_EARTH
from momex_opt.sim import PDController, SimContext, SimStatus, dynamics, simulate
from momex_opt.sim.controllers import as_controller
from momex_opt.section5 import eq45_case

TOL_TERMS = 1e-13
ORBIT = Orbit(radius=6800e3)


# ---------------------------------------------------------------- random states
def random_case(rng, N, spread=50.0):
    """A random state and forces for N satellites on random links (a random tree)."""
    radius = rng.uniform(6.7e6, 7.3e6)
    R0 = rng.normal(size=3)
    R0 *= radius / np.linalg.norm(R0)
    # near-circular velocity in a random direction perpendicular-ish to R0
    t = np.cross(R0, rng.normal(size=3))
    V0 = t / np.linalg.norm(t) * math.sqrt(MU_EARTH / radius) + rng.normal(size=3) * 10.0
    d = rng.normal(size=(N, 3)) * spread
    w = rng.normal(size=(N, 3)) * 1e-2
    y = np.concatenate([R0, V0, d.ravel(), w.ravel(), rng.uniform(0, 1, N)])
    masses = rng.uniform(100.0, 1000.0, N)
    links = np.array([[k, rng.integers(0, k)] for k in range(1, N)], dtype=int).reshape(-1, 2)
    alpha = rng.uniform(0.001, 0.02, links.shape[0])
    thrust = rng.normal(size=(N, 3)) * 1e-5
    return y, masses, links, alpha, thrust


# ------------------------------------------- independent reference (mpmath, 32 digits)
def _mp(v):
    return [mpmath.mpf(float(x)) for x in v]


def _norm(a):
    return mpmath.sqrt(sum(x * x for x in a))


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _point_mass(R, mu):
    r = _norm(R)
    return [-mu * x / r**3 for x in R]


def _j2(R, mu, j2, re):
    # Curtis, Orbital Mechanics for Engineering Students, Eq. 12.30
    r = _norm(R)
    k = -mpmath.mpf(3) / 2 * j2 * mu * re**2 / r**5
    zz = R[2] ** 2 / r**2
    return [k * R[0] * (1 - 5 * zz), k * R[1] * (1 - 5 * zz), k * R[2] * (3 - 5 * zz)]


def reference_rhs(y, masses, links, alpha, thrust, mu, j2, re):
    """Eq. (44) in Encke form in 32-digit arithmetic, from the definitions only.

    Gravity at R0 + d_i minus gravity at R0 as a plain difference (no Battin form,
    exact enough at 32 digits); Hill basis x = R0/|R0|, z = (R0 x V0)/|R0 x V0|,
    y = z x x; thrust rotated by C^T; exchange forces summed link by link.

    Returns
    -------
    rhs : list of mpf, the right-hand side
    scale : ndarray, the sum of the magnitudes of the terms of each entry
    """
    mpmath.mp.dps = 32
    N = len(masses)
    mu, j2, re = mpmath.mpf(mu), mpmath.mpf(j2), mpmath.mpf(re)
    Y = _mp(y)
    R0, V0 = Y[0:3], Y[3:6]
    d = [Y[6 + 3 * i:9 + 3 * i] for i in range(N)]
    w = [Y[6 + 3 * N + 3 * i:9 + 3 * N + 3 * i] for i in range(N)]
    P0, J0 = _point_mass(R0, mu), _j2(R0, mu, j2, re)
    ex = [x / _norm(R0) for x in R0]
    H = _cross(R0, V0)
    ez = [x / _norm(H) for x in H]
    ey = _cross(ez, ex)
    th = [_mp(t) for t in thrust]
    acc, scale_acc = [], []
    for i in range(N):
        Ri = [a + b for a, b in zip(R0, d[i])]
        dpm = [a - b for a, b in zip(_point_mass(Ri, mu), P0)]
        dj2 = [a - b for a, b in zip(_j2(Ri, mu, j2, re), J0)]
        u = [th[i][0] * ex[k] + th[i][1] * ey[k] + th[i][2] * ez[k] for k in range(3)]
        acc.append([dpm[k] + dj2[k] + u[k] for k in range(3)])
        scale_acc.append(float(_norm(dpm) + 2 * _norm(J0) + _norm(u)))
    for (i, j), a in zip(links, alpha):
        r = [p - q for p, q in zip(d[i], d[j])]
        f = [mpmath.mpf(float(a)) * x / _norm(r) for x in r]
        for k in range(3):
            acc[i][k] += f[k] / mpmath.mpf(float(masses[i]))
            acc[j][k] -= f[k] / mpmath.mpf(float(masses[j]))
        scale_acc[i] += float(a / masses[i])
        scale_acc[j] += float(a / masses[j])
    out = list(V0) + [a + b for a, b in zip(P0, J0)]
    out += [x for wi in w for x in wi] + [x for a in acc for x in a]
    out += [_norm(t) for t in th]
    scale = np.concatenate([np.abs(y[3:6]), np.full(3, float(_norm(P0) + _norm(J0))),
                            np.abs(y[6 + 3 * N:6 + 6 * N]), np.repeat(scale_acc, 3),
                            np.linalg.norm(thrust, axis=1)])
    return out, scale


def assert_terms_close(got, want, scale):
    err = np.abs(np.asarray(got, dtype=float) - np.array([float(x) for x in want]))
    worst = np.max(err / scale)
    assert worst <= TOL_TERMS, f"relative to the terms: {worst:.2e}"


# ------------------------------------------------------------------------ tests
@pytest.mark.parametrize("j2", [0.0, J2_EARTH])
@pytest.mark.parametrize("N, spread", [(1, 50.0), (2, 110.0), (5, 50.0), (11, 1e3)])
def test_rhs_matches_independent_reference(N, spread, j2):
    # encke_rhs (the reference definition) and both paths of the kernel against the
    # 32-digit evaluation of the definitions, which shares no helper with them.
    # N = 11 > SCALAR_MAX_SATS exercises the default array path.
    rng = np.random.default_rng(100 + N)
    for _ in range(3):
        y, masses, links, alpha, thrust = random_case(rng, N, spread)
        want, scale = reference_rhs(y, masses, links, alpha, thrust, MU_EARTH, j2, R_EARTH)
        got = dynamics.encke_rhs(0.0, y, masses, links, alpha, thrust, MU_EARTH, j2, R_EARTH)
        assert_terms_close(got, want, scale)
        # the per-satellite loop form too (test_sim_dynamics compares it with encke_rhs,
        # which shares gravity, differential_gravity and hill_basis with it)
        got = dynamics.encke_rhs_loop(0.0, y, masses, links, alpha, thrust, MU_EARTH, j2,
                                      R_EARTH)
        assert_terms_close(got, want, scale)
        for scalar in (True, False):
            k = dynamics.EnckeKernel(masses, links, MU_EARTH, j2, R_EARTH, scalar=scalar)
            assert_terms_close(k.rhs(0.0, y, alpha, thrust), want, scale)


@pytest.mark.parametrize("N", [1, 2, 3, 8, 9, 40])
def test_kernel_equals_encke_rhs_at_random_states(N):
    # The kernel is a faster evaluation of encke_rhs: equal at random states, both
    # paths, J2 on and off (scale: the terms' magnitudes from the 32-digit reference).
    rng = np.random.default_rng(N)
    for j2 in (0.0, J2_EARTH):
        for _ in range(2):
            y, masses, links, alpha, thrust = random_case(rng, N)
            _, scale = reference_rhs(y, masses, links, alpha, thrust, MU_EARTH, j2, R_EARTH)
            ref = dynamics.encke_rhs(0.0, y, masses, links, alpha, thrust, MU_EARTH, j2,
                                     R_EARTH)
            for scalar in (True, False):
                k = dynamics.EnckeKernel(masses, links, MU_EARTH, j2, R_EARTH, scalar=scalar)
                frame = k.frame(y)
                assert_terms_close(k.rhs(0.0, y, alpha, thrust, frame), ref, scale)
                assert_terms_close(k.rhs(0.0, y, alpha, thrust), ref, scale)


@pytest.mark.parametrize("N", [1, 3, 12])
def test_kernel_frame_and_hill_states(N):
    # frame() against gravity / j2_accel / hill_basis; hill() against
    # relative_to_hill and against the 32-digit Hill basis built from R0, V0 alone
    # (omega: Hill-frame rate h/r^2 about z plus the roll (r/h)(A0.z) about x,
    # frames module docstring). Scales: |C d| <= |d|, |C(w - omega x d)| <= |w| + |omega||d|.
    rng = np.random.default_rng(7 + N)
    y, masses, links, _, _ = random_case(rng, N)
    R0, V0 = y[0:3], y[3:6]
    A0 = dynamics.gravity(R0, MU_EARTH, J2_EARTH, R_EARTH)
    C, om = dynamics.hill_basis(R0, V0, A0)
    d = y[6:6 + 3 * N].reshape(N, 3)
    w = y[6 + 3 * N:6 + 6 * N].reshape(N, 3)
    want = dynamics.relative_to_hill(d, w, C, om)
    nd = np.linalg.norm(d, axis=1)
    scale = np.column_stack([np.repeat(nd[:, None], 3, 1),
                             np.repeat((np.linalg.norm(w, axis=1) + np.linalg.norm(om) * nd)
                                       [:, None], 3, 1)])
    # independent Hill states
    mpmath.mp.dps = 32
    Rm, Vm = _mp(R0), _mp(V0)
    ex = [x / _norm(Rm) for x in Rm]
    H = _cross(Rm, Vm)
    ez = [x / _norm(H) for x in H]
    ey = _cross(ez, ex)
    Am = [a + b for a, b in zip(_point_mass(Rm, MU_EARTH), _j2(Rm, MU_EARTH, J2_EARTH, R_EARTH))]
    h, r = _norm(H), _norm(Rm)
    az = sum(a * b for a, b in zip(Am, ez))
    omm = [h / r**2 * ez[k] + r / h * az * ex[k] for k in range(3)]
    indep = []
    for i in range(N):
        di, wi = _mp(d[i]), _mp(w[i])
        rel = [a - b for a, b in zip(wi, _cross(omm, di))]
        indep.append([float(sum(e[k] * v[k] for k in range(3)))
                      for v in (di, rel) for e in (ex, ey, ez)])
    for scalar in (True, False):
        k = dynamics.EnckeKernel(masses, links, MU_EARTH, J2_EARTH, R_EARTH, scalar=scalar)
        A, J, Ck, omk = k.frame(y)
        np.testing.assert_allclose(A, A0, rtol=TOL_TERMS)
        np.testing.assert_allclose(J, dynamics.j2_accel(R0, MU_EARTH, J2_EARTH, R_EARTH),
                                   rtol=TOL_TERMS)
        np.testing.assert_allclose(np.array(Ck), C, rtol=0, atol=TOL_TERMS)   # unit vectors
        np.testing.assert_allclose(omk, om, rtol=0, atol=TOL_TERMS * np.linalg.norm(om))
        got = k.hill(y, (A, J, Ck, omk))
        assert np.max(np.abs(got - want) / scale) <= TOL_TERMS
        assert np.max(np.abs(got - np.array(indep)) / scale) <= TOL_TERMS


def _y0_of(result):
    """Initial state vector of a run, rebuilt from its first output sample."""
    ref = result.reference[0]
    A0 = dynamics.gravity(ref[:3], MU_EARTH, J2_EARTH, R_EARTH)
    C, om = dynamics.hill_basis(ref[:3], ref[3:], A0)
    d, w = dynamics.hill_to_relative(result.hill[0], C, om)
    return np.concatenate([ref, d.ravel(), w.ravel(), np.zeros(result.hill.shape[1])])


def _hill_of(Y, N):
    out = []
    for y in Y:
        A0 = dynamics.gravity(y[:3], MU_EARTH, J2_EARTH, R_EARTH)
        C, om = dynamics.hill_basis(y[:3], y[3:6], A0)
        out.append(dynamics.relative_to_hill(y[6:6 + 3 * N].reshape(N, 3),
                                             y[6 + 3 * N:6 + 6 * N].reshape(N, 3), C, om))
    return np.array(out)


def test_simulate_integrates_encke_rhs_continuous_and_held():
    # The simulator's solver loop and kernel against scipy's solve_ivp on the
    # reference encke_rhs from the same initial state: under sample-and-hold (PD
    # law recomputed from the reference Hill states at each sample, as the
    # controllers module specifies) and with constant nominal forces. Both sides
    # integrate the same equations with DOP853 at rtol 1e-12, atol 1e-10 m; each
    # is within ~1e-8 m of the exact solution over 1 orbit, so 1e-6 m is ample
    # and still far below the 1e-3 m the tests of simulate() resolve.
    eq, pert = eq45_case(ORBIT)
    N, period = eq.nsats, ORBIT.period
    ctrl = PDController(6.0 * eq.n**2, 0.5 * eq.n)
    args = (np.array(eq.masses), np.array(eq.links), np.array(eq.alpha))
    gm = (MU_EARTH, J2_EARTH, R_EARTH)
    tc = period / 20
    kw = dict(orbits=1, j2=True, perturbation=pert, rtol=1e-12, atol=1e-10,
              samples_per_orbit=40, collision_distance=None)
    held = simulate(eq, controller=ctrl, control_period=tc, **kw)
    grid = np.linspace(0.0, period, 41)          # samples_per_orbit = 40, both ends
    y, ts, hs, thrusts = _y0_of(held), [], [], []
    for k in range(20):
        ta, tb = k * tc, min((k + 1) * tc, period)
        u = ctrl.command(ta, _hill_of([y], N)[0]).thrust
        te = grid[(grid >= ta) & ((grid < tb) | (k == 19))]
        atol = np.concatenate([np.full(6, 1e-12 * 6.8e6), np.full(7 * N, 1e-10 * eq.n)])
        sol = solve_ivp(dynamics.encke_rhs, (ta, tb), y, method="DOP853", rtol=1e-12,
                        atol=atol, args=args + (u,) + gm, dense_output=True)
        ts.append(te)
        hs.append(_hill_of(sol.sol(te).T, N))
        thrusts += [u] * te.size
        y = sol.y[:, -1]
    np.testing.assert_array_equal(np.concatenate(ts), held.t)
    diff = np.abs(np.concatenate(hs) - held.hill)
    assert diff.max() < 1e-6
    # the held commands: the PD law of states that agree to diff, so to within
    # kp |d pos| + kd |d rate| (Eq. 28)
    dpos, drate = diff[:, :, :3].max(), diff[:, :, 3:].max()
    np.testing.assert_allclose(held.thrust, np.array(thrusts), rtol=0,
                               atol=6.0 * eq.n**2 * dpos + 0.5 * eq.n * drate + 1e-30)
    # delta-v: the state integrates |u| of the applied command, piecewise constant
    # here, so exactly sum_k |u_k| T_c (to the integrator's relative tolerance
    # 1e-12, ample at 1e-9)
    first = np.searchsorted(held.t, np.arange(20) * tc + 1.0)   # an output inside segment k
    u_k = np.linalg.norm(held.thrust[first], axis=2)
    np.testing.assert_allclose(held.delta_v, (u_k * np.diff(np.minimum(np.arange(21) * tc,
                                                                         period))[:, None]
                                              ).sum(axis=0), rtol=1e-9)

    free = simulate(eq, **kw)
    sol = solve_ivp(dynamics.encke_rhs, (0.0, period), _y0_of(free), method="DOP853",
                    rtol=1e-12, atol=atol, args=args + (np.zeros((N, 3)),) + gm,
                    t_eval=free.t)
    assert np.abs(_hill_of(sol.y.T, N) - free.hill).max() < 1e-6


def test_held_run_stops_at_collision_and_keeps_t_eval():
    # Event detection is the same under sample-and-hold: the run stops where the
    # gap reaches the threshold (located by brentq on the dense output to ~1e-15 s;
    # at 5 cm/s closing speed the gap is then exact to far below 1e-6 m).
    pos = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    eq = Equilibrium([100.0, 100.0], pos, np.zeros((0, 2), int), np.zeros(0), ORBIT)
    pert = np.zeros((2, 6))
    pert[0, 4] = 0.05
    t_eval = np.arange(0.0, 60.0, 3.0)
    r = simulate(eq, t_span=60.0, j2=False, perturbation=pert, collision_distance=0.5,
                 max_step=5.0, control_period=7.0, t_eval=t_eval)
    assert r.status is SimStatus.COLLISION and not r.success
    assert r.t_events["collision"].size == 1
    gap = np.linalg.norm(r.hill[-1, 0, :3] - r.hill[-1, 1, :3])
    assert abs(gap - 0.5) < 1e-6
    # output: the t_eval points before the event, then the event itself
    t_hit = r.t_events["collision"][0]
    np.testing.assert_array_equal(r.t[:-1], t_eval[t_eval <= t_hit])
    assert r.t[-1] == t_hit
    assert r.thrust.shape == (r.t.size, 2, 3)


@pytest.mark.parametrize("control_period", [None, 250.0])
def test_explicit_t_eval_is_the_output_grid(control_period):
    # t_eval points on and off the held segment edges are all output, once each.
    eq, pert = eq45_case(ORBIT)
    t_eval = np.array([0.0, 100.0, 250.0, 251.0, 500.0, 777.0, 1000.0])
    r = simulate(eq, t_span=1000.0, controller=PDController(4 * eq.n**2), perturbation=pert,
                 control_period=control_period, t_eval=t_eval)
    np.testing.assert_array_equal(r.t, t_eval)
    assert r.success and r.hill.shape == (t_eval.size, 2, 6)


SIM = importlib.import_module("momex_opt.sim.simulate")


@pytest.mark.parametrize("case", ["pd_j2_events", "collision"])
def test_solver_loop_reproduces_solve_ivp(case):
    # simulate() steps scipy's DOP853 itself (one loop for continuous and held
    # control). With the same right-hand side, initial state, tolerances, output
    # grid and terminal events, scipy.integrate.solve_ivp is the reference: the
    # same floating-point operations in the same order, so outputs, event time,
    # nfev and status must agree exactly.
    if case == "collision":
        pos = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
        eq = Equilibrium([100.0, 100.0], pos, np.zeros((0, 2), int), np.zeros(0), ORBIT)
        pert = np.zeros((2, 6))
        pert[0, 4] = 0.05
        kw = dict(orbits=0.5, j2=False, perturbation=pert, collision_distance=0.5,
                  max_step=5.0, controller=None)
    else:
        eq, pert = eq45_case(ORBIT)
        kw = dict(orbits=2, j2=True, perturbation=pert, controller=PDController(4.01 * eq.n**2))
    r = simulate(eq, **kw)
    st = SIM._validate(eq, kw["orbits"], None, pert, SIM.DEFAULT_INCLINATION, 0.0, "j2_mean",
                       None, None, None, None, 100, None, 1e-10, 1e-8, "DOP853",
                       kw.get("collision_distance", 0.1), 0.1, kw.get("max_step"))
    kernel = dynamics.EnckeKernel(eq.masses, eq.links, MU_EARTH,
                                  J2_EARTH if kw["j2"] else 0.0, R_EARTH)
    ctrl = as_controller(kw["controller"])
    ctrl.setup(SimContext(equilibrium=eq, n=eq.n, t0=0.0))
    fun = SIM._continuous_rhs(kernel, ctrl, SIM._Actuators(eq, ctrl, None, None))
    hill0 = np.zeros((eq.nsats, 6))
    hill0[:, :3] = eq.positions
    hill0 += pert
    y0 = SIM._initial_state(eq, kernel, hill0, SIM.DEFAULT_INCLINATION, 0.0, "j2_mean",
                            kw["j2"])
    named = SIM._events(eq, hill0, st.collision_distance, st.beam_clearance)
    events, k = list(named.values()), list(named).index("collision")
    for ev in events:
        ev.terminal = True
    sol = solve_ivp(fun, (0.0, st.T), y0, method="DOP853", t_eval=st.t_eval,
                    events=events, rtol=st.rtol, atol=SIM._atol_vector(eq, st),
                    max_step=st.max_step or ORBIT.period / 50)
    assert r.nfev == sol.nfev
    n_out = sol.t.size
    np.testing.assert_array_equal(r.t[:n_out], sol.t)
    np.testing.assert_array_equal(r.reference[:n_out], sol.y[:6].T)
    if case == "collision":
        assert sol.status == 1 and r.status is SimStatus.COLLISION
        np.testing.assert_array_equal(r.t_events["collision"], sol.t_events[k])
        assert r.t.size == n_out + 1 and r.t[-1] == sol.t_events[k][0]
        np.testing.assert_array_equal(r.reference[-1], sol.y_events[k][0][:6])
    else:
        assert sol.status == 0 and r.success and r.t.size == n_out
        assert r.message == sol.message
