"""The evidence checker, function by function (mutation survivors of issue 13,
momex_opt.ocp.evidence).

No optimizer runs here. References, none of them the code under test:

* the tolerances written out from the module's rule (1e-6 of each scale of
  :class:`~momex_opt.ocp.models.Scaling`, and of a bound when that is smaller);
* the interpolation-error bound ``1.1 * (2 amax) h^2 / 8`` and the geometry of the
  distance checks (a point's distance from a chord, sampled on 20001 points; the
  separating-plane margins worked out by hand for two samples);
* a harmonic oscillator integrated in closed form (``integrate_interval`` takes any
  right-hand side);
* held equilibria: a chain at rest with its own alpha stays where it is (Eq. 3), so
  the defects, distances and terminal errors of a plan made of held equilibria are
  differences of the equilibria's positions, computed here from the arrays.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.ocp import ReconfigurationProblem, evidence
from momex_opt.ocp.models import Scaling, rhs_numpy

ORB = mx.Orbit(6800e3)
M3 = [100.0, 50.0, 80.0]
START = mx.chain_equilibrium_from_positions(M3, [24.0, 0.0, -30.0], ORB)
CLOSE = mx.chain_equilibrium_from_positions(M3, [12.0, 0.0, -15.0], ORB)   # half the gaps
TARGET = mx.chain_equilibrium_from_positions(M3, [48.0, 0.0, -60.0], ORB)
KEYS = ["dynamics_position_m", "dynamics_velocity_m_s", "initial_position_m",
        "initial_velocity_m_s", "terminal_position_m", "terminal_velocity_m_s",
        "alpha_negative_N", "alpha_max_N", "alpha_final_N", "alpha_rate_N_s",
        "thrust_max_m_s2", "min_distance_m", "beam_clearance_m", "link_length_m"]


def _lengths(eq):
    """Each link's length, m, from the positions (links 0-1 and 1-2 of a chain)."""
    return np.array([np.linalg.norm(eq.positions[1] - eq.positions[0]),
                     np.linalg.norm(eq.positions[2] - eq.positions[1])])


#: the link floors of _problem: 1e-3 of the shorter of each link's start and target
#: lengths (24 m and 30 m at the start, 48 m and 60 m at the target)
FLOORS = 1e-3 * np.minimum(_lengths(START), _lengths(TARGET))


def _problem(K=4, **kw):
    return ReconfigurationProblem(START, TARGET, 0.3 * ORB.period, intervals=K, **kw)


def _held(p, eqs):
    """Nodes at rest at the given equilibria (K+1 of them) and each interval's alpha
    = its starting equilibrium's (held: the interval ends where it starts)."""
    hill = np.zeros((len(eqs), p.nsats, 6))
    for k, e in enumerate(eqs):
        hill[k, :, :3] = e.positions
    alpha = np.array([np.asarray(e.alpha, float) for e in eqs[:-1]])
    return hill, alpha


def _max_abs(a, b):
    return max(abs(float(x) - float(y)) for x, y in zip(np.ravel(a), np.ravel(b)))


# ------------------------------------------------------------------- tolerances
def test_tolerances_are_one_millionth_of_each_scale():
    dev = np.zeros((3, 6))
    dev[0, 0] = 70.0                           # larger than both length scales (30, 60 m)
    p = _problem(initial_deviation=dev)
    n = ORB.n
    ell, mref = 70.0, 100.0
    want = {"dynamics_position_m": ell, "dynamics_velocity_m_s": ell * n,
            "initial_position_m": ell, "initial_velocity_m_s": ell * n,
            "terminal_position_m": ell, "terminal_velocity_m_s": ell * n,
            "alpha_negative_N": mref * ell * n * n, "alpha_max_N": mref * ell * n * n,
            "alpha_final_N": mref * ell * n * n, "alpha_rate_N_s": mref * ell * n ** 3,
            "thrust_max_m_s2": ell * n * n, "min_distance_m": ell,
            "beam_clearance_m": ell, "link_length_m": None}
    # the link floors are bounds; from the initial state: satellite 0 is moved 70 m
    # radially, so link 0-1 starts sqrt(70^2 + 24^2) = 74 m long (floor 1e-3 x 48 m,
    # its target length) and link 1-2 sets the tolerance, 1e-3 x its 30 m start
    z = START.positions[:, 2]
    start = np.array([np.hypot(70.0, z[0] - z[1]), abs(z[1] - z[2])])
    floors = 1e-3 * np.minimum(start, _lengths(TARGET))
    np.testing.assert_allclose(floors, [0.048, 0.030], rtol=1e-12)
    np.testing.assert_allclose(evidence.link_floors(p), floors, rtol=1e-12)
    want["link_length_m"] = floors.min()
    tol = evidence.tolerances(p)
    assert list(tol) == KEYS
    for k in KEYS:
        assert tol[k] == pytest.approx(1e-6 * want[k], rel=1e-12, abs=0), k


def test_a_bound_smaller_than_its_scale_sets_its_tolerance_and_a_larger_one_does_not():
    sc = Scaling.of(_problem())
    f_unit, a_unit = sc.m_ref * sc.ell * sc.n ** 2, sc.ell * sc.n ** 2
    amax_t = float(np.max(TARGET.alpha))
    # per-link bounds: the smaller one counts
    # (rates below their unit, 8.6e-6 N/s, yet above the 1.8e-6 N/s that START's forces
    # need to reach TARGET's)
    small = _problem(thrust_max=1e-3 * a_unit, alpha_max=[2 * amax_t, 1.1 * amax_t],
                     alpha_rate_max=[0.3 * f_unit * sc.n, 0.9 * f_unit * sc.n])
    tol = evidence.tolerances(small)
    assert tol["thrust_max_m_s2"] == pytest.approx(1e-6 * 1e-3 * a_unit, rel=1e-12, abs=0)
    assert 1.1 * amax_t < f_unit                         # the bound is the smaller
    assert tol["alpha_max_N"] == pytest.approx(1e-6 * 1.1 * amax_t, rel=1e-12, abs=0)
    assert tol["alpha_rate_N_s"] == pytest.approx(1e-6 * 0.3 * f_unit * sc.n, rel=1e-12, abs=0)
    big = _problem(thrust_max=10 * a_unit, alpha_max=1e3 * f_unit,
                   alpha_rate_max=1e3 * f_unit * sc.n)
    tol = evidence.tolerances(big)
    assert tol["thrust_max_m_s2"] == pytest.approx(1e-6 * a_unit, rel=1e-12, abs=0)
    assert tol["alpha_max_N"] == pytest.approx(1e-6 * f_unit, rel=1e-12, abs=0)
    assert tol["alpha_rate_N_s"] == pytest.approx(1e-6 * f_unit * sc.n, rel=1e-12, abs=0)


def test_within_accepts_a_violation_equal_to_its_tolerance_and_refuses_the_next_float():
    p = _problem()
    tol = evidence.tolerances(p)
    assert evidence.within(p, dict(tol)) == []
    assert evidence.within(p, {k: 0.0 for k in tol}) == []
    for k in ("dynamics_position_m", "link_length_m"):
        v = dict(tol)
        v[k] = np.nextafter(tol[k], np.inf)
        assert evidence.within(p, v) == [k]
        v[k] = float("nan")
        assert evidence.within(p, v) == [k]
    v = {k: 2 * t for k, t in tol.items()}
    assert evidence.within(p, v) == KEYS


# ------------------------------------------------------------------- pieces
def test_thrust_norms_per_axis_and_euclidean():
    thrust = np.array([[[3e-6, -4e-6, 0.0], [1e-6, 2e-6, -2e-6]],
                       [[0.0, 0.0, -5e-7], [-6e-6, 8e-6, 0.0]]])
    axis = evidence.thrust_norms(_problem(), thrust)
    l2 = evidence.thrust_norms(_problem(thrust_norm="l2"), thrust)
    np.testing.assert_allclose(axis, [[7e-6, 5e-6], [5e-7, 14e-6]], rtol=1e-14)
    np.testing.assert_allclose(l2, [[5e-6, 3e-6], [5e-7, 10e-6]], rtol=1e-14)


def test_curvature_is_the_linear_interpolation_error_of_twice_amax_plus_ten_percent():
    for amax, h in ((4.0, 3.0), (1e-6, 250.0)):
        assert evidence._curvature(amax, h) == pytest.approx(1.1 * (2 * amax) * h ** 2 / 8,
                                                             rel=1e-14)


def _chord_min(p0, p1, n=20001):
    s = np.linspace(0.0, 1.0, n)[:, None]
    return float(np.linalg.norm(p0 + s * (p1 - p0), axis=1).min())


@pytest.mark.parametrize("path", [
    [(-0.3, 0.2, 0.0), (0.3, 0.2, 0.0)],                    # sub-metre chord, mid pass
    [(-40.0, 3.0, 1.0), (60.0, 3.0, 1.0), (60.0, 50.0, 1.0)],  # long chord, mid pass
    [(5.0, 1.0, 0.0), (9.0, 2.0, 0.0)],                      # closest at the start
    [(9.0, 2.0, 0.0), (5.0, 1.0, 0.0)],                      # closest at the end
    [(2.0, 2.0, 2.0), (2.0, 2.0, 2.0), (3.0, -1.0, 0.5)],    # a chord of zero length
])
def test_pair_lower_bound_is_the_nearest_chord_point_minus_the_curvature(path):
    rel = np.array(path)                      # satellite 1 relative to satellite 0
    S = rel.shape[0]
    pos = np.zeros((S, 3, 3))
    pos[:, 0] = [10.0, -7.0, 3.0]
    pos[:, 1] = pos[:, 0] + rel
    pos[:, 2] = [500.0, 500.0, 500.0]        # far from both
    ref = min(_chord_min(rel[s], rel[s + 1]) for s in range(S - 1))
    got = evidence._pair_lower(pos, np.triu_indices(3, 1), 0.0, 1.0)
    assert got == pytest.approx(ref, rel=1e-7, abs=1e-9)
    # the other order of the pair: the same distances
    assert evidence._pair_lower(pos, (np.array([1]), np.array([0])), 0.0, 1.0) == \
        pytest.approx(ref, rel=1e-7, abs=1e-9)
    amax, h = 3e-4, 20.0
    assert evidence._pair_lower(pos, np.triu_indices(3, 1), amax, h) == pytest.approx(
        ref - 1.1 * 2 * amax * h * h / 8, rel=1e-7, abs=1e-9)


def _beam_pos(sat_path, N=3):
    """Beam 0-1 from (0,0,0) to (2,0,0), satellite 2 on ``sat_path`` (S, 3)."""
    sat_path = np.asarray(sat_path, float)
    pos = np.zeros((sat_path.shape[0], N, 3))
    pos[:, 1] = [2.0, 0.0, 0.0]
    pos[:, 2] = sat_path
    return pos


@pytest.mark.parametrize("sat, want", [
    ([(1.0, 3.0, 0.0)], 3.0),                        # beside the middle
    ([(1.0, 0.0, -0.5)], 0.5),                       # sub-metre beside the middle
    ([(2.3, 0.0, 0.0)], 0.3),                        # beyond the end b, on the axis
    ([(-0.4, 0.0, 0.0)], 0.4),                       # beyond the end a, on the axis
    ([(2.3, 0.4, 0.0)], 0.5),                        # beyond b and beside: |(0.3, 0.4)|
])
def test_beam_lower_bound_of_a_static_satellite_is_its_distance_from_the_segment(sat, want):
    links = np.array([[0, 1]])
    pos = _beam_pos(sat * 2)                         # two equal samples
    assert evidence._beam_lower(pos, links, 0.0, 1.0) == pytest.approx(want, rel=1e-12)
    assert evidence._beam_lower(pos, links, 2e-3, 5.0) == pytest.approx(
        want - 1.1 * 2 * 2e-3 * 25.0 / 8, rel=1e-12)


def test_beam_lower_bound_takes_the_normal_of_the_nearer_sample():
    links = np.array([[0, 1]])
    # sample 0 nearer (beyond b, r = (1, 1, 0)): plane normal (1, 1, 0)/sqrt 2, margins
    # e.(s - b) = 2/sqrt 2 at both samples
    pos = _beam_pos([(3.0, 1.0, 0.0), (1.0, 3.0, 0.0)])
    assert evidence._beam_lower(pos, links, 0.0, 1.0) == pytest.approx(np.sqrt(2), rel=1e-12)
    # the same two samples in the other order: sample 1 is the nearer one now
    assert evidence._beam_lower(pos[::-1].copy(), links, 0.0, 1.0) == pytest.approx(
        np.sqrt(2), rel=1e-12)
    # sample 1 nearer (r = (0, 1, 0)): normal (0, 1, 0), margins 3 and 1
    pos = _beam_pos([(1.0, 3.0, 0.0), (1.0, 1.0, 0.0)])
    assert evidence._beam_lower(pos, links, 0.0, 1.0) == pytest.approx(1.0, rel=1e-12)
    pos = _beam_pos([(3.0, 1.0, 0.0), (1.0, 0.5, 0.0), (1.0, 3.0, 0.0)])
    # first pair of samples: sample 1 nearer, normal (0, 1, 0): margins 1, 0.5 -> 0.5;
    # second pair: sample 1 (index 1) nearer again -> 0.5
    assert evidence._beam_lower(pos, links, 0.0, 1.0) == pytest.approx(0.5, rel=1e-12)


def test_beam_lower_bound_skips_the_links_of_the_satellite_itself():
    # a chain 0-1-2 along x: satellite 2 is 1 m beyond the beam 0-1, satellite 0 is 1 m
    # beyond the beam 1-2; every satellite lies on its own beams (distance 0), skipped
    pos = np.zeros((2, 3, 3))
    pos[:, 0, 0], pos[:, 1, 0], pos[:, 2, 0] = 0.0, 2.0, 3.0
    links = np.array([[0, 1], [1, 2]])
    assert evidence._beam_lower(pos, links, 0.0, 1.0) == pytest.approx(1.0, rel=1e-12)
    assert evidence._beam_lower(pos, links[::-1].copy(), 0.0, 1.0) == pytest.approx(1.0,
                                                                                  rel=1e-12)
    # a pair: no satellite outside its own link
    assert evidence._beam_lower(pos[:, :2].copy(), links[:1], 0.0, 1.0) == np.inf


# ------------------------------------------------------------------- integration
def _oscillator(t, y, w2, thrust):
    """One "satellite" whose axes are oscillators: r'' = -w2 r + thrust, y = (r, v)."""
    return np.concatenate([y[3:], -w2 * y[:3] + thrust])


def _oscillator_exact(y0, w2, thrust, t):
    """Closed form of :func:`_oscillator` at the times t, shape (len(t), 6)."""
    w = np.sqrt(w2)
    x0, v0 = np.asarray(y0[:3]) - thrust / w2, np.asarray(y0[3:])
    t = np.asarray(t, float)[:, None]
    x = x0 * np.cos(w * t) + v0 / w * np.sin(w * t) + thrust / w2
    v = -x0 * w * np.sin(w * t) + v0 * np.cos(w * t)
    return np.concatenate([x, v], axis=1)


@pytest.mark.parametrize("size", [1e-6, 1.0, 1e4])
def test_integrate_interval_is_the_oscillator_in_closed_form_at_any_state_size(size):
    w2, dt = 4e-6, 2500.0
    th = np.array([1e-3, -2e-3, 5e-4]) * 4e-6 * size
    y0 = np.array([1.0, -0.5, 0.7, 1e-3, 3e-3, -2e-3]) * size
    ref = _oscillator_exact(y0, w2, th, np.linspace(0.0, dt, 6))
    end, pts = evidence.integrate_interval(_oscillator, y0, dt, w2, th, 0)
    assert pts is None
    # held to its own size: an absolute tolerance of another size would leave ~1e-7 of it
    np.testing.assert_allclose(end, ref[-1], rtol=0, atol=1e-10 * size)
    end, pts = evidence.integrate_interval(_oscillator, y0, dt, w2, th, 5)
    assert pts.shape == (6, 1, 6)
    np.testing.assert_allclose(end, ref[-1], rtol=0, atol=1e-10 * size)
    np.testing.assert_allclose(pts[:, 0], ref, rtol=0, atol=1e-9 * size)


def test_integrate_interval_from_rest_at_the_origin_is_the_thrust_response():
    # y0 = 0: the scale floor (1e-9) sets the absolute tolerance
    w2, dt, th = 4e-6, 2500.0, np.array([3e-9, 0.0, -1e-9])
    end, _ = evidence.integrate_interval(_oscillator, np.zeros(6), dt, w2, th, 0)
    ref = _oscillator_exact(np.zeros(6), w2, th, [dt])[0]
    np.testing.assert_allclose(end, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_integrate_interval_samples_every_satellite_at_equal_times():
    # two satellites, 12 states: each coordinate an oscillator of its own
    w2, dt = 9e-6, 1800.0
    y0 = np.random.default_rng(4).normal(size=12) * np.tile(np.repeat([5.0, 1e-3], 3), 2)

    def g(t, y, a, th):
        h = y.reshape(2, 6)
        return np.concatenate([h[:, 3:], -w2 * h[:, :3]], axis=1).ravel()

    end, pts = evidence.integrate_interval(g, y0, dt, None, None, 4)
    assert pts.shape == (5, 2, 6)
    ts = np.linspace(0.0, dt, 5)
    for i in range(2):
        ref = _oscillator_exact(y0.reshape(2, 6)[i], w2, np.zeros(3), ts)
        np.testing.assert_allclose(pts[:, i], ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(end, pts[-1].ravel(), rtol=0, atol=1e-9)


def test_integrate_interval_reports_a_failed_integration_and_a_nonfinite_rhs():
    # y' = y^2 from 1 blows up at t = 1: scipy gives up (step size) before any inf
    with pytest.raises(evidence._NonFinite, match="step size"):
        evidence.integrate_interval(lambda t, y, a, th: y * y, np.array([1.0]), 2.0,
                                    None, None, 0)
    with pytest.raises(evidence._NonFinite, match="non-finite right-hand side"):
        evidence.integrate_interval(lambda t, y, a, th: y * np.nan, np.array([1.0]), 2.0,
                                    None, None, 3)
    rhs = evidence._checked(lambda t, y, a, th: y * a + th, 2.0, 1.0)
    np.testing.assert_array_equal(rhs(0.0, np.array([1.0, -3.0])), [3.0, -5.0])
    with pytest.raises(evidence._NonFinite):
        rhs(0.0, np.array([1.0, np.inf]))


def test_integrate_batch_accelerations_are_the_models_at_each_sample():
    p = _problem(K=3)
    rng = np.random.default_rng(2)
    nodes = np.repeat(p.initial_state()[None], 3, axis=0)
    nodes[:, :, :3] += rng.normal(0, 1.0, (3, 3, 3))
    alpha = np.tile(START.alpha, (3, 1)) * (1 + 0.3 * rng.random((3, 2)))
    thrust = rng.normal(0, 1e-5, (3, 3, 3))
    ends, pts, acc = evidence.integrate_batch(p, nodes, p.dt, alpha, thrust, 3)
    assert ends.shape == (3, 3, 6) and pts.shape == (3, 4, 3, 6) and acc.shape == (3, 4, 3, 3)
    g = rhs_numpy(p)
    for k in range(3):
        np.testing.assert_array_equal(pts[k, 0], nodes[k])
        for s in range(4):
            want = g(0.0, pts[k, s].ravel(), alpha[k], thrust[k]).reshape(3, 6)[:, 3:]
            np.testing.assert_allclose(acc[k, s], want, rtol=1e-10, atol=1e-20)


# ------------------------------------------------------------------- evaluate
@pytest.mark.parametrize("which", ["hill", "alpha", "thrust"])
def test_a_nonfinite_input_makes_every_check_infinite(which):
    p = _problem(K=4)
    hill, alpha = _held(p, [START] * 5)
    args = {"hill": hill, "alpha": alpha, "thrust": np.zeros((4, 3, 3))}
    args[which] = args[which].copy()
    args[which].flat[3] = np.nan
    ev = evidence.evaluate(p, args["hill"], args["alpha"], args["thrust"])
    assert ev["violations"] == {k: float("inf") for k in KEYS}
    assert ev["nonfinite"] == which
    assert ev["delta_v"].shape == (3,) and np.all(np.isnan(ev["delta_v"]))
    assert np.isnan(ev["propellant"]) and np.isnan(ev["objective"])
    assert ev["min_pair_distance_m"] is None and ev["min_beam_distance_m"] is None
    assert ev["open_loop_terminal_position_m"] == np.inf
    assert evidence.within(p, ev["violations"]) == KEYS


def _gaps(pos):
    i, j = np.triu_indices(pos.shape[0], 1)
    return np.linalg.norm(pos[i] - pos[j], axis=1)


def test_a_plan_of_held_equilibria_reports_their_own_differences():
    # start, CLOSE (half the gaps), CLOSE, TARGET, TARGET: intervals 0..3 each held;
    # interval 0 ends at START (node 1 is CLOSE), interval 2 at CLOSE (node 3 is TARGET)
    dmin, clear = 20.0, 18.0
    p = _problem(K=4, min_distance=dmin, beam_clearance=clear)
    hill, alpha = _held(p, [START, CLOSE, CLOSE, TARGET, TARGET])
    ev = evidence.evaluate(p, hill, alpha, np.zeros((4, 3, 3)))
    v = ev["violations"]
    jump = max(_max_abs(START.positions, CLOSE.positions),
               _max_abs(CLOSE.positions, TARGET.positions))
    assert v["dynamics_position_m"] == pytest.approx(jump, rel=1e-9)
    assert v["dynamics_velocity_m_s"] < 1e-12
    for k in ("initial_position_m", "initial_velocity_m_s", "terminal_position_m",
              "terminal_velocity_m_s", "alpha_negative_N", "alpha_final_N",
              "link_length_m", "alpha_max_N", "alpha_rate_N_s", "thrust_max_m_s2"):
        assert v[k] == 0.0, k
    close = _gaps(CLOSE.positions).min()                       # 12 m: the nearest pair
    assert close < dmin < _gaps(START.positions).min()
    assert ev["min_pair_distance_m"] == pytest.approx(close, rel=1e-9)
    assert v["min_distance_m"] == pytest.approx(dmin - close, rel=1e-9)
    # satellite 0 above the beam 1-2 of CLOSE, 12 m; satellite 2 below 0-1, 15 m
    zc = CLOSE.positions[:, 2]
    beam = min(zc[0] - zc[1], zc[1] - zc[2])
    assert ev["min_beam_distance_m"] == pytest.approx(beam, rel=1e-9)
    assert v["beam_clearance_m"] == pytest.approx(clear - beam, rel=1e-9)
    assert sorted(evidence.within(p, v)) == sorted(["dynamics_position_m", "min_distance_m",
                                                    "beam_clearance_m"])
    # a clearance and a distance below the nearest ones: no violation
    q = _problem(K=4, min_distance=0.5 * close, beam_clearance=0.5 * beam)
    v = evidence.evaluate(q, hill, alpha, np.zeros((4, 3, 3)))["violations"]
    assert v["min_distance_m"] == 0.0 and v["beam_clearance_m"] == 0.0
    # without the bounds the distances are not measured
    ev = evidence.evaluate(_problem(K=4), hill, alpha, np.zeros((4, 3, 3)))
    assert ev["min_pair_distance_m"] is None and ev["min_beam_distance_m"] is None
    assert ev["violations"]["min_distance_m"] == 0.0
    assert ev["violations"]["beam_clearance_m"] == 0.0


def test_terminal_initial_and_open_loop_errors_of_a_plan_held_at_the_start():
    dev = np.zeros((3, 6))
    dev[1] = [0.0, 0.0, 0.0, 0.0, 2e-4, 0.0]                 # a velocity kick
    dev[2, 0] = 0.3
    p = _problem(K=3, initial_deviation=dev)
    hill, alpha = _held(p, [START] * 4)
    ev = evidence.evaluate(p, hill, alpha, np.zeros((3, 3, 3)))
    v = ev["violations"]
    gap = _max_abs(START.positions, TARGET.positions)          # 30 m (satellite 2)
    assert v["terminal_position_m"] == pytest.approx(gap, rel=1e-12)
    assert v["terminal_velocity_m_s"] == 0.0
    assert v["initial_position_m"] == pytest.approx(0.3, rel=1e-12)
    assert v["initial_velocity_m_s"] == pytest.approx(2e-4, rel=1e-12)
    assert v["dynamics_position_m"] < 1e-9 and v["dynamics_velocity_m_s"] < 1e-12
    assert v["alpha_final_N"] == pytest.approx(
        _max_abs(START.alpha, TARGET.alpha), rel=1e-12)
    # the open-loop flight starts at the deviated state: own scipy integration
    from scipy.integrate import solve_ivp
    g = rhs_numpy(p)
    y = p.initial_state().ravel()
    for k in range(3):
        y = solve_ivp(g, (0.0, p.dt), y, method="DOP853", rtol=1e-12, atol=1e-12,
                      args=(alpha[k], np.zeros((3, 3)))).y[:, -1]
    drift = np.abs(y.reshape(3, 6)[:, :3] - p.final_state()[:, :3]).max()
    assert ev["open_loop_terminal_position_m"] == pytest.approx(drift, rel=1e-8)
    assert abs(drift - gap) > 1e-3                             # the deviation shows


def test_alpha_checks_against_hand_made_forces():
    amax = 3.0 * float(np.max(TARGET.alpha))
    rmax = 1e-5                      # N/s (START -> TARGET in one interval needs 5.5e-6)
    p = _problem(K=3, alpha_max=amax, alpha_rate_max=rmax)
    s0 = np.asarray(START.alpha, float)                       # held before t = 0
    hill, _ = _held(p, [START] * 4)
    a = np.asarray(TARGET.alpha, float)
    alpha = np.array([[-2e-4, a[1]], [amax + 7e-4, a[1] + 0.5 * p.dt * rmax],
                      [a[0] + 3e-5, a[1]]])
    ev = evidence.evaluate(p, hill, alpha, np.zeros((3, 3, 3)))
    v = ev["violations"]
    assert v["alpha_negative_N"] == pytest.approx(2e-4, rel=1e-12)
    assert v["alpha_max_N"] == pytest.approx(7e-4, rel=1e-9)
    assert v["alpha_final_N"] == pytest.approx(3e-5, rel=1e-9)
    # rates: link 0 falls from start.alpha by s0 + 2e-4, jumps by amax + 9e-4, then
    # falls by amax + 7e-4 - a0 - 3e-5; link 1 moves from start.alpha to the target's,
    # then by half the bound
    jumps = [s0[0] + 2e-4, amax + 7e-4 + 2e-4, amax + 7e-4 - a[0] - 3e-5,
             abs(a[1] - s0[1]), 0.5 * p.dt * rmax]
    assert v["alpha_rate_N_s"] == pytest.approx(max(jumps) / p.dt - rmax, rel=1e-9)
    # one interval: the step from start.alpha is the one to check; the bounds too
    p1 = _problem(K=1, alpha_max=amax, alpha_rate_max=rmax)
    h1, _ = _held(p1, [START] * 2)
    v = evidence.evaluate(p1, h1, np.array([[amax + 5e-3, -5e-4]]),
                          np.zeros((1, 3, 3)))["violations"]
    first = max(amax + 5e-3 - s0[0], s0[1] + 5e-4)
    assert first / p1.dt > 1.1 * rmax
    assert v["alpha_rate_N_s"] == pytest.approx(first / p1.dt - rmax, rel=1e-9)
    assert v["alpha_max_N"] == pytest.approx(5e-3, rel=1e-9)
    assert v["alpha_negative_N"] == pytest.approx(5e-4, rel=1e-9)
    v = evidence.evaluate(p1, h1, a[None, :], np.zeros((1, 3, 3)))["violations"]
    assert v["alpha_rate_N_s"] == 0.0          # (a - s0) / dt = 1.8e-6 N/s, inside
    # two intervals, a rate just inside and one just outside
    p2 = _problem(K=2, alpha_rate_max=rmax)
    h2, _ = _held(p2, [START] * 3)
    for step, want in ((0.5 * rmax * p2.dt, 0.0), (2.0 * rmax * p2.dt, rmax)):
        al = np.array([[a[0], a[1]], [a[0], a[1] + step]])
        v = evidence.evaluate(p2, h2, al, np.zeros((2, 3, 3)))["violations"]
        assert v["alpha_rate_N_s"] == pytest.approx(want, rel=1e-9, abs=1e-300)
    # the first step alone outside, by a quarter of the bound (the second, down to the
    # target's, inside)
    al = np.array([[s0[0] + 1.25 * rmax * p2.dt, a[1]], [a[0], a[1]]])
    assert abs(al[1, 0] - al[0, 0]) < rmax * p2.dt and abs(a[1] - s0[1]) < rmax * p2.dt
    v = evidence.evaluate(p2, h2, al, np.zeros((2, 3, 3)))["violations"]
    assert v["alpha_rate_N_s"] == pytest.approx(0.25 * rmax, rel=1e-9)
    # no bounds: nothing measured against them
    v = evidence.evaluate(_problem(K=3), hill, alpha, np.zeros((3, 3, 3)))["violations"]
    assert v["alpha_max_N"] == 0.0 and v["alpha_rate_N_s"] == 0.0


@pytest.mark.parametrize("norm", ["axis", "l2"])
def test_thrust_bound_delta_v_propellant_and_objective(norm):
    K = 2
    thrust = np.zeros((K, 3, 3))
    thrust[0, 0] = [3e-6, -4e-6, 0.0]
    thrust[1, 2] = [0.0, 1e-6, 0.0]
    thrust[1, 1] = [-2e-6, 0.0, 2e-6]
    each = {"axis": [7e-6, 1e-6, 4e-6], "l2": [5e-6, 1e-6, np.sqrt(8) * 1e-6]}[norm]
    tmax = 3.5e-6
    over = {"axis": 4e-6 - tmax, "l2": 5e-6 - tmax}[norm]
    m = np.array(M3)
    for kw, weights in (({}, m), ({"isp": 220.0}, m / (9.80665 * 220.0)),
                        ({"objective": "delta_v"}, np.ones(3))):
        p = _problem(K=K, thrust_norm=norm, thrust_max=tmax, **kw)
        hill, alpha = _held(p, [START] * (K + 1))
        ev = evidence.evaluate(p, hill, alpha, thrust)
        dv = np.array([each[0], each[2], each[1]]) * p.dt
        np.testing.assert_allclose(ev["delta_v"], dv, rtol=1e-12)
        prop = float(np.dot(m, dv)) / (9.80665 * kw["isp"] if "isp" in kw else 1.0)
        assert ev["propellant"] == pytest.approx(prop, rel=1e-12)
        assert ev["objective"] == pytest.approx(float(np.dot(weights, dv)), rel=1e-12)
        assert ev["violations"]["thrust_max_m_s2"] == pytest.approx(over, rel=1e-9)
    # a bound above every thrust: no violation; no bound: not measured
    v = evidence.evaluate(_problem(K=K, thrust_norm=norm, thrust_max=1e-5), hill, alpha,
                          thrust)["violations"]
    assert v["thrust_max_m_s2"] == 0.0
    v = evidence.evaluate(_problem(K=K, thrust_norm=norm), hill, alpha, thrust)["violations"]
    assert v["thrust_max_m_s2"] == 0.0


def test_a_collapsed_link_reports_the_whole_minimum_link_length():
    p = _problem(K=3)
    hill, alpha = _held(p, [START] * 4)
    hill[1, 1, :3] = hill[1, 0, :3]                       # node 1: beam 0-1 of zero length
    ev = evidence.evaluate(p, hill, alpha, np.zeros((3, 3, 3)))
    v = ev["violations"]
    # the interval cannot be integrated: every link counts as collapsed, and the
    # violation is the largest floor (30 mm, of the 30 m link)
    assert v["link_length_m"] == pytest.approx(FLOORS.max(), rel=1e-12)
    assert FLOORS.max() == pytest.approx(0.030, rel=1e-12)
    assert v["dynamics_position_m"] == np.inf and v["dynamics_velocity_m_s"] == np.inf
    assert np.isfinite(ev["open_loop_terminal_position_m"])   # flown from the start
    # held equilibria whose links are 12 and 15 mm (below their floors, 24 and 30 mm)
    # and 120 and 150 mm (above): at rest, so the sampled length is the link's own;
    # the worst link's shortfall is reported
    short = mx.chain_equilibrium_from_positions(M3, [0.012, 0.0, -0.015], ORB)
    hill, alpha = _held(p, [short] * 4)
    ev = evidence.evaluate(p, hill, alpha, np.zeros((3, 3, 3)))
    assert ev["violations"]["link_length_m"] == pytest.approx(
        max(FLOORS[0] - 0.012, FLOORS[1] - 0.015), rel=1e-9)
    # one link short: its own shortfall (the other link is long)
    z1 = -(100.0 * 24.0 - 80.0 * 0.015) / 230.0     # links 24 m and 15 mm, sum m z = 0
    one = mx.chain_equilibrium_from_positions(M3, [z1 + 24.0, z1, z1 - 0.015], ORB)
    np.testing.assert_allclose(_lengths(one), [24.0, 0.015], rtol=1e-9)
    hill, alpha = _held(p, [one] * 4)
    ev = evidence.evaluate(p, hill, alpha, np.zeros((3, 3, 3)))
    assert ev["violations"]["link_length_m"] == pytest.approx(FLOORS[1] - 0.015, rel=1e-9)
    longer = mx.chain_equilibrium_from_positions(M3, [0.12, 0.0, -0.15], ORB)
    hill, alpha = _held(p, [longer] * 4)
    ev = evidence.evaluate(p, hill, alpha, np.zeros((3, 3, 3)))
    assert ev["violations"]["link_length_m"] == 0.0
    # "frozen" has fixed directions: no link length check
    f = _problem(K=3, dynamics="frozen")
    hill, alpha = _held(f, [short] * 4)
    assert evidence.evaluate(f, hill, alpha, np.zeros((3, 3, 3)))["violations"][
        "link_length_m"] == 0.0


def test_one_interval_that_cannot_be_integrated_leaves_the_others_measured():
    # node 2 collapses beam 0-1: interval 2 is not integrable; intervals 0, 1 and 3 are
    # held at CLOSE, whose gaps (12 m, 15 m) are measured
    p = _problem(K=4, min_distance=5.0, beam_clearance=5.0)
    hill, alpha = _held(p, [CLOSE] * 5)
    hill[2, 1, :3] = hill[2, 0, :3]
    ev = evidence.evaluate(p, hill, alpha, np.zeros((4, 3, 3)))
    close = _gaps(CLOSE.positions).min()
    # interval 1 ends at CLOSE but node 2 moved satellite 1 by 12 m; interval 3 clean
    assert ev["min_pair_distance_m"] == pytest.approx(close, rel=1e-9)
    assert ev["min_beam_distance_m"] == pytest.approx(12.0, rel=1e-9)
    assert ev["violations"]["min_distance_m"] == 0.0
    assert ev["violations"]["link_length_m"] == pytest.approx(FLOORS.max(), rel=1e-12)
    assert ev["violations"]["dynamics_position_m"] == np.inf
    # a plan that moves (satellite 1 pushed 0.5 m up at node 2): a curvature from real
    # accelerations. The same plan with interval 0 collapsed is measured one interval
    # at a time (the fallback) and must give the batch's distances for the others
    hill, alpha = _held(p, [CLOSE] * 5)
    hill[2, 1, :3] += [0.0, 0.0, 0.5]
    hill[2, 1, 4] = 1e-3
    ev_b = evidence.evaluate(p, hill, alpha, np.zeros((4, 3, 3)))
    assert ev_b["min_pair_distance_m"] < close - 0.4       # from interval 2
    assert ev_b["min_beam_distance_m"] < 12.0 - 0.4
    bad = hill.copy()
    bad[0, 1, :3] = bad[0, 0, :3]                          # interval 0 collapsed: fallback
    ev_f = evidence.evaluate(p, bad, alpha, np.zeros((4, 3, 3)))
    for key in ("min_pair_distance_m", "min_beam_distance_m"):
        assert ev_f[key] == pytest.approx(ev_b[key], rel=1e-10), key
    # and both are below the pass measured on 4000 points of an own integration
    from scipy.integrate import solve_ivp
    r = solve_ivp(rhs_numpy(p), (0.0, p.dt), hill[2].ravel(), method="DOP853", rtol=1e-12,
                  atol=1e-12, dense_output=True, args=(alpha[2], np.zeros((3, 3))))
    Y = r.sol(np.linspace(0.0, p.dt, 4000)).T.reshape(-1, 3, 6)
    true = np.linalg.norm(Y[:, 0, :3] - Y[:, 1, :3], axis=1).min()
    assert true - 1e-3 < ev_b["min_pair_distance_m"] <= true
