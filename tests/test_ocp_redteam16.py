"""Defects a red-team sweep of ``solve_reconfiguration`` found (sixteenth session,
issue 9), pinned.

References, none of them the code under test: link lengths from the positions; the
relative two-body acceleration of a satellite at rest in the rotating frame written
out here, ``-mu (R + r)/|R + r|^3 + mu/R^2 e_x + n^2 (x, y, 0) + F/m``; the geometry
of the start (two satellites exactly ``min_distance`` apart).
"""

import re

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import chain_equilibrium
from momex_opt.exceptions import SolveFailed
from momex_opt.ocp import ReconfigurationProblem, evidence, solve_reconfiguration
from momex_opt.ocp import api
from momex_opt.status import SolveStatus

ORB = mx.Orbit(radius=6800e3)


def _lengths(eq):
    i, j = np.asarray(eq.links).T
    return np.linalg.norm(eq.positions[i] - eq.positions[j], axis=1)


# ------------------------------------------------------------ link floors
def test_a_pair_far_along_track_is_solved_and_its_floor_is_its_own():
    # 10 m -> 20 m, 20 km along-track: the length scale is 20 km, and a floor of 1e-3
    # of it (20 m) refused every trajectory of this pair ("solved_inaccurate",
    # link_length_m = 14.9 m)
    a = chain_equilibrium([1000.0, 100.0], [10.0], ORB, y=20000.0)
    b = chain_equilibrium([1000.0, 100.0], [20.0], ORB, y=20000.0)
    p = ReconfigurationProblem(a, b, ORB.period, intervals=40, min_distance=5.0)
    np.testing.assert_allclose(evidence.link_floors(p), [0.010], rtol=1e-12)
    assert evidence.tolerances(p)["link_length_m"] == pytest.approx(1e-8, rel=1e-12)
    sol = solve_reconfiguration(p)
    assert sol.success and sol.status is SolveStatus.SOLVED
    assert sol.violations["link_length_m"] == 0.0
    gap = np.linalg.norm(sol.hill[:, 0, :3] - sol.hill[:, 1, :3], axis=1)
    assert gap.min() >= 5.0 - 1e-6


def test_a_short_link_beside_a_long_one_is_held_without_a_violation():
    # a 0.1 m link and a 200 m link: the length scale is 133 m and the old floor
    # (0.133 m) was longer than the short link itself
    eq = chain_equilibrium([100.0, 100.0, 100.0], [0.1, 200.0], ORB)
    tgt = chain_equilibrium([100.0, 100.0, 100.0], [0.2, 200.0], ORB)
    p = ReconfigurationProblem(eq, tgt, ORB.period, intervals=4, min_distance=0.05)
    np.testing.assert_allclose(evidence.link_floors(p),
                               1e-3 * np.minimum(_lengths(eq), _lengths(tgt)), rtol=1e-12)
    np.testing.assert_allclose(evidence.link_floors(p), [1e-4, 0.2], rtol=1e-9)
    hill = np.zeros((5, 3, 6))
    hill[:, :, :3] = eq.positions
    alpha = np.tile(np.asarray(eq.alpha, float), (4, 1))
    v = evidence.evaluate(p, hill, alpha, np.zeros((4, 3, 3)))["violations"]
    assert v["link_length_m"] == 0.0
    # the same held plan with the short link at a fifth of its floor: refused, by
    # the floor minus the link's length (held at rest, the sampled length is its own)
    z = eq.positions[:, 2].copy()
    m = np.array([100.0, 100.0, 100.0])
    z[1] = z[0] - 2e-5                                   # a 20 um link ...
    z -= np.dot(m, z) / m.sum()                          # ... centre of mass kept at 0
    short = mx.chain_equilibrium_from_positions(m, z, ORB)
    hill[:, :, :3] = short.positions
    alpha = np.tile(np.asarray(short.alpha, float), (4, 1))
    v = evidence.evaluate(p, hill, alpha, np.zeros((4, 3, 3)))["violations"]
    assert v["link_length_m"] == pytest.approx(1e-4 - 2e-5, rel=1e-6)
    assert "link_length_m" in evidence.within(p, v)


# ------------------------------------------------------------ bounds at the end nodes
def _pair(md, K=20):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORB, y=10.0)
    return ReconfigurationProblem(a, b, ORB.period, intervals=K, min_distance=md)


def _margin(p, sol, k, i, j):
    """The SCP's between-node margin of pair (i, j) on interval k, m, from the returned
    nodes and controls: 2 dt^2/8 times the larger relative acceleration at its two
    nodes (node n with the controls of interval n, the last node with the last's)."""
    from momex_opt.ocp.models import rhs_numpy
    g = rhs_numpy(p)
    K = p.intervals

    def rel(n):
        c = min(n, K - 1)
        a = g(0.0, sol.hill[n].ravel(), sol.alpha[c], sol.thrust[c]).reshape(-1, 6)[:, 3:]
        return float(np.linalg.norm(a[i] - a[j]))
    return 2.0 * p.dt ** 2 / 8.0 * max(rel(k), rel(k + 1))


def test_a_start_at_min_distance_names_the_between_node_margin():
    p = _pair(110.0)
    assert _lengths(p.start)[0] == pytest.approx(110.0, rel=1e-12)   # exactly on it
    sol = solve_reconfiguration(p)
    assert not sol.success
    tip = re.search(r"satellites 0 and 1 are ([0-9.]+) m apart at the start, within the "
                    r"between-node margin \(([0-9.e+-]+) m\) of min_distance = 110 m: "
                    r"at the last iterate's accelerations on that interval the bound "
                    r"cannot be certified there", sol.message)
    assert tip, sol.message
    assert float(tip.group(1)) == pytest.approx(110.0, rel=1e-6)
    assert float(tip.group(2)) > 0.0
    # the first interval's margin (3 digits in the message)
    assert float(tip.group(2)) == pytest.approx(_margin(p, sol, 0, 0, 1), rel=6e-3)
    assert ("at the last iterate's accelerations on that interval the bound cannot be "
            "certified there (a plan that moves less there needs less margin); lower "
            "min_distance below the start spacing by more than the margin, or use more "
            "intervals (the margin falls with the square of the interval)") in sol.message
    assert "at the target" not in sol.message            # the target is 220 m apart


def test_room_below_the_start_spacing_solves_without_the_tip():
    # at 20 intervals a 1 m gap is less than the margin (~4 m), which the tip says; at
    # 60 intervals (a ninth of the margin) the same bound solves
    short = solve_reconfiguration(_pair(109.0, K=20))
    assert not short.success and "within the between-node margin" in short.message
    sol = solve_reconfiguration(_pair(109.0, K=60))
    assert sol.success, sol.message
    assert "between-node margin" not in sol.message


# ------------------------------------------------------------ nonlinear target
def _two_body_residual(eq, alpha):
    """Largest acceleration of the satellites at rest at eq.positions, two-body
    gravity about the circular reference, with link forces alpha (m/s^2)."""
    mu, R, n = eq.orbit.mu, eq.orbit.radius, eq.orbit.n
    r = eq.positions
    Rv = r + np.array([R, 0.0, 0.0])
    acc = (-mu * Rv / np.linalg.norm(Rv, axis=1)[:, None] ** 3
           + np.array([mu / R ** 2, 0.0, 0.0]) + n ** 2 * r * np.array([1.0, 1.0, 0.0]))
    m = np.asarray(eq.masses, float)
    for (i, j), a in zip(np.asarray(eq.links), alpha):
        e = (r[i] - r[j]) / np.linalg.norm(r[i] - r[j])
        acc[i] += a * e / m[i]
        acc[j] -= a * e / m[j]
    return float(np.linalg.norm(acc, axis=1).max())


def test_nonlinear_dynamics_notes_that_the_target_is_no_two_body_equilibrium():
    a = chain_equilibrium([1000.0, 100.0], [100e3], ORB, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [50e3], ORB, y=10.0)
    p = ReconfigurationProblem(a, b, ORB.period, intervals=20, min_distance=4545.0,
                               dynamics="nonlinear")
    note = api._nonlinear_target_note(p, evidence.tolerances(p))
    want = _two_body_residual(b, b.alpha)
    assert want == pytest.approx(5.78e-4, rel=1e-2)       # the red team's figure
    got = re.search(r"accelerates by up to ([0-9.e+-]+) m/s\^2 \(over n\^2: ([0-9.e+-]+) m\)",
                    note)
    assert got, note
    assert float(got.group(1)) == pytest.approx(want, rel=2e-3)
    assert float(got.group(2)) == pytest.approx(want / ORB.n ** 2, rel=2e-3)
    # the Hill model: the target is its equilibrium, no note
    import dataclasses
    assert api._nonlinear_target_note(dataclasses.replace(p, dynamics="hill"),
                                      evidence.tolerances(p)) == ""
    # a residual within the terminal tolerance (over n^2): no note
    tol = dict(evidence.tolerances(p), terminal_position_m=1.01 * want / ORB.n ** 2)
    assert api._nonlinear_target_note(p, tol) == ""
    tol["terminal_position_m"] = 0.99 * want / ORB.n ** 2
    assert api._nonlinear_target_note(p, tol) != ""


# ------------------------------------------------------------ messages
def test_substeps_set_too_low_are_named_in_the_advice():
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORB, y=10.0)
    d = np.zeros((2, 6))
    d[0, 0] = 1.0
    p = ReconfigurationProblem(a, b, ORB.period, intervals=20, initial_deviation=d,
                               min_distance=5.0)
    sol = solve_reconfiguration(p, solver_options={"substeps": 1})
    assert not sol.success
    assert sol.violations["dynamics_position_m"] > sol.tolerances["dynamics_position_m"]
    assert ("the interval defects exceed their tolerance with "
            "solver_options['substeps'] = 1: raise it, or leave it None") in sol.message
    # the default substeps: solved, no such tip
    ok = solve_reconfiguration(p)
    assert ok.success and "substeps" not in ok.message


def test_solve_failed_states_the_status_once():
    p = _pair(60.0, K=20)
    with pytest.raises(SolveFailed) as e:
        solve_reconfiguration(p, solver_options={"max_iter": 1}, check=True)
    sol = e.value.result
    assert sol.status is SolveStatus.MAX_ITER
    assert not sol.message.startswith("max_iter: ")
    assert str(e.value) == f"reconfiguration not solved: max_iter: {sol.message}"


# ------------------------------------------------------------ second red team on the fixes
def test_link_floors_start_from_the_initial_state():
    # a deviation that starts a 100 m link at 5 cm: its floor is 50 um, not 0.1 m (every
    # plan was "too short"); one that spreads a 1 mm link to 10 m: floor 10 mm, not 1 um
    a = chain_equilibrium([100.0, 100.0], [100.0], ORB)
    b = chain_equilibrium([100.0, 100.0], [100.0], ORB, y=5.0)
    d = np.zeros((2, 6))
    d[0, 2] = -(100.0 - 0.05)                    # satellite 0 (top) moved down 99.95 m
    p = ReconfigurationProblem(a, b, ORB.period, intervals=4, initial_deviation=d)
    start = np.linalg.norm(p.initial_state()[0, :3] - p.initial_state()[1, :3])
    assert start == pytest.approx(0.05, rel=1e-9)
    np.testing.assert_allclose(evidence.link_floors(p), [5e-5], rtol=1e-9)
    # its initial velocities do not lengthen it
    d[0, 3:] = [0.03, -0.02, 0.01]
    p = ReconfigurationProblem(a, b, ORB.period, intervals=4, initial_deviation=d)
    np.testing.assert_allclose(evidence.link_floors(p), [5e-5], rtol=1e-9)
    a = chain_equilibrium([100.0, 100.0], [1e-3], ORB)
    b = chain_equilibrium([100.0, 100.0], [10.0], ORB)
    d = np.zeros((2, 6))
    d[0, 2], d[1, 2] = 5.0 - 5e-4, -(5.0 - 5e-4)     # spread to 10 m
    p = ReconfigurationProblem(a, b, ORB.period, intervals=4, initial_deviation=d)
    np.testing.assert_allclose(evidence.link_floors(p), [0.01], rtol=1e-9)
    # initial velocities do not lengthen a link
    d[0, 3:] = [1e-3, -2e-3, 3e-3]
    p = ReconfigurationProblem(a, b, ORB.period, intervals=4, initial_deviation=d)
    np.testing.assert_allclose(evidence.link_floors(p), [0.01], rtol=1e-9)


def test_a_link_held_still_beside_a_thrusting_satellite_is_not_short():
    from scipy.integrate import solve_ivp
    from momex_opt.formation import Equilibrium, combine_equilibria
    from momex_opt.ocp.models import rhs_numpy
    pair = chain_equilibrium([100.0, 100.0], [0.01], ORB)
    lone = lambda y: Equilibrium(np.array([50.0]), np.array([[0.0, y, 0.0]]),
                                 np.zeros((0, 2), int), np.zeros(0), ORB)
    a, b = combine_equilibria([pair, lone(500.0)]), combine_equilibria([pair, lone(1500.0)])
    K = 10
    p = ReconfigurationProblem(a, b, ORB.period, intervals=K, min_distance=0.005)
    alpha = np.tile(np.asarray(a.alpha, float), (K, 1))
    thrust = np.zeros((K, 3, 3))
    thrust[:2, 2, 1] = 1e-3                      # only the unlinked satellite thrusts
    g = rhs_numpy(p)
    X = np.zeros((K + 1, 3, 6))
    X[0] = p.initial_state()
    for k in range(K):
        r = solve_ivp(g, (0.0, p.dt), X[k].ravel(), method="DOP853", rtol=1e-13,
                      atol=1e-15, args=(alpha[k], thrust[k]))
        X[k + 1] = r.y[:, -1].reshape(3, 6)
    length = np.linalg.norm(X[:, 0, :3] - X[:, 1, :3], axis=1)
    np.testing.assert_allclose(length, 0.01, rtol=1e-9)         # the link never moves
    ev = evidence.evaluate(p, X, alpha, thrust)
    assert ev["violations"]["link_length_m"] == 0.0              # was 0.197 m "short"
    # the closest pair is the still one: its own (zero) relative acceleration sets its
    # margin, not the thrusting satellite's
    assert ev["min_pair_distance_m"] == pytest.approx(0.01, rel=1e-9)
    assert ev["violations"]["min_distance_m"] == 0.0


def _chain(spacing_start, spacing_target, K=20, **kw):
    a = chain_equilibrium([1000.0] * 3, spacing_start, ORB, y=10.0)
    b = chain_equilibrium([1000.0] * 3, spacing_target, ORB, y=10.0)
    return ReconfigurationProblem(a, b, ORB.period, intervals=K, **kw)


def test_the_tip_names_the_deepest_pair_and_the_target_end():
    # pairs (0,1) 12 m, (0,2) 22 m, (1,2) 10 m at the target (20 -> 12, 20 -> 10):
    # (1,2) sits exactly on min_distance = 10 m there; the start (20 m) is clear
    p = _chain([20.0, 20.0], [12.0, 10.0], min_distance=10.0)
    sol = solve_reconfiguration(p)
    assert not sol.success
    got = re.findall(r"satellites (\d) and (\d) are ([0-9.]+) m apart at the (\w+), within "
                     r"the between-node margin \(([0-9.e+-]+) m\)", sol.message)
    assert got and got[0][:2] == ("1", "2") and got[0][3] == "target", sol.message
    assert float(got[0][2]) == pytest.approx(10.0, rel=1e-6)
    # the last interval's margin
    assert float(got[0][4]) == pytest.approx(_margin(p, sol, p.intervals - 1, 1, 2), rel=6e-3)
    assert all(g[3] == "target" for g in got)


def test_the_tip_names_the_satellite_and_beam_at_the_start():
    # the beam of link 1 (satellites 1-2) is 12 m from satellite 0 at the start, that of
    # link 0 (satellites 0-1) is 10 m from satellite 2: beam_clearance = 10 m sits on
    # the second (the first in index order is less deep)
    p = _chain([12.0, 10.0], [24.0, 20.0], beam_clearance=10.0)
    sol = solve_reconfiguration(p)
    assert not sol.success
    got = re.search(r"satellite (\d) is ([0-9.]+) m from the beam of link (\d) at the "
                    r"(\w+), within the between-node margin \(([0-9.e+-]+) m\) of "
                    r"beam_clearance = 10 m", sol.message)
    assert got, sol.message
    assert (got.group(1), got.group(3), got.group(4)) == ("2", "0", "start")
    assert ("lower beam_clearance below the start clearance by more than the margin, or "
            "use more intervals") in sol.message
    assert float(got.group(2)) == pytest.approx(10.0, rel=1e-6)
    # the first interval's margin: satellite 2 against both ends of link 0
    want = max(_margin(p, sol, 0, 2, 0), _margin(p, sol, 0, 2, 1))
    assert float(got.group(5)) == pytest.approx(want, rel=6e-3)
    assert "at the target, within" not in sol.message


def test_the_tips_come_after_the_max_iter_advice():
    sol = solve_reconfiguration(_pair(110.0), solver_options={"max_iter": 3})
    assert sol.status is SolveStatus.MAX_ITER
    act = sol.message.split("; to act: ", 1)[1]
    assert act.index("continue from this point") < act.index("within the between-node")


def test_no_substeps_tip_when_the_defects_are_within_tolerance():
    # unsolved for its distance bound, with substeps set and every defect inside
    sol = solve_reconfiguration(_pair(110.0), solver_options={"substeps": 12})
    assert not sol.success
    assert sol.violations["dynamics_position_m"] <= sol.tolerances["dynamics_position_m"]
    assert sol.violations["dynamics_velocity_m_s"] <= sol.tolerances["dynamics_velocity_m_s"]
    assert "solver_options['substeps']" not in sol.message


def test_the_note_takes_each_satellites_acceleration_and_its_exact_threshold():
    import dataclasses
    from momex_opt.ocp.models import rhs_numpy
    # equal masses: both satellites leave with the same acceleration (the norm over
    # the whole array would say sqrt(2) times more)
    a = chain_equilibrium([100.0, 100.0], [100e3], ORB)
    b = chain_equilibrium([100.0, 100.0], [50e3], ORB)
    p = ReconfigurationProblem(a, b, ORB.period, intervals=20, min_distance=4545.0,
                               dynamics="nonlinear")
    want = _two_body_residual(b, b.alpha)
    note = api._nonlinear_target_note(p, evidence.tolerances(p))
    got = float(re.search(r"accelerates by up to ([0-9.e+-]+) m/s\^2", note).group(1))
    assert got == pytest.approx(want, rel=2e-3)
    # at exactly the threshold: no note (the model's own right-hand side gives it)
    acc = rhs_numpy(p)(0.0, p.final_state().ravel(), np.asarray(b.alpha, float),
                       np.zeros((2, 3))).reshape(2, 6)[:, 3:]
    edge = float(np.linalg.norm(acc, axis=1).max()) / ORB.n ** 2
    tol = dict(evidence.tolerances(p), terminal_position_m=edge)
    assert api._nonlinear_target_note(p, tol) == ""
    tol["terminal_position_m"] = np.nextafter(edge, 0.0)
    assert api._nonlinear_target_note(p, tol) != ""
    assert api._nonlinear_target_note(dataclasses.replace(p, dynamics="frozen"), tol) == ""


def test_the_pair_bound_finds_the_closest_chord_in_any_segment():
    # samples of r_i - r_j: far at first, closest (1.0 from 0) between samples 2 and 3
    path = np.array([[5.0, 5.0, 0.0], [3.0, 3.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0]])
    pos = np.zeros((4, 2, 3))
    pos[:, 0] = path
    acc = np.zeros((4, 2, 3))
    got = evidence._pair_lower_each(pos, (np.array([0]), np.array([1])), 0.0, 1.0, acc)
    np.testing.assert_allclose(got, [1.0], rtol=1e-12)
    # with a relative acceleration of 8 on the samples: minus 1.1 * 8 * h^2 / 8
    acc[2, 0] = [8.0, 0.0, 0.0]
    got = evidence._pair_lower_each(pos, (np.array([0]), np.array([1])), 100.0, 0.5, acc)
    np.testing.assert_allclose(got, [1.0 - 1.1 * 8.0 * 0.25 / 8.0], rtol=1e-12)


def test_one_interval_gets_the_tip_too():
    # K = 1: two nodes, both fixed; the pair starts exactly on min_distance
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORB, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [112.0], ORB, y=10.0)
    p = ReconfigurationProblem(a, b, 0.02 * ORB.period, intervals=1, min_distance=110.0)
    sol = solve_reconfiguration(p)
    assert not sol.success
    assert "satellites 0 and 1 are 110 m apart at the start, within" in sol.message, \
        sol.message
