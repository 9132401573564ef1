"""alpha_rate_max counts the first interval's change from start.alpha (issue 9).

Before t = 0 the formation is held at the start equilibrium by ``start.alpha``, and the
last interval's forces are ``target.alpha``: a rate-limited mechanism must get from one
to the other, so the first step, ``|alpha[0] - start.alpha| / dt``, is limited like every
other (a red-team sweep found it free: alpha jumped at t = 0 by 15x the bound).

References: the rule typed here from the docstring, the hand-computed smallest feasible
rate |target.alpha - start.alpha| / (K dt), and brute-force checks of the projection's
output over random instances.
"""

import numpy as np
import pytest

from momex_opt import Orbit, chain_equilibrium
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.ocp.scp import project_rate

ORB = Orbit(radius=6800e3)
M = [1000.0, 500.0, 200.0]
A = chain_equilibrium(M, [10.0, 15.0], ORB)
B = chain_equilibrium(M, [20.0, 10.0], ORB)


def _p(K=12, **kw):
    return ReconfigurationProblem(A, B, 0.5 * ORB.period, intervals=K, min_distance=3.0, **kw)


def test_a_rate_that_cannot_reach_the_target_is_refused_naming_the_link():
    K = 12
    dt = 0.5 * ORB.period / K
    need = np.abs(B.alpha - A.alpha) / (K * dt)            # N/s, per link
    _p(K, alpha_rate_max=need * (1 + 1e-13))               # just enough: accepted
    rate = need.copy()
    rate[1] *= 0.999
    rate[0] *= 2
    with pytest.raises(InputError, match=r"alpha_rate_max\[1\] = .* too small: link \(1, 2\) "
                       r"must go from start\.alpha .* to target\.alpha") as e:
        _p(K, alpha_rate_max=rate)
    assert e.value.field == "alpha_rate_max"
    assert f"{K} interval(s)" in str(e.value)


def test_a_rate_that_cannot_come_down_to_alpha_max_in_the_first_step_is_refused():
    # alpha_max between the target's forces and the start's: the first step must fall
    # from start.alpha to alpha_max at most, which takes (start - amax) / dt
    a0, a1 = chain_equilibrium(M, [20.0, 10.0], ORB), chain_equilibrium(M, [10.0, 15.0], ORB)
    assert (a0.alpha > a1.alpha).any()
    l = int(np.argmax(a0.alpha - a1.alpha))
    amax = np.maximum(a0.alpha, a1.alpha) * 1.0
    amax[l] = 0.5 * (a0.alpha[l] + a1.alpha[l])
    K, T = 12, 0.5 * ORB.period
    dt = T / K
    fall = (a0.alpha[l] - amax[l]) / dt
    rate = np.full(2, 10 * fall)
    rate[l] = 0.99 * fall
    assert (np.abs(a1.alpha - a0.alpha) <= K * rate * dt).all()    # the target is in reach
    with pytest.raises(InputError, match=rf"alpha_rate_max\[{l}\].*may fall by at most.*"
                       rf"alpha_max\[{l}\]") as e:
        ReconfigurationProblem(a0, a1, T, intervals=K, alpha_max=amax, alpha_rate_max=rate)
    assert e.value.field == "alpha_rate_max"
    rate[l] = 1.01 * fall
    ReconfigurationProblem(a0, a1, T, intervals=K, alpha_max=amax, alpha_rate_max=rate)


@pytest.mark.parametrize("seed", range(6))
def test_projection_lands_inside_every_rate_row(seed):
    rng = np.random.default_rng(seed)
    K, L = int(rng.integers(1, 9)), int(rng.integers(1, 4))
    a0, aK = rng.uniform(0, 1, L), rng.uniform(0, 1, L)
    rate = np.abs(aK - a0) / K * rng.uniform(1.0, 3.0, L) + 1e-3
    amax = np.maximum(np.maximum(a0 - rate, aK), 0) * rng.uniform(1.0, 1.5, L) + 1e-3
    U = rng.uniform(-1, 2, (K, L))
    out = project_rate(U, a0, aK, rate, amax)
    steps = np.diff(np.vstack([a0, out]), axis=0)
    assert (np.abs(steps) <= rate * (1 + 1e-12) + 1e-15).all()
    assert (out >= 0).all() and (out <= amax * (1 + 1e-15)).all()
    assert np.array_equal(out[-1], aK)
    # a sequence already inside every rule is left as it is
    inside = a0 + (aK - a0) * (np.arange(1, K + 1) / K)[:, None]
    top = np.maximum(a0, aK) + 1e-3
    assert np.allclose(project_rate(inside, a0, aK, rate, top), inside, rtol=0, atol=1e-15)
    # no alpha_max: only [0, inf)
    assert (project_rate(U, a0, aK, rate) >= 0).all()


def test_solution_respects_the_first_step_and_the_free_one_did_not():
    free = solve_reconfiguration(_p())
    assert free.success
    dt = free.problem.dt
    first = np.abs(free.alpha[0] - A.alpha) / dt
    later = np.abs(np.diff(free.alpha, axis=0)).max(axis=0) / dt
    need = np.abs(B.alpha - A.alpha) / free.problem.duration
    # a rate below the free optimum's first step, yet above what the manoeuvre needs
    rate = np.maximum(0.5 * first, 1.5 * need)
    assert (rate < first).any()
    sol = solve_reconfiguration(_p(alpha_rate_max=rate))
    assert sol.success, sol.message
    steps = np.abs(np.diff(np.vstack([A.alpha, sol.alpha]), axis=0)) / dt
    assert (steps <= rate * (1 + 1e-6)).all()
    assert sol.violations["alpha_rate_N_s"] <= sol.tolerances["alpha_rate_N_s"]
    # the evidence sees a first step that breaks the bound (alpha[0] moved back to the
    # free optimum's)
    from momex_opt.ocp import evidence
    al = sol.alpha.copy()
    al[0] = free.alpha[0]
    v = evidence.evaluate(sol.problem, sol.hill, al, sol.thrust)["violations"]
    want = max(float(((np.abs(al[0] - A.alpha) / dt) - rate).max()),
               float((np.abs(al[1] - al[0]) / dt - rate).max()))
    assert v["alpha_rate_N_s"] == pytest.approx(max(want, 0.0), rel=1e-9, abs=0)
    assert v["alpha_rate_N_s"] > sol.tolerances["alpha_rate_N_s"]
    assert later.shape == rate.shape


def test_check_rate_edges():
    from momex_opt.ocp.problem import _check_rate
    links = np.array([[0, 1], [1, 2]])
    amax = np.array([2.0, 0.5])
    # link 1 starts at 1.0 and may fall by rate dt: to amax (1 + 5e-13) is within the
    # 1e-12 relative allowance, to amax (1 + 2e-12) is not
    a0, a1 = np.array([0.5, 1.0]), np.array([0.5, 0.5])
    ok = np.array([1.0, 1.0 - 0.5 * (1 + 5e-13)])
    _check_rate(ok, a0, a1, amax, 1.0, 4, links)
    bad = np.array([1.0, 1.0 - 0.5 * (1 + 2e-12)])
    with pytest.raises(InputError, match=r"alpha_rate_max\[1\] = .*link \(1, 2\) starts at "
                       r"start\.alpha = 1 N and may fall by at most .* alpha_max\[1\] = 0\.5 N"):
        _check_rate(bad, a0, a1, amax, 1.0, 4, links)
    # the figures of the "cannot reach" message: 3 intervals of 2 s at 0.25 N/s allow 1.5 N
    with pytest.raises(InputError, match=r"alpha_rate_max\[1\] = 0\.25 N/s is too small: link "
                       r"\(1, 2\) must go from start\.alpha = 0 N \(held before t = 0\) to "
                       r"target\.alpha = 2 N \(the last interval\), 2 N, but 3 interval\(s\) "
                       r"of 2 s allow at most 1\.5 N"):
        _check_rate(np.array([1.0, 0.25]), np.zeros(2), np.array([0.0, 2.0]), None, 2.0, 3,
                    links)
    # a rate so large that rate dt overflows: accepted, and no overflow warning escapes
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check_rate(np.array([1e308, 1e308]), a0, a1, amax, 10.0, 4, links)


def test_projection_of_integer_forces_is_exact():
    # integer input (a warm start read from a file): the projection works in floats
    out = project_rate(np.array([[2], [0], [1]]), np.array([0.25]), np.array([0.375]),
                       np.array([0.125]))
    assert out.dtype == float
    np.testing.assert_array_equal(out[:, 0], [0.375, 0.25, 0.375])


def test_rate_tolerance_has_a_rounding_floor_and_a_tiny_rate_can_be_met():
    # start = target: holding the forces meets any rate; at 1e-20 N/s the 1e-6 relative
    # tolerance (1e-26 N/s) is below the rounding of the forces, ~1e-20 N/s here
    from momex_opt.ocp import evidence
    p = ReconfigurationProblem(A, A, 0.5 * ORB.period, intervals=12, alpha_rate_max=1e-20)
    tol = evidence.tolerances(p)["alpha_rate_N_s"]
    big = max(float(np.max(A.alpha)), __import__("momex_opt.ocp.models", fromlist=["x"])
              .Scaling.of(p).force)
    assert tol == pytest.approx(evidence.RATE_ROUNDING_ULPS * np.finfo(float).eps * big / p.dt,
                                rel=1e-12, abs=0)
    assert tol > 1e-6 * 1e-20
    sol = solve_reconfiguration(p)
    assert sol.success, sol.message
    # a rate well above rounding keeps the relative tolerance
    q = ReconfigurationProblem(A, B, 0.5 * ORB.period, intervals=12, alpha_rate_max=1e-3)
    assert evidence.tolerances(q)["alpha_rate_N_s"] == pytest.approx(
        1e-6 * min(1e-3, __import__("momex_opt.ocp.models", fromlist=["x"]).Scaling.of(q).force
                   * ORB.n), rel=1e-12, abs=0)


def test_a_huge_rate_bounds_nothing_and_solves():
    from momex_opt.ocp.scp import RATE_STEP_MAX, ScpOptions, _Transcription
    from momex_opt.ocp.models import Scaling
    p = _p(alpha_rate_max=1e300)
    tr = _Transcription(p, Scaling.of(p), ScpOptions())
    assert (tr.rate == RATE_STEP_MAX).all()
    free, sol = solve_reconfiguration(_p()), solve_reconfiguration(p)
    assert sol.success, sol.message
    assert sol.objective == pytest.approx(free.objective, rel=1e-9)


def test_check_rate_allowances_at_their_exact_edge():
    # both allowances are a factor (1 + 1e-12): a value exactly at it is accepted
    from momex_opt.ocp.problem import _check_rate
    d = 1.0 * (1 + 1e-12)
    links = np.array([[0, 1]])
    # the reach: |a1 - a0| = K rate dt (1 + 1e-12) exactly
    _check_rate(np.array([1.0]), np.array([0.0]), np.array([d]), None, 1.0, 1, links)
    with pytest.raises(InputError, match="must go from start.alpha"):
        _check_rate(np.array([1.0]), np.array([0.0]), np.array([np.nextafter(d, 2)]), None,
                    1.0, 1, links)
    # the first fall: a0 - rate dt = alpha_max (1 + 1e-12) exactly (2d - d = d in binary)
    assert 2 * d - d == d
    _check_rate(np.array([d]), np.array([2 * d]), np.array([2 * d]), np.array([1.0]), 1.0, 4,
                links)
    with pytest.raises(InputError, match="may fall by at most"):
        _check_rate(np.array([d]), np.array([2 * d]), np.array([2 * d]),
                    np.array([np.nextafter(1.0, 0)]), 1.0, 4, links)


def test_rate_floor_uses_the_largest_of_the_force_scale_start_target_and_alpha_max():
    # the floor binds only for a rate far below the forces' own scale, so only when
    # start.alpha ~ target.alpha (a rate must reach one from the other): the start and
    # target terms then agree. Told apart here: alpha_max above the forces, the force
    # scale above them (a heavy and a light satellite), neither (the forces themselves)
    from momex_opt.ocp import evidence
    from momex_opt.ocp.models import Scaling
    eps, ulps = np.finfo(float).eps, evidence.RATE_ROUNDING_ULPS
    T = 0.5 * ORB.period

    def floor_of(e, **kw):
        p = ReconfigurationProblem(e, e, T, intervals=4, alpha_rate_max=1e-30, **kw)
        return evidence.tolerances(p)["alpha_rate_N_s"], p, Scaling.of(p).force

    light = chain_equilibrium([5e4, 5e4, 5e4], [4.0, 4.0], ORB)      # alpha = force scale
    a = float(np.max(light.alpha))
    tol, p, force = floor_of(light, alpha_max=0.5)
    assert a < 0.5 and force < 0.5
    assert tol == pytest.approx(ulps * eps * 0.5 / p.dt, rel=1e-12, abs=0)
    tol, p, force = floor_of(light)
    assert max(a, force) < 1.0
    assert tol == pytest.approx(ulps * eps * max(a, force) / p.dt, rel=1e-12, abs=0)
    lopsided = chain_equilibrium([1e4, 1.0], [4.0], ORB)             # force >> alpha
    tol, p, force = floor_of(lopsided)
    assert force > 1e3 * float(np.max(lopsided.alpha)) and force < 1.0
    assert tol == pytest.approx(ulps * eps * force / p.dt, rel=1e-12, abs=0)
    # a lone satellite: no links, so the rate bounds nothing (the relative tolerance
    # of the force scale stays), and an empty alpha_max is no error
    lone = chain_equilibrium([100.0], [], ORB)
    tol, p, force = floor_of(lone, alpha_max=1.0)
    assert tol == pytest.approx(1e-6 * force * p.n, rel=1e-12, abs=0)
