"""The optimizer's CasADi models (momex_opt.ocp.models) against independent references.

* ``"nonlinear"`` against the simulator's reference right-hand side
  :func:`momex_opt.sim.dynamics.encke_rhs` (J2 off), at random Hill states converted to
  ECI relative states with the reference at the ascending node of a circular orbit,
  and its ECI relative acceleration brought back to the rotating Hill frame,
  ``a_hill = C a_eci - 2 w x v - w x (w x r)`` with the constant ``w = n z``;
* ``"hill"`` against Eq. (1)-(2) written out here by hand;
* ``"frozen"`` against its formula ``alpha e0 + alpha0/|r0| (I - e0 e0^T)(r_ij - r0)``;
* :func:`~momex_opt.ocp.models.rhs_numpy` against the CasADi function, all three;
* :func:`~momex_opt.ocp.models.interval_function` (RK4 with substeps) against scipy's
  DOP853 at tight tolerance, with the error of a 4th-order method (halving the step
  divides it by ~16).

Tolerances: the two sides of each comparison evaluate the same terms in different
orders (and the nonlinear one through a 6800 km reference), so they are compared to
1e-9 (1e-12 for the purely algebraic ones) of the size of the largest term.
"""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from momex_opt import Orbit, chain_equilibrium, combine_equilibria
from momex_opt.ocp import ReconfigurationProblem
from momex_opt.ocp.models import Scaling, interval_function, rhs_function, rhs_numpy
from momex_opt.sim import dynamics
from momex_opt.sim.frames import reference_initial_state

ORBIT = Orbit(radius=6800e3)


#: A one-orbit manoeuvre (time unit 1/n) and a 1 s one (time unit 1 s: the Hill terms
#: carry the mean motion in those units, n x 1 s = 1.1e-3; Scaling.of).
DURATIONS = [ORBIT.period, 1.0]


def _problem(dynamics_name="hill", offset=True, duration=ORBIT.period):
    """A five-craft formation with a branch: a three-craft chain and a pair side by side,
    perturbed out of its line so that no beam is along an axis."""
    chain = chain_equilibrium([1000.0, 500.0, 800.0], [10.0, 15.0], ORBIT, y=10.0)
    pair = chain_equilibrium([300.0, 200.0], [20.0], ORBIT, y=-10.0)
    start = combine_equilibria([chain, pair])
    dev = np.zeros((5, 6))
    if offset:
        dev[:, :3] = np.random.default_rng(7).normal(size=(5, 3))
    return ReconfigurationProblem(start, start, duration, intervals=10,
                                  initial_deviation=dev, dynamics=dynamics_name)


def _random_inputs(problem, rng):
    """Hill state (N, 6) near the start, alpha (L,), thrust (N, 3), SI."""
    N, L = problem.nsats, problem.nlinks
    hill = problem.initial_state() + np.concatenate(
        [rng.normal(scale=3.0, size=(N, 3)), rng.normal(scale=0.05, size=(N, 3))], axis=1)
    alpha = np.asarray(problem.start.alpha) * rng.uniform(0.0, 3.0, size=L)
    thrust = rng.normal(scale=1e-4, size=(N, 3))
    return hill, alpha, thrust


def _casadi_rhs_si(problem, hill, alpha, thrust):
    """d(hill)/dt in SI from the nondimensional CasADi function."""
    sc = Scaling.of(problem)
    f = rhs_function(problem, sc)
    x = sc.state(hill).ravel()
    u = np.concatenate([alpha / sc.force, thrust.ravel() / sc.accel])
    xd = np.array(f(x, u)).ravel().reshape(-1, 6)
    out = np.empty_like(xd)
    out[:, :3] = xd[:, :3] * sc.speed       # d(pos)/dt: speed units
    out[:, 3:] = xd[:, 3:] * sc.accel       # d(vel)/dt: acceleration units
    return out


def _link_force_exact(problem, hill, alpha):
    """Net exchange acceleration on each satellite, instantaneous lines, SI (N, 3)."""
    eq = problem.start
    acc = np.zeros((eq.nsats, 3))
    for l, (i, j) in enumerate(eq.links):
        r = hill[i, :3] - hill[j, :3]
        f = alpha[l] * r / np.linalg.norm(r)
        acc[i] += f / eq.masses[i]
        acc[j] -= f / eq.masses[j]
    return acc


def _hill_by_hand(problem, hill, alpha, thrust):
    """Eq. (1)-(2): x'' = 3n^2 x + 2n y' + a_x, y'' = -2n x' + a_y, z'' = -n^2 z + a_z."""
    n = problem.n
    a = thrust + _link_force_exact(problem, hill, alpha)
    x, y, z, vx, vy, vz = hill.T
    out = np.empty_like(hill)
    out[:, :3] = hill[:, 3:]
    out[:, 3] = 3 * n * n * x + 2 * n * vy + a[:, 0]
    out[:, 4] = -2 * n * vx + a[:, 1]
    out[:, 5] = -n * n * z + a[:, 2]
    return out


def _frozen_by_hand(problem, hill, alpha, thrust):
    """Eq. (1)-(2) with the link force alpha e0 + alpha0/|r0| (I - e0 e0^T)(r_ij - r0)."""
    eq = problem.start
    n = problem.n
    p0 = problem.initial_state()[:, :3]
    a = np.array(thrust, dtype=float)
    for l, (i, j) in enumerate(eq.links):
        r0 = p0[i] - p0[j]
        d0 = np.linalg.norm(r0)
        e0 = r0 / d0
        P = np.eye(3) - np.outer(e0, e0)
        f = alpha[l] * e0 + eq.alpha[l] / d0 * P @ (hill[i, :3] - hill[j, :3] - r0)
        a[i] += f / eq.masses[i]
        a[j] -= f / eq.masses[j]
    out = np.empty_like(hill)
    out[:, :3] = hill[:, 3:]
    out[:, 3] = 3 * n * n * hill[:, 0] + 2 * n * hill[:, 4] + a[:, 0]
    out[:, 4] = -2 * n * hill[:, 3] + a[:, 1]
    out[:, 5] = -n * n * hill[:, 2] + a[:, 2]
    return out


def _encke_in_hill(problem, hill, alpha, thrust, inclination=0.7):
    """The simulator's reference right-hand side (J2 off), expressed in the Hill frame.

    The reference is at the ascending node of the circular orbit, so the Hill frame is
    that of the ECI state (R0, V0); the rotating frame has the constant rate w = n z.
    """
    eq = problem.start
    mu = eq.orbit.mu
    ref = reference_initial_state(eq.orbit.radius, inclination, raan=0.3, start="circular",
                                  j2=False, mu=mu)
    R0, V0 = ref[:3], ref[3:]
    C, omega = dynamics.hill_basis(R0, V0, dynamics.point_mass(R0, mu))
    d, w = dynamics.hill_to_relative(hill, C, omega)
    N = eq.nsats
    y = np.concatenate([R0, V0, d.ravel(), w.ravel(), np.zeros(N)])
    yd = dynamics.encke_rhs(0.0, y, np.asarray(eq.masses, float), np.asarray(eq.links),
                            alpha, thrust, mu, 0.0, 0.0)
    a_eci = yd[6 + 3 * N:6 + 6 * N].reshape(N, 3)
    wz = np.array([0.0, 0.0, eq.n])
    r, v = hill[:, :3], hill[:, 3:]
    a_hill = (a_eci @ C.T - 2 * np.cross(wz, v) - np.cross(wz, np.cross(wz, r)))
    # the frame rate the simulator uses is the same constant n z (circular, no J2)
    assert np.allclose(C @ omega, wz, rtol=0, atol=1e-15 * eq.n)
    out = np.empty_like(hill)
    out[:, :3] = v
    out[:, 3:] = a_hill
    return out


def _size(problem, hill, alpha, thrust):
    """Size of the largest term of the accelerations: gravity gradient, Coriolis, forces."""
    n = problem.n
    return max(3 * n * n * np.abs(hill[:, :3]).max(), 2 * n * np.abs(hill[:, 3:]).max(),
               np.abs(thrust).max(), np.abs(_link_force_exact(problem, hill, alpha)).max())


def _compare(a, b, size, rtol):
    vel_err = np.abs(a[:, :3] - b[:, :3]).max() / np.abs(b[:, :3]).max()
    acc_err = np.abs(a[:, 3:] - b[:, 3:]).max() / size
    assert vel_err <= 1e-14, vel_err
    assert acc_err <= rtol, acc_err
    return acc_err


@pytest.mark.parametrize("duration", DURATIONS)
@pytest.mark.parametrize("seed", range(5))
def test_nonlinear_casadi_matches_simulator_rhs(seed, duration):
    # independent reference: the simulator's encke_rhs (ECI, Battin's f(q)), J2 off.
    # Measured: relative error ~1e-12 to 1e-11 of the largest term; asserted 1e-9.
    p = _problem("nonlinear", duration=duration)
    rng = np.random.default_rng(seed)
    hill, alpha, thrust = _random_inputs(p, rng)
    ref = _encke_in_hill(p, hill, alpha, thrust)
    size = _size(p, hill, alpha, thrust)
    _compare(_casadi_rhs_si(p, hill, alpha, thrust), ref, size, 1e-9)
    _compare(rhs_numpy(p)(0.0, hill.ravel(), alpha, thrust).reshape(-1, 6), ref, size, 1e-9)


def test_nonlinear_differs_from_hill_by_the_second_order_terms():
    # the comparison above would not see a "nonlinear" model that is secretly the Hill
    # one: at ~100 m from the reference the second-order gravity terms are
    # ~3 n^2 |r|^2 / R ~ 1e-10 m/s^2, far above the 1e-9 x ~1e-4 = 1e-13 tolerance
    p = _problem("nonlinear")
    hill, alpha, thrust = _random_inputs(p, np.random.default_rng(11))
    hill[:, :3] *= 10.0
    ref = _encke_in_hill(p, hill, alpha, thrust)
    lin = _hill_by_hand(p, hill, alpha, thrust)
    size = _size(p, hill, alpha, thrust)
    second = np.abs(lin[:, 3:] - ref[:, 3:]).max()
    expected = 3 * p.n ** 2 * np.abs(hill[:, :3]).max() ** 2 / p.start.orbit.radius
    assert 0.1 * expected < second < 10 * expected
    assert second / size > 1e3 * 1e-9


@pytest.mark.parametrize("duration", DURATIONS)
@pytest.mark.parametrize("seed", range(5))
def test_hill_casadi_matches_eq_1_2(seed, duration):
    p = _problem("hill", duration=duration)
    hill, alpha, thrust = _random_inputs(p, np.random.default_rng(seed))
    ref = _hill_by_hand(p, hill, alpha, thrust)
    size = _size(p, hill, alpha, thrust)
    _compare(_casadi_rhs_si(p, hill, alpha, thrust), ref, size, 1e-12)
    _compare(rhs_numpy(p)(0.0, hill.ravel(), alpha, thrust).reshape(-1, 6), ref, size, 1e-12)


@pytest.mark.parametrize("duration", DURATIONS)
@pytest.mark.parametrize("seed", range(5))
def test_frozen_casadi_matches_its_formula(seed, duration):
    p = _problem("frozen", duration=duration)
    hill, alpha, thrust = _random_inputs(p, np.random.default_rng(seed))
    ref = _frozen_by_hand(p, hill, alpha, thrust)
    size = _size(p, hill, alpha, thrust)
    _compare(_casadi_rhs_si(p, hill, alpha, thrust), ref, size, 1e-12)
    _compare(rhs_numpy(p)(0.0, hill.ravel(), alpha, thrust).reshape(-1, 6), ref, size, 1e-12)
    # and it is the exact model at the start with the start's forces (where it is frozen)
    x0 = p.initial_state()
    fz = _frozen_by_hand(p, x0, np.asarray(p.start.alpha), thrust)
    ex = _hill_by_hand(p, x0, np.asarray(p.start.alpha), thrust)
    assert np.abs(fz - ex).max() <= 1e-15 * size


def test_frozen_is_linear_and_differs_from_exact_away_from_the_start():
    p = _problem("frozen")
    rng = np.random.default_rng(3)
    h1, a1, t1 = _random_inputs(p, rng)
    h2, a2, t2 = _random_inputs(p, rng)
    g = lambda h, a, t: _casadi_rhs_si(p, h, a, t)
    # affine: f(mid) = (f(1) + f(2)) / 2
    mid = g((h1 + h2) / 2, (a1 + a2) / 2, (t1 + t2) / 2)
    assert np.abs(mid - (g(h1, a1, t1) + g(h2, a2, t2)) / 2).max() <= 1e-12 * _size(p, h1, a1, t1)
    ex = _hill_by_hand(p, h1, a1, t1)
    assert np.abs(g(h1, a1, t1)[:, 3:] - ex[:, 3:]).max() > 1e-6 * _size(p, h1, a1, t1)


def _rk4_vs_scipy(p, substeps):
    sc = Scaling.of(p)
    f = rhs_function(p, sc)
    dtau = p.dt * sc.n
    F = interval_function(f, dtau, substeps)
    rng = np.random.default_rng(5)
    hill, alpha, thrust = _random_inputs(p, rng)
    x = sc.state(hill).ravel()
    u = np.concatenate([alpha / sc.force, thrust.ravel() / sc.accel])
    xn, pts = F(x, u)
    xn, pts = np.array(xn).ravel(), np.array(pts)
    ref = solve_ivp(lambda t, y: np.array(f(y, u)).ravel(), (0.0, dtau), x, method="DOP853",
                    rtol=1e-13, atol=1e-15, dense_output=True)
    err = np.abs(xn - ref.y[:, -1]).max() / np.abs(x).max()
    # the path points are the states at the start of each substep
    tp = np.arange(substeps) * dtau / substeps
    perr = np.abs(pts - ref.sol(tp)).max() / np.abs(x).max()
    assert np.array_equal(pts[:, 0], x)
    return err, perr


@pytest.mark.parametrize("dyn", ["hill", "nonlinear"])
def test_interval_function_is_fourth_order(dyn):
    # one interval of 1/10 orbit (0.63 / n) with the beams turning (exact line of action)
    p = _problem(dyn)
    e2, p2 = _rk4_vs_scipy(p, 2)
    e4, p4 = _rk4_vs_scipy(p, 4)
    e8, _ = _rk4_vs_scipy(p, 8)
    # measured (hill and nonlinear alike): 1.6e-3, 9.4e-5, 4.2e-6, then 2.7e-7, 1.8e-8,
    # 1.1e-9 at 16, 32, 64 substeps: ratios 17.4, 22.7, 15.2, 15.6, 15.8 (2^4 = 16)
    assert 10 < e2 / e4 < 25 and 10 < e4 / e8 < 25, (e2, e4, e8)
    assert p4 <= 2 * e4 + 1e-14 and p2 <= 2 * e2 + 1e-14
    # at the default substep (h <= 5e-3 / n, here 126 substeps) the interval error is
    # 7.4e-11 of the state at these random states (speeds ~2 ell n, beams turning),
    # 4.7e-12 at twice the substeps: above the ~1e-13 that substeps_for's docstring
    # quotes for unit-frequency dynamics, still far below the evidence tolerance 1e-6
    from momex_opt.ocp.models import substeps_for
    M = substeps_for(p, Scaling.of(p))
    eM, _ = _rk4_vs_scipy(p, M)
    assert eM < 3e-10, eM


def test_frozen_interval_function_matches_exact_zoh():
    # the frozen model is linear: its exact interval map is expm of the augmented
    # matrix (momex_opt.ocp.lp.discretize, from lp's own numpy model). Measured: exact
    # ZOH vs scipy DOP853 (rtol 1e-13) 2e-13, RK4 at the default substeps vs exact ZOH
    # 5.5e-10, both relative to the largest state (nondimensional)
    from momex_opt.ocp import lp
    from momex_opt.ocp.models import substeps_for
    p = _problem("frozen")
    sc = Scaling.of(p)
    A, B, c = lp.frozen_model(p)
    Ad, Bd, cd = lp.discretize(A, B, c, p.dt)
    hill, alpha, thrust = _random_inputs(p, np.random.default_rng(9))
    u = np.concatenate([alpha, thrust.ravel()])
    exact = sc.state((Ad @ hill.ravel() + Bd @ u + cd).reshape(-1, 6))
    g = rhs_numpy(p)
    ref = solve_ivp(lambda t, y: g(t, y, alpha, thrust), (0.0, p.dt), hill.ravel(),
                    method="DOP853", rtol=1e-13, atol=1e-14)
    scale = np.abs(exact).max()
    assert np.abs(sc.state(ref.y[:, -1].reshape(-1, 6)) - exact).max() / scale < 1e-11
    F = interval_function(rhs_function(p, sc), p.dt * sc.n, substeps_for(p, sc))
    xn = np.array(F(sc.state(hill).ravel(),
                    np.concatenate([alpha / sc.force, thrust.ravel() / sc.accel]))[0])
    err = np.abs(xn.reshape(-1, 6) - exact).max() / scale
    assert err < 3e-9, err
