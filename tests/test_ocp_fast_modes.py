"""Fast modes of a formation: the RK4 substeps and the advice follow the fastest rate.

A light satellite between heavy ones in a chain carries the forces that hold the heavy
ones, so its in-plane (buckling) mode is fast: 21.3 n for masses 1000/10/10/1000 kg,
against 1.41 n for the two-craft pair. ``models.fastest_rate`` estimates it from the
linearized dynamics at the start and the target; here it is checked against the
eigenvalues of a finite-difference Jacobian of the numpy right-hand side (written
independently of ``momex_opt.linear``), and its two uses are checked by what they are
for: the transcription error of an interval against scipy, and the messages.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from momex_opt import InputError, Orbit, chain_equilibrium
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp import models
from momex_opt.ocp.models import Scaling, interval_function, rhs_function, rhs_numpy
from momex_opt.ocp.scp import check_substeps

ORBIT = Orbit(radius=6800e3)
LIGHT = [1000.0, 10.0, 10.0, 1000.0]


def _chain(masses, s0, s1, K, **kw):
    a = chain_equilibrium(masses, [s0] * (len(masses) - 1), ORBIT)
    b = chain_equilibrium(masses, [s1] * (len(masses) - 1), ORBIT)
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=K, **kw)


def _pair(K, **kw):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    return ReconfigurationProblem(a, b, ORBIT.period, intervals=K, **kw)


def _fd_rate(problem, eq):
    """max |eig| of the central-difference Jacobian of rhs_numpy at the equilibrium eq
    held with its own forces (1/s)."""
    g = rhs_numpy(problem)
    N = eq.nsats
    y0 = np.concatenate([eq.positions, np.zeros((N, 3))], axis=1).ravel()
    alpha = np.asarray(eq.alpha, float)
    zero = np.zeros((N, 3))
    J = np.empty((6 * N, 6 * N))
    for k in range(6 * N):
        h = 1e-4 if k % 6 < 3 else 1e-4 * eq.n
        e = np.zeros(6 * N)
        e[k] = h
        J[:, k] = (g(0.0, y0 + e, alpha, zero) - g(0.0, y0 - e, alpha, zero)) / (2 * h)
    return float(np.abs(np.linalg.eigvals(J)).max())


@pytest.mark.parametrize("make", [lambda: _chain(LIGHT, 10.0, 20.0, 200),
                                  lambda: _chain([300.0, 50.0, 800.0], 10.0, 25.0, 200),
                                  lambda: _pair(50)])
def test_fastest_rate_is_that_of_a_finite_difference_jacobian(make):
    p = make()
    ref = max(_fd_rate(p, p.start), _fd_rate(p, p.target))
    assert models.fastest_rate(p) == pytest.approx(ref, rel=1e-6, abs=0)


def test_the_light_chain_is_fast_and_the_pair_is_not():
    # the figures quoted in the docstrings (in units of n)
    assert models.fastest_rate(_chain(LIGHT, 10.0, 20.0, 200)) / ORBIT.n == pytest.approx(
        21.2837, rel=1e-5, abs=0)
    assert models.fastest_rate(_pair(50)) / ORBIT.n == pytest.approx(math.sqrt(2), rel=1e-9,
                                                                     abs=0)


def _interval_error(p, substeps, seed=5):
    """RK4 interval map vs DOP853 at rtol 1e-13, relative to the state, nondimensional."""
    sc = Scaling.of(p)
    f = rhs_function(p, sc)
    dtau = p.dt * sc.n
    F = interval_function(f, dtau, substeps)
    rng = np.random.default_rng(seed)
    N = p.nsats
    hill = p.initial_state() + np.concatenate(
        [rng.normal(scale=0.3, size=(N, 3)), rng.normal(scale=1e-4, size=(N, 3))], axis=1)
    alpha = np.asarray(p.start.alpha) * rng.uniform(0.5, 1.5, size=p.nlinks)
    x = sc.state(hill).ravel()
    u = np.concatenate([alpha / sc.force, np.zeros(3 * N)])
    xn = np.array(F(x, u)[0]).ravel()
    ref = solve_ivp(lambda t, y: np.array(f(y, u)).ravel(), (0.0, dtau), x,
                    method="DOP853", rtol=1e-13, atol=1e-15)
    return np.abs(xn - ref.y[:, -1]).max() / np.abs(ref.y[:, -1]).max()


def test_substeps_of_a_fast_formation_keep_the_interval_error_of_a_slow_one():
    p = _chain(LIGHT, 10.0, 20.0, 60)
    sc = Scaling.of(p)
    M = models.substeps_for(p, sc)
    plain = math.ceil(p.dt * sc.n / 5e-3)          # the step of a rate-1 formation
    assert M > 5 * plain
    e_plain, e_M = _interval_error(p, plain), _interval_error(p, M)
    # measured 1.3e-6 and 3.3e-10: the plain step misses the converged defects
    # (feas_tol 1e-8) by two orders and the evidence's tolerance (1e-6), the shortened
    # one is below the former
    assert e_plain > 1e-7 and e_M < 1e-9, (e_plain, e_M)


def test_calibrated_formations_keep_the_plain_step():
    for p in (_pair(25), _pair(200), _pair(400), _chain([1000.0] * 5, 10.0, 20.0, 25),
              _chain([1000.0] * 5, 10.0, 20.0, 50)):
        sc = Scaling.of(p)
        assert models.substeps_for(p, sc) == models.plain_substeps(p, sc) == math.ceil(
            p.dt * sc.n / 5e-3)


def test_the_estimate_is_met_near_the_threshold_and_at_short_intervals():
    # 6.9/1/6.9 kg (4.03 n) at 7 intervals an orbit: the plain step left 4.0e-9 of the
    # state (red team), above INTERVAL_ERROR; the shortened one meets it
    p = _chain([6.9, 1.0, 6.9], 10.0, 20.0, 7)
    sc = Scaling.of(p)
    M, plain = models.substeps_for(p, sc), models.plain_substeps(p, sc)
    assert M > plain
    assert _interval_error(p, plain) > models.INTERVAL_ERROR > _interval_error(p, M)


def test_large_formations_take_arpack_and_agree_with_the_dense_solve():
    from momex_opt.linear import inplane_matrices
    rng = np.random.default_rng(1)
    N = 3 * models.DENSE_RATE_MAX
    eq = chain_equilibrium(list(rng.uniform(10.0, 1000.0, N)), [10.0] * (N - 1), ORBIT)
    dense = float(np.abs(np.linalg.eigvals(inplane_matrices(eq)[0])).max())
    assert models._inplane_rate(eq) == pytest.approx(dense, rel=1e-6, abs=0)


def test_frozen_dynamics_take_the_start_rate_alone():
    # the frozen model is linearized at the start: a target whose rate is 18x the
    # start's does not shorten its steps (red team: refused at 8 intervals)
    a = chain_equilibrium([100.0] * 3, [10.0, 10.0], ORBIT)
    b = chain_equilibrium([100.0] * 3, [0.01, 20.0], ORBIT)
    hill = ReconfigurationProblem(a, b, ORBIT.period, intervals=8)
    frozen = ReconfigurationProblem(a, b, ORBIT.period, intervals=8, dynamics="frozen")
    assert models.fastest_rate(hill) > 10 * models.fastest_rate(frozen)
    assert models.fastest_rate(frozen) == pytest.approx(_fd_rate(hill, a), rel=1e-6, abs=0)
    assert check_substeps(frozen, Scaling.of(frozen)) == models.plain_substeps(
        frozen, Scaling.of(frozen))


def test_too_few_intervals_for_a_fast_mode_are_refused_naming_it():
    p = _chain(LIGHT, 10.0, 20.0, 40, min_distance=5.0)
    with pytest.raises(InputError) as e:
        solve_reconfiguration(p)
    assert e.value.field == "intervals"
    msg = str(e.value)
    assert "fastest mode" in msg and "21.3 n" in msg
    need = int(msg.split("use at least ")[1].split()[0])
    # the advised count is the fewest: it is accepted, one fewer is not
    ok = _chain(LIGHT, 10.0, 20.0, need)
    assert check_substeps(ok, Scaling.of(ok)) <= 200
    short = _chain(LIGHT, 10.0, 20.0, need - 1)
    with pytest.raises(InputError):
        check_substeps(short, Scaling.of(short))


@pytest.mark.parametrize("masses, orbits", [([1e4, 1.0, 1e4], 3.0), ([6.9, 1.0, 6.9], 30.0),
                                            ([1000.0, 100.0], 30.0)])
def test_the_advised_count_is_the_fewest_whatever_the_count_tried(masses, orbits):
    counts = set()
    for K in (1, 3, 17):
        a = chain_equilibrium(masses, [10.0] * (len(masses) - 1), ORBIT)
        p = ReconfigurationProblem(a, a, orbits * ORBIT.period, intervals=K)
        sc = Scaling.of(p)
        with pytest.raises(InputError) as e:
            check_substeps(p, sc)
        counts.add(int(str(e.value).split("use at least ")[1].split()[0]))
    (need,) = counts
    import dataclasses
    good, bad = (dataclasses.replace(p, intervals=k) for k in (need, need - 1))
    assert check_substeps(good, sc) <= 200
    with pytest.raises(InputError):
        check_substeps(bad, sc)


def test_the_mode_is_blamed_only_when_the_plain_step_would_fit():
    # 30 orbits in one interval: the plain step alone needs thousands of substeps
    for masses in ([6.9, 1.0, 6.9], [1000.0, 100.0]):
        a = chain_equilibrium(masses, [10.0] * (len(masses) - 1), ORBIT)
        p = ReconfigurationProblem(a, a, 30 * ORBIT.period, intervals=1)
        with pytest.raises(InputError) as e:
            solve_reconfiguration(p)
        assert e.value.field == "intervals" and "fastest mode" not in str(e.value)


def test_an_unsolved_fast_formation_is_told_how_many_intervals():
    p = _chain(LIGHT, 10.0, 20.0, 60, min_distance=5.0)
    s = solve_reconfiguration(p, solver_options={"max_iter": 2})
    assert not s.success
    f = models.fastest_rate(p)
    assert f * p.dt > 1.0
    need = math.ceil(f * p.duration)
    assert f"use at least {need} intervals" in s.message, s.message
    assert "fastest mode" in s.message
    # a frozen problem is linear (exact linearization): no such tip, whatever its rate
    fr = _chain(LIGHT, 10.0, 20.0, 60, min_distance=5.0, dynamics="frozen")
    s3 = solve_reconfiguration(fr, solver_options={"max_iter": 1}, warm_start="straight")
    assert not s3.success and models.fastest_rate(fr) * fr.dt > 1.0
    assert "fastest mode" not in s3.message
    # the pair, unsolved the same way, is not: its mode turns 0.18 per interval
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    s2 = solve_reconfiguration(_pair(50, min_distance=5.0, initial_deviation=dev),
                               solver_options={"max_iter": 2})
    assert not s2.success and "fastest mode" not in s2.message


@pytest.mark.parametrize("masses, orbits, K", [([1e6, 1e-3, 1e6], 1.0, 2000),
                                               ([1e12, 1e-12, 1e12], 50.0, 10)])
def test_no_allowed_count_is_said_so_not_a_count_the_problem_refuses(masses, orbits, K):
    # red team: "use at least 98183 intervals" (the problem allows 20000) and "use at
    # least None intervals" (the bisection gives up past 1e12)
    from momex_opt.ocp.problem import MAX_INTERVALS
    a = chain_equilibrium(masses, [10.0] * (len(masses) - 1), ORBIT)
    p = ReconfigurationProblem(a, a, orbits * ORBIT.period, intervals=K)
    with pytest.raises(InputError) as e:
        check_substeps(p, Scaling.of(p))
    msg = str(e.value)
    assert e.value.field == "intervals"
    assert f"no allowed count of intervals (at most {MAX_INTERVALS}) is enough" in msg
    assert "use at least" not in msg and "None" not in msg


@pytest.mark.parametrize("K, T", [(85, 85), (30, 31)])
def test_the_advice_and_the_check_agree_at_exactly_200_substeps(K, T):
    # duration = T / n: one interval is exactly 1 / n, 200 plain steps of 5e-3. dt n and
    # T n / K differ by an ulp, and 201 substeps refused the count advised (red team)
    import dataclasses
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    p = ReconfigurationProblem(a, a, T / ORBIT.n, intervals=K)
    sc = Scaling.of(p)
    need = models.fewest_intervals(p, sc, 200)
    assert need in (T, T + 1)              # T itself at 200 or 201, by rounding
    assert check_substeps(dataclasses.replace(p, intervals=need), sc) <= 200
    with pytest.raises(InputError, match=f"use at least {need} intervals"):
        check_substeps(dataclasses.replace(p, intervals=need - 1), sc)
    if K < need:
        with pytest.raises(InputError, match=f"use at least {need} intervals"):
            check_substeps(p, sc)


def test_an_arpack_failure_falls_back_to_the_dense_solve(monkeypatch):
    import scipy.sparse.linalg
    from momex_opt.linear import inplane_matrices

    def fail(*a, **k):
        raise scipy.sparse.linalg.ArpackNoConvergence("no", np.array([]), np.array([]))

    monkeypatch.setattr(scipy.sparse.linalg, "eigs", fail)
    N = models.DENSE_RATE_MAX + 1
    eq = chain_equilibrium([1000.0] * N, [10.0] * (N - 1), ORBIT)
    dense = float(np.abs(np.linalg.eigvals(inplane_matrices(eq)[0])).max())
    # (the row-sum bound it replaced said 888 n for this chain's 28.7 n)
    assert models._inplane_rate(eq) == dense
    assert dense / ORBIT.n == pytest.approx(28.7, rel=1e-2, abs=0)


def test_substeps_are_the_fewest_that_meet_the_error_estimate():
    # a duration placed so that the rule's ratio h / step is 150.1: 151 substeps, and
    # the estimate dt f^5 (dt / M)^4 / 120 <= INTERVAL_ERROR holds at 151, not at 150
    K = 60
    a = chain_equilibrium(LIGHT, [10.0] * 3, ORBIT)
    p0 = ReconfigurationProblem(a, a, ORBIT.period, intervals=K)
    sc = Scaling.of(p0)
    f = models.fastest_rate(p0) / sc.n
    h = (150.1 * (120 * models.INTERVAL_ERROR) ** 0.25 / f ** 1.25) ** 0.8
    p = ReconfigurationProblem(a, a, h * K / sc.n, intervals=K)
    assert Scaling.of(p) == sc
    M = models.substeps_for(p, sc)
    assert M == 151
    est = lambda m: h * f ** 5 * (h / m) ** 4 / 120
    assert est(M) <= models.INTERVAL_ERROR < est(M - 1)


def test_a_short_interval_takes_one_substep():
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    p = ReconfigurationProblem(a, a, ORBIT.period, intervals=20000)
    sc = Scaling.of(p)
    assert p.dt * sc.n < 5e-3
    assert models.substeps_for(p, sc) == models.plain_substeps(p, sc) == 1


def test_arpack_agrees_where_the_orbit_terms_matter():
    # 21 slow pairs (1.41 n each, Coriolis and the 3 n^2 term of the same size as the
    # coupling): the sparse blocks of the ARPACK path against the dense Eq. (24)
    from momex_opt import combine_equilibria
    from momex_opt.linear import inplane_matrices
    pairs = [chain_equilibrium([1000.0, 100.0 + 10 * k], [110.0], ORBIT, y=1000.0 * k)
             for k in range(21)]
    eq = combine_equilibria(pairs)
    assert eq.nsats > models.DENSE_RATE_MAX
    dense = float(np.abs(np.linalg.eigvals(inplane_matrices(eq)[0])).max())
    assert dense / ORBIT.n < 3
    assert models._inplane_rate(eq) == pytest.approx(dense, rel=1e-6, abs=0)


def test_the_cache_returns_each_formation_its_own_rate():
    # formations that share all but one of the key's parts: each gets its own rate
    forms = [chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0),
             chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0),
             chain_equilibrium([1000.0, 10.0], [110.0], ORBIT, y=10.0),
             chain_equilibrium(LIGHT, [10.0] * 3, ORBIT),
             chain_equilibrium([1000.0, 10.0, 10.0, 100.0], [10.0] * 3, ORBIT),
             chain_equilibrium(LIGHT, [10.0] * 3, Orbit(radius=7000e3))]
    for a in forms + forms[::-1]:
        p = ReconfigurationProblem(a, a, ORBIT.period, intervals=200)
        assert models.fastest_rate(p) == pytest.approx(
            max(models._inplane_rate(a), a.n), rel=1e-12, abs=0)


def test_the_refusal_messages_word_for_word():
    # a slow formation, 30 orbits in one interval: no reason added
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    p = ReconfigurationProblem(a, a, 30 * ORBIT.period, intervals=1)
    sc = Scaling.of(p)
    M, need = models.substeps_for(p, sc), models.fewest_intervals(p, sc, 200)
    with pytest.raises(InputError) as e:
        check_substeps(p, sc)
    assert str(e.value) == (f"intervals = 1: each interval of {p.dt:.4g} s would need {M} "
                            f"Runge-Kutta substeps (more than 200); use at least {need} "
                            f"intervals")
    # the light chain with intervals of exactly 1 / n: the plain step needs exactly 200,
    # which fits, so the shortening (the fast mode) is the reason
    q = ReconfigurationProblem(*(chain_equilibrium(LIGHT, [s] * 3, ORBIT) for s in (10., 20.)),
                               40 / ORBIT.n, intervals=40)
    sq = Scaling.of(q)
    assert models.plain_substeps(q, sq) == 200 < models.substeps_for(q, sq)
    with pytest.raises(InputError, match=r"\(the formation's fastest mode at the start or "
                                         r"target has rate 21.3 n, so the steps are "
                                         r"shortened\); use at least"):
        check_substeps(q, sq)
