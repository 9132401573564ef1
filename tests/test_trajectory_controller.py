"""TrajectoryController: zero-order-hold feedforward, Hermite reference, PD tracking.

References are independent of the code under test: a known cubic trajectory in time
(which cubic Hermite interpolation must reproduce exactly), the PD law written out by
hand, and an equilibrium that the nonlinear simulator must hold when the plan is that
equilibrium at rest.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt import DimensionError, InputError
from momex_opt.sim import Command, SimContext, TrajectoryController, simulate

ORBIT = mx.Orbit(6800e3)
N_ = ORBIT.n
EQ = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORBIT)
K = 12


def context(eq=EQ, t0=0.0, period=None):
    return SimContext(equilibrium=eq, n=eq.n, t0=t0, control_period=period)


def held_plan(eq=EQ, K=K, T=ORBIT.period):
    """The equilibrium at rest at every node, its forces, no thrust."""
    t = np.linspace(0.0, T, K + 1)
    hill = np.zeros((K + 1, eq.nsats, 6))
    hill[:, :, :3] = eq.positions
    return t, hill, np.tile(eq.alpha, (K, 1)), np.zeros((K, eq.nsats, 3))


# A known cubic p(t) = c0 + c1 t + c2 t^2 + c3 t^3 per satellite and axis, on uneven
# node times; its derivative written out by hand.
RNG = np.random.default_rng(9)
C = RNG.normal(size=(4, 2, 3)) * np.array([100.0, 0.1, 1e-4, 1e-7])[:, None, None]
T_NODES = np.array([0.0, 90.0, 250.0, 300.0, 555.0, 800.0, 1000.0])


def cubic(t):
    return C[0] + C[1] * t + C[2] * t**2 + C[3] * t**3


def cubic_rate(t):
    return C[1] + 2 * C[2] * t + 3 * C[3] * t**2


def cubic_plan():
    hill = np.array([np.concatenate([cubic(t), cubic_rate(t)], axis=1) for t in T_NODES])
    k = T_NODES.size - 1
    alpha = RNG.uniform(0.0, 1e-3, size=(k, 1))
    thrust = RNG.normal(size=(k, 2, 3)) * 1e-5
    return T_NODES, hill, alpha, thrust


def cubic_controller(**kw):
    return TrajectoryController(*cubic_plan(), **kw).setup(context())


# ------------------------------------------------------------ (a) feedforward
def test_zero_gains_command_is_feedforward_exactly():
    t, hill, alpha, thrust = cubic_plan()
    ctrl = TrajectoryController(t, hill, alpha, thrust, kp=0.0, kd=0.0).setup(context())
    for tau in (0.0, 45.0, 90.0, 299.9, 300.0, 999.0):
        k = int(np.searchsorted(t, tau, side="right")) - 1   # [t_k, t_k+1)
        state = RNG.normal(size=(2, 6)) * 50.0
        cmd = ctrl.command(tau, state)
        np.testing.assert_array_equal(cmd.thrust, thrust[k])
        np.testing.assert_array_equal(cmd.alpha, alpha[k])


def test_zero_order_hold_picks_node_under_rounding():
    # sample-and-hold at k * dt lands on node k although k*dt and linspace may differ
    # by an ulp; just before a node (1 ms) is still the previous interval
    t, hill, alpha, thrust = held_plan(K=7, T=5000.0 / 3.0)
    thrust = np.arange(7 * 2 * 3, dtype=float).reshape(7, 2, 3) * 1e-6
    ctrl = TrajectoryController(t, hill, alpha, thrust).setup(context())
    dt = t[-1] / 7
    for k in range(7):
        assert ctrl.interval(np.arange(7)[k] * dt) == k
        np.testing.assert_array_equal(ctrl.feedforward(k * dt)[0], thrust[k])
        if k:
            assert ctrl.interval(t[k] - 1e-3) == k - 1


def test_after_last_node_holds_target_or_releases():
    t, hill, alpha, thrust = cubic_plan()
    ctrl = TrajectoryController(t, hill, alpha, thrust, kp=0.0, kd=0.0).setup(context())
    state = np.concatenate([hill[-1, :, :3], np.zeros((2, 3))], axis=1)
    for tau in (t[-1], t[-1] + 5000.0):
        cmd = ctrl.command(tau, state)
        np.testing.assert_array_equal(cmd.alpha, alpha[-1])
        np.testing.assert_array_equal(cmd.thrust, np.zeros((2, 3)))
    kp, kd = 2e-6, 3e-3
    ctrl = TrajectoryController(t, hill, alpha, thrust, kp=kp, kd=kd).setup(context())
    moved = state + 1.0
    np.testing.assert_allclose(ctrl.command(t[-1] + 10.0, moved).thrust,
                               -kp * 1.0 - kd * 1.0, rtol=1e-12)   # hold at rest
    free = TrajectoryController(t, hill, alpha, thrust, hold_after=False).setup(context())
    assert free.command(t[-1] + 1.0, state) == Command()


def test_held_equilibrium_flies_as_the_nominal_forces():
    # plan = the equilibrium at rest with its forces, no J2, circular reference. The
    # independent reference is the simulator's own nominal run (no controller: the
    # equilibrium's forces, no thrust). Both drift from the Hill equilibrium, by
    # 0.81 m in one orbit for this 100 m pair: the quadratic terms of two-body gravity
    # that Eq. (1) drops (the drift scales as the size squared: 8.1 mm at 10 m), so
    # "stays at the equilibrium to 1e-6 m" does not hold in the nonlinear model; the
    # controller must add nothing to the nominal run, continuous or held.
    kw = dict(orbits=1, j2=False, reference_start="circular", samples_per_orbit=50)
    nominal = simulate(EQ, **kw)
    for period in (None, ORBIT.period / K):
        ctrl = TrajectoryController(*held_plan(), kp=0.0, kd=0.0)
        r = simulate(EQ, controller=ctrl, control_period=period, **kw)
        assert r.success
        np.testing.assert_array_equal(r.thrust, 0.0)
        np.testing.assert_array_equal(r.alpha, np.tile(EQ.alpha, (r.t.size, 1)))
        # same right-hand side; the held run restarts the integrator at each sample
        assert np.abs(r.hill - nominal.hill).max() < (1e-12 if period is None else 1e-6)
    assert 0.5 < np.abs(nominal.deviation).max() < 1.0


# ------------------------------------------------------------ (b) Hermite reference
def test_reference_at_nodes_is_the_nodes_exactly():
    ctrl = cubic_controller()
    _, hill, _, _ = cubic_plan()
    for k, tk in enumerate(T_NODES[:-1]):
        pos, vel = ctrl.reference(tk)
        np.testing.assert_array_equal(pos, hill[k, :, :3])
        np.testing.assert_array_equal(vel, hill[k, :, 3:])
    pos, vel = ctrl.reference(T_NODES[-1])          # from t[-1] on: hold at rest
    np.testing.assert_array_equal(pos, hill[-1, :, :3])
    np.testing.assert_array_equal(vel, 0.0)


def test_reference_between_nodes_reproduces_a_cubic():
    ctrl = cubic_controller()
    mids = 0.5 * (T_NODES[1:] + T_NODES[:-1])
    others = T_NODES[:-1] + 0.13 * np.diff(T_NODES)
    for tau in np.concatenate([mids, others]):
        pos, vel = ctrl.reference(tau)
        # cubic Hermite is exact for cubics: only rounding (positions ~100 m)
        np.testing.assert_allclose(pos, cubic(tau), rtol=0, atol=1e-10)
        np.testing.assert_allclose(vel, cubic_rate(tau), rtol=0, atol=1e-13)


# ------------------------------------------------------------ (c) PD part
def test_pd_part_equals_hand_law_all_axes():
    kp = np.array([3e-6, 5e-6])
    kd = np.array([2e-3, 4e-3])
    t, hill, alpha, thrust = cubic_plan()
    ctrl = TrajectoryController(t, hill, alpha, thrust, kp=kp, kd=kd).setup(context())
    for tau in (10.0, 275.0, 640.0):
        state = np.concatenate([cubic(tau), cubic_rate(tau)], axis=1)
        state += RNG.normal(size=(2, 6)) * [1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3]
        k = int(np.searchsorted(t, tau, side="right")) - 1
        hand = (thrust[k] - kp[:, None] * (state[:, :3] - cubic(tau))
                - kd[:, None] * (state[:, 3:] - cubic_rate(tau)))
        cmd = ctrl.command(tau, state)
        np.testing.assert_allclose(cmd.thrust, hand, rtol=1e-9, atol=1e-15)
        np.testing.assert_array_equal(cmd.alpha, alpha[k])


def test_pd_relative_along_track_uses_chain_mean():
    kp, kd = 4e-6, 3e-3
    t, hill, alpha, thrust = cubic_plan()
    ctrl = TrajectoryController(t, hill, alpha, thrust, kp=kp, kd=kd,
                                along_track="relative").setup(context())
    tau = 400.0
    e = RNG.normal(size=(2, 6)) * [1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3]
    state = np.concatenate([cubic(tau), cubic_rate(tau)], axis=1) + e
    m = EQ.masses
    ey = e[:, 1] - np.dot(m, e[:, 1]) / m.sum()     # one chain: mass-weighted mean
    ev = e[:, 4] - np.dot(m, e[:, 4]) / m.sum()
    k = int(np.searchsorted(t, tau, side="right")) - 1
    u = ctrl.command(tau, state).thrust - thrust[k]
    np.testing.assert_allclose(u[:, 1], -kp * ey - kd * ev, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(u[:, 0], -kp * e[:, 0] - kd * e[:, 3], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(np.dot(m, u[:, 1]), 0.0, atol=1e-15)


def test_default_gains_are_8n2_and_damping_07():
    ctrl = cubic_controller()
    np.testing.assert_allclose(ctrl.kp, 8.0 * N_**2, rtol=1e-14)
    np.testing.assert_allclose(ctrl.kd, 2 * 0.7 * np.sqrt(8.0) * N_, rtol=1e-14)
    ctrl = cubic_controller(kp=[1e-6, 4e-6])
    np.testing.assert_allclose(ctrl.kd, 1.4 * np.sqrt([1e-6, 4e-6]), rtol=1e-14)


# ------------------------------------------------------------ (e) refusals
def _plan_with(**change):
    plan = dict(zip(("t", "hill", "alpha", "thrust"), cubic_plan()))
    plan.update(change)
    return plan


@pytest.mark.parametrize("change, field, match", [
    (dict(t=T_NODES[[0, 2, 1, 3, 4, 5, 6]]), "t", "strictly increasing"),
    (dict(t=np.array([0.0])), "t", r"K >= 1"),
    (dict(t=np.zeros((7, 1))), "t", "dimension"),
    (dict(hill=np.zeros((6, 2, 6))), "hill", r"expected \(7, N, 6\)"),
    (dict(hill=np.full((7, 2, 6), np.nan)), "hill", "finite"),
    (dict(alpha=-np.ones((6, 1))), "alpha", ">= 0"),
    (dict(alpha=np.ones((5, 1))), "alpha", "one row per interval"),
    (dict(alpha=np.ones(6)), "alpha", "dimension"),
    (dict(thrust=np.zeros((6, 3, 3))), "thrust", r"expected \(6, 2, 3\)"),
    (dict(thrust=np.full((6, 2, 3), np.inf)), "thrust", "finite"),
    (dict(kp=-1e-6), "kp", ">= 0"),
    (dict(kd=[1e-3, -1e-3]), "kd", ">= 0"),
    (dict(along_track="sideways"), "along_track", "must be one of"),
    (dict(hold_after="yes"), "hold_after", "True or False"),
])
def test_bad_input_refused_in_init(change, field, match):
    with pytest.raises(InputError, match=match) as info:
        TrajectoryController(**_plan_with(**change))
    assert info.value.field == field


def test_setup_refuses_other_formation_or_late_plan():
    three = mx.chain_equilibrium_from_positions([100.0, 100.0, 100.0], [10.0, 0.0, -10.0],
                                                ORBIT)
    with pytest.raises(DimensionError, match="3 satellites") as info:
        TrajectoryController(*cubic_plan()).setup(context(three))
    assert info.value.field == "hill"
    t, hill, alpha, thrust = cubic_plan()
    with pytest.raises(DimensionError, match="1 link") as info:
        TrajectoryController(t, hill, np.zeros((6, 2)), thrust).setup(context())
    assert info.value.field == "alpha"
    with pytest.raises(InputError, match="after the start of the run") as info:
        TrajectoryController(t + 10.0, hill, alpha, thrust).setup(context())
    assert info.value.field == "t"
    with pytest.raises(DimensionError, match="one per satellite") as info:
        TrajectoryController(t, hill, alpha, thrust, kp=[1e-6] * 3).setup(context())
    assert info.value.field == "kp"
