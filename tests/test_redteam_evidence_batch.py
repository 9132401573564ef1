"""Red-team tests of the batched evidence and of the SCP's second-order correction (issue 9).

References, none of them the code under test:
* ``_own_rhs``: Hill's equations, relative two-body motion (direct, not Battin's form)
  and the frozen-direction model, written out here from the module docstring of
  ``momex_opt.ocp.models``; each interval integrated alone by scipy (DOP853, rtol 3e-14)
  from its node, or in long double by 2000 classical RK4 steps (``_ld_end``);
* the geometry of the distance checks (pair distances, point-to-segment distances)
  computed here on 4000 points of those integrations;
* subproblem solves counted by wrapping ``_Transcription.subproblem``.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, evidence, solve_reconfiguration
from momex_opt.ocp import scp
from momex_opt.status import SolveStatus

R = 6800e3
ORB = mx.Orbit(R)


def _own_rhs(problem, dtype=float):
    """SI right-hand side of the problem's model, written independently of rhs_numpy."""
    eq = problem.start
    n, mu, R0 = dtype(eq.n), dtype(eq.orbit.mu), dtype(eq.orbit.radius)
    m = np.asarray(eq.masses, dtype=dtype)
    links = [tuple(int(v) for v in l) for l in np.asarray(eq.links).reshape(-1, 2)]
    p0 = np.asarray(problem.initial_state()[:, :3], dtype=dtype)
    a0 = np.asarray(eq.alpha, dtype=dtype)

    def f(t, y, alpha, thrust):
        h = np.asarray(y, dtype=dtype).reshape(-1, 6)
        r, v = h[:, :3], h[:, 3:]
        a = np.array(thrust, dtype=dtype)
        for l, (i, j) in enumerate(links):
            d = r[i] - r[j]
            if problem.dynamics == "frozen":
                r0 = p0[i] - p0[j]
                d0 = np.sqrt(np.sum(r0 * r0))
                e = r0 / d0
                dr = d - r0
                F = dtype(alpha[l]) * e + a0[l] / d0 * (dr - np.sum(dr * e) * e)
            else:
                F = dtype(alpha[l]) * d / np.sqrt(np.sum(d * d))
            a[i] += F / m[i]
            a[j] -= F / m[j]
        if problem.dynamics == "nonlinear":
            # -mu ((R0 e + r)/rho^3 - R0 e/R0^3) without cancellation: with
            # D = rho^2 - R0^2 = 2 R0 x + |r|^2, 1/rho^3 - 1/R0^3 =
            # -D (R0^4 + R0^2 rho^2 + rho^4) / ((R0^3 + rho^3) rho^3 R0^3)
            D = 2 * R0 * r[:, 0] + np.sum(r * r, axis=1)
            rho2 = R0 * R0 + D
            rho3 = rho2 * np.sqrt(rho2)
            w = -D * (R0 ** 4 + R0 * R0 * rho2 + rho2 * rho2) / ((R0 ** 3 + rho3) * rho3 * R0 ** 3)
            grav = -mu * r / rho3[:, None]
            grav[:, 0] -= mu * R0 * w
            a += grav
            a[:, 0] += n * n * r[:, 0] + 2 * n * v[:, 1]
            a[:, 1] += n * n * r[:, 1] - 2 * n * v[:, 0]
        else:
            a[:, 0] += 3 * n * n * r[:, 0] + 2 * n * v[:, 1]
            a[:, 1] += -2 * n * v[:, 0]
            a[:, 2] += -n * n * r[:, 2]
        return np.concatenate([v, a], axis=1).ravel()
    return f


def _own_interval(problem, y0, alpha, thrust, dense=False):
    f = _own_rhs(problem)
    scale = max(float(np.abs(y0).max()), 1e-9)
    return solve_ivp(f, (0.0, problem.dt), np.ravel(y0), method="DOP853", rtol=3e-14,
                     atol=1e-16 * scale, dense_output=dense, args=(alpha, thrust))


def _ld_end(problem, y0, alpha, thrust, steps=2000):
    """End of one interval in long double, classical RK4 (error ~1e-17 of the state)."""
    LD = np.longdouble
    f = _own_rhs(problem, LD)
    y, h = np.asarray(np.ravel(y0), dtype=LD), LD(problem.dt) / steps
    for _ in range(steps):
        k1 = f(0, y, alpha, thrust)
        k2 = f(0, y + h / 2 * k1, alpha, thrust)
        k3 = f(0, y + h / 2 * k2, alpha, thrust)
        k4 = f(0, y + h * k3, alpha, thrust)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y.astype(float)


def _pair_problem(intervals, **kw):
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORB)
    return ReconfigurationProblem(s, t, 0.5 * ORB.period, intervals=intervals, **kw)


def _five(dynamics="hill", intervals=37, **kw):
    """A three-craft chain and a pair side by side: 5 satellites, 3 links, 5 masses."""
    a = mx.chain_equilibrium_from_positions([100.0, 50.0, 80.0], [24.0, 0.0, -30.0], ORB)
    b = mx.chain_equilibrium_from_positions([60.0, 40.0], [20.0, -30.0], ORB, y=50.0)
    s = mx.combine_equilibria([a, b])
    a2 = mx.chain_equilibrium_from_positions([100.0, 50.0, 80.0], [30.0, 0.0, -37.5], ORB)
    b2 = mx.chain_equilibrium_from_positions([60.0, 40.0], [25.0, -37.5], ORB, y=50.0)
    return ReconfigurationProblem(s, mx.combine_equilibria([a2, b2]), 0.4 * ORB.period,
                                  intervals=intervals, dynamics=dynamics, **kw)


def _chain_nodes(p, alpha, thrust):
    """Nodes that follow exactly (own integration) from the initial state."""
    hill = np.empty((p.intervals + 1, p.nsats, 6))
    hill[0] = p.initial_state()
    for k in range(p.intervals):
        hill[k + 1] = _own_interval(p, hill[k], alpha[k], thrust[k]).y[:, -1].reshape(-1, 6)
    return hill


# ------------------------------------------------------------ (a) a bad interval
@pytest.mark.parametrize("K, bad", [(1, 1), (99, 99), (100, 100), (101, 101), (101, 100),
                                    (250, 201), (250, 137)])
def test_one_defect_just_above_tolerance_among_many_good_intervals_is_found(K, bad):
    p = _pair_problem(K)
    rng = np.random.default_rng(K)
    alpha = np.tile(p.start.alpha, (K, 1)) * (1 + 0.1 * rng.random((K, 1)))
    thrust = rng.normal(0.0, 1e-6, (K, p.nsats, 3))
    hill = _chain_nodes(p, alpha, thrust)
    tol = evidence.tolerances(p)
    for what, col, name in (("position", 2, "dynamics_position_m"),
                            ("velocity", 4, "dynamics_velocity_m_s")):
        for factor, found in ((1.02, True), (0.98, False)):
            h = hill.copy()
            h[bad, 1, col] += factor * tol[name]           # node `bad` misses by that much
            ev = evidence.evaluate(p, h, alpha, thrust)
            assert (name in evidence.within(p, ev["violations"])) is found, (what, factor)
            # the reported worst defect is the one put in (own integration: exact chain)
            assert ev["violations"][name] == pytest.approx(factor * tol[name], rel=1e-4)


# ------------------------------------------------------------ (a) mixed magnitudes
@pytest.mark.parametrize("dynamics", ["hill", "nonlinear"])
def test_intervals_of_mm_and_km_states_in_one_batch_are_each_held_to_their_own_scale(dynamics):
    p = _pair_problem(100, dynamics=dynamics)
    rng = np.random.default_rng(5)
    C, N = 100, p.nsats
    scales = np.where(np.arange(C) % 2 == 0, 1e-3, 1.0) * np.where(np.arange(C) % 3 == 0,
                                                                    10.0, 1.0)
    base = p.initial_state()
    nodes = np.empty((C, N, 6))
    nodes[:, :, :3] = (base[None, :, :3] + rng.normal(0, 5.0, (C, N, 3))) * scales[:, None, None]
    nodes[:, :, 3:] = rng.normal(0, 1e-2, (C, N, 3)) * scales[:, None, None]
    alpha = np.asarray(p.start.alpha)[None, :] * scales[:, None]
    thrust = rng.normal(0, 1e-6, (C, N, 3)) * scales[:, None, None]
    ends, _, _ = evidence.integrate_batch(p, nodes, p.dt, alpha, thrust, 4)
    for k in range(0, C, 7):
        ref = _own_interval(p, nodes[k], alpha[k], thrust[k]).y[:, -1]
        s = np.abs(nodes[k]).max()
        # a shared absolute tolerance (the km intervals') would leave the mm ones at
        # ~1e-10 m, 1e-7 of their size
        np.testing.assert_allclose(ends[k].ravel(), ref, rtol=0, atol=1e-12 * s)


# ------------------------------------------------------------ (a) several links, models
@pytest.mark.parametrize("dynamics", ["hill", "nonlinear", "frozen"])
def test_batch_of_a_five_craft_three_link_formation_matches_own_integration(dynamics):
    p = _five(dynamics)
    K, N, L = p.intervals, p.nsats, p.nlinks
    rng = np.random.default_rng(21)
    nodes = np.repeat(p.initial_state()[None], K, axis=0)
    nodes[:, :, :3] += rng.normal(0, 2.0, (K, N, 3))
    nodes[:, :, 3:] += rng.normal(0, 1e-3, (K, N, 3))
    alpha = np.abs(np.asarray(p.start.alpha)[None] * (1 + rng.standard_normal((K, L))))
    thrust = rng.normal(0, 1e-5, (K, N, 3))
    samples = 8
    ends, pts, acc = evidence.integrate_batch(p, nodes, p.dt, alpha, thrust, samples)
    f = _own_rhs(p)
    ts = np.linspace(0.0, p.dt, samples + 1)
    for k in range(K):
        r = _own_interval(p, nodes[k], alpha[k], thrust[k], dense=True)
        s = np.abs(r.y).max()
        np.testing.assert_allclose(ends[k].ravel(), r.y[:, -1], rtol=0, atol=1e-12 * s)
        np.testing.assert_allclose(pts[k].reshape(samples + 1, -1), r.sol(ts).T, rtol=0,
                                   atol=1e-10 * s)
        own_acc = np.array([f(0, y, alpha[k], thrust[k]).reshape(N, 6)[:, 3:]
                            for y in pts[k].reshape(samples + 1, -1)])
        np.testing.assert_allclose(acc[k], own_acc, rtol=1e-9, atol=1e-18)


# ------------------------------------------------------------ (b) old vs batched
def test_batched_and_one_interval_evidence_agree_and_both_meet_a_long_double_reference(
        monkeypatch):
    p = _five("hill", intervals=8, min_distance=3.0, beam_clearance=1.0)
    K, N = p.intervals, p.nsats
    rng = np.random.default_rng(8)
    alpha = np.tile(p.start.alpha, (K, 1)) * (1 + 0.2 * rng.random((K, p.nlinks)))
    alpha[-1] = p.target.alpha
    thrust = rng.normal(0, 1e-6, (K, N, 3))
    hill = _chain_nodes(p, alpha, thrust)
    hill[1:] += rng.normal(0, 1e-8, hill[1:].shape)        # solver-sized defects
    new = evidence.evaluate(p, hill, alpha, thrust)
    monkeypatch.setattr(evidence, "BATCH", 1)
    one = evidence.evaluate(p, hill, alpha, thrust)
    scale = float(np.abs(hill).max())
    for key in new["violations"]:
        if key.startswith("dynamics_"):
            # integration noise: ~1e-15 of the state, but 1e-4..1e-3 of a 1e-8 m defect
            assert abs(new["violations"][key] - one["violations"][key]) <= 1e-13 * scale
        else:
            assert new["violations"][key] == pytest.approx(one["violations"][key],
                                                           rel=1e-9, abs=1e-300)
    for key in ("min_pair_distance_m", "min_beam_distance_m", "open_loop_terminal_position_m",
                "objective", "propellant"):
        assert new[key] == pytest.approx(one[key], rel=1e-9), key
    # the defects each path reports, against ends integrated in long double
    ref = np.array([_ld_end(p, hill[k], alpha[k], thrust[k]) for k in range(K)])
    d = np.abs(ref.reshape(K, N, 6) - hill[1:])
    for ev in (new, one):
        assert abs(ev["violations"]["dynamics_position_m"] - d[..., :3].max()) <= 1e-12 * scale
        assert abs(ev["violations"]["dynamics_velocity_m_s"] - d[..., 3:].max()) <= 1e-12 * scale


# ------------------------------------------------------------ (a) fallback, boundaries
def test_a_collapsed_link_in_a_batch_of_101_leaves_every_other_number_as_one_by_one(
        monkeypatch):
    p = _five("hill", intervals=101, min_distance=3.0, beam_clearance=1.0)
    K = p.intervals
    hill = np.zeros((K + 1, p.nsats, 6))
    hill[:, :, :3] = p.start.positions                 # the equilibrium: no defect
    alpha = np.tile(p.start.alpha, (K, 1))
    thrust = np.random.default_rng(57).normal(0.0, 1e-6, (K, p.nsats, 3))
    hill[57, 1, :3] = hill[57, 0, :3]                  # a beam of zero length at node 57
    ev = evidence.evaluate(p, hill, alpha, thrust)
    assert ev["violations"]["dynamics_position_m"] == float("inf")
    assert "link_length_m" in evidence.within(p, ev["violations"])
    monkeypatch.setattr(evidence, "BATCH", 1)
    one = evidence.evaluate(p, hill, alpha, thrust)
    assert ev["violations"] == one["violations"]
    # the other intervals' distances are still measured: at most the nodes' own
    # distances (node 57 also starts interval 57)
    pos = p.start.positions
    i, j = np.triu_indices(p.nsats, 1)
    pair = np.linalg.norm(pos[i] - pos[j], axis=1)
    assert ev["min_pair_distance_m"] <= pair.min() + 1e-9
    assert ev["min_pair_distance_m"] == pytest.approx(one["min_pair_distance_m"], rel=1e-12)
    # the open-loop flight from the initial state, every interval flown (the code
    # before batching skipped the flight of an interval whose node was bad)
    y = p.initial_state()
    for k in range(K):
        y = _own_interval(p, y, alpha[k], thrust[k]).y[:, -1].reshape(-1, 6)
    drift = np.abs(y[:, :3] - p.final_state()[:, :3]).max()
    assert ev["open_loop_terminal_position_m"] == pytest.approx(drift, rel=1e-9)


# ------------------------------------------------------------ (a) near passes in a batch
def _point_segment(pt, a, b):
    ab = b - a
    t = np.clip(np.sum((pt - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0, 1)
    return np.linalg.norm(pt - (a + t[..., None] * ab), axis=-1)


@pytest.mark.parametrize("miss", [0.6, 1.6, 4.0])
def test_near_passes_between_samples_inside_a_batch_are_bounded_below(miss):
    # satellite 3 (of the pair at y = 50) flies through the plane of the chain's beams
    # in the middle of interval 11, `miss` metres beside the beam 0-1 (x offset)
    p = _five("hill", intervals=30, min_distance=3.0, beam_clearance=2.0)
    K, N = p.intervals, p.nsats
    alpha = np.tile(p.start.alpha, (K, 1))
    thrust = np.zeros((K, N, 3))
    hill = np.zeros((K + 1, N, 6))
    hill[:, :, :3] = p.start.positions
    k = 11
    v = 0.4                                                    # m/s along -y
    hill[k, 3, :3] = [miss, v * p.dt / 2, 12.0]
    hill[k, 3, 4] = -v
    r = _own_interval(p, hill[k], alpha[k], thrust[k], dense=True)
    hill[k + 1] = r.y[:, -1].reshape(N, 6)
    ev = evidence.evaluate(p, hill, alpha, thrust)
    # own geometry on 4000 points of interval k (the other intervals are static)
    Y = r.sol(np.linspace(0, p.dt, 4000)).T.reshape(-1, N, 6)[:, :, :3]
    links = np.asarray(p.start.links)
    beam = min(_point_segment(Y[:, s], Y[:, a], Y[:, b]).min()
               for s in range(N) for a, b in links if s not in (a, b))
    i, j = np.triu_indices(N, 1)
    pair = np.linalg.norm(Y[:, i] - Y[:, j], axis=2).min()
    static = p.start.positions
    pair = min(pair, np.linalg.norm(static[i] - static[j], axis=1).min())
    assert ev["min_beam_distance_m"] <= beam + 1e-9
    assert ev["min_pair_distance_m"] <= pair + 1e-9
    if beam < p.beam_clearance:
        assert "beam_clearance_m" in evidence.within(p, ev["violations"])
    if pair < p.min_distance:
        assert "min_distance_m" in evidence.within(p, ev["violations"])


# ------------------------------------------------------------ (c) second-order correction
def _three(intervals=8):
    s = mx.chain_equilibrium_from_positions([100.0] * 3, [30.0, 0.0, -30.0], ORB)
    t = mx.chain_equilibrium_from_positions([100.0] * 3, [60.0, 0.0, -60.0], ORB)
    dev = np.zeros((3, 6))
    dev[0, 1] = 3.0
    return ReconfigurationProblem(s, t, 0.5 * ORB.period, intervals=intervals,
                                  initial_deviation=dev, beam_clearance=2.0, min_distance=5.0)


@pytest.mark.parametrize("max_iter", [3, 6, 9])
def test_correction_solves_count_against_max_iter(monkeypatch, max_iter):
    calls = []
    orig = scp._Transcription.subproblem

    def counting(self, *a, **k):
        if self.p.dynamics == "hill":                  # the exact stage (after "frozen")
            calls.append(k.get("shift") is not None)
        return orig(self, *a, **k)
    monkeypatch.setattr(scp._Transcription, "subproblem", counting)
    # (the frozen start named: the default would run the straight guess after it)
    sol = solve_reconfiguration(_three(), solver_options={"max_iter": max_iter},
                                warm_start="frozen")
    assert any(calls), "no correction was tried: the attack did not reach it"
    exact = [h for h in sol.history if h["stage"] == "hill"]
    assert len(calls) == max_iter
    assert sum(1 + ("certificate" in h) + ("second_order" in h) for h in exact) == max_iter
    assert sol.status is SolveStatus.MAX_ITER and not sol.success


@pytest.mark.parametrize("value", [1, 0, "yes", None, np.float64(1.0)])
def test_second_order_must_be_a_python_bool(value):
    with pytest.raises(InputError, match="second_order"):
        solve_reconfiguration(_three(), solver_options={"second_order": value})


def _own_worst_defect(sol):
    p, worst = sol.problem, 0.0
    for k in range(p.intervals):
        r = _own_interval(p, sol.hill[k], sol.alpha[k], sol.thrust[k])
        worst = max(worst, float(np.abs(r.y[:, -1].reshape(-1, 6)[:, :3]
                                        - sol.hill[k + 1][:, :3]).max()))
    return worst


# (was an open finding, strict xfail: with the correction the run ended "locally
# infeasible": the distance rows at MARGIN_FACTOR x the margin were met by buying the
# extra margin with defects, which the 1x model counts as a predicted increase, read
# as a stationary infeasibility; fixed by pricing the extra margin's slack apart)
def test_three_craft_8_intervals_solved_without_the_correction_is_solved_with_it():
    off = solve_reconfiguration(_three(8), solver_options={"second_order": False})
    assert off.success, off.message                     # the problem is solvable
    assert _own_worst_defect(off) <= off.tolerances["dynamics_position_m"]
    on = solve_reconfiguration(_three(8))
    assert on.status is not SolveStatus.NOT_CONVERGED, on.message
    assert on.success, on.message
    assert _own_worst_defect(on) <= on.tolerances["dynamics_position_m"]


def test_default_start_bounds_each_of_its_two_runs_by_max_iter(monkeypatch):
    # by default a failed run from the frozen start is followed by one from the
    # straight guess: max_iter bounds each exact run (and the frozen stage) on its own
    calls = []
    orig = scp._Transcription.subproblem

    def counting(self, *a, **k):
        calls.append(self.p.dynamics)
        return orig(self, *a, **k)
    monkeypatch.setattr(scp._Transcription, "subproblem", counting)
    sol = solve_reconfiguration(_three(), solver_options={"max_iter": 8})
    assert sol.status is SolveStatus.MAX_ITER and not sol.success
    frozen = [h for h in sol.history if h["stage"] == "frozen"]
    assert frozen[-1].get("certificate") == "solved"      # the frozen stage converged
    assert calls.count("hill") == 16 and calls.count("frozen") <= 8
    assert sol.iterations == len(calls)
    assert sum(h.get("start") == "straight" for h in sol.history) >= 1
