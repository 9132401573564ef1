"""Continuous control too stiff for an explicit integrator is refused before the run.

A step of an explicit method cannot exceed about pi / |lambda| for the fastest mode
(two steps per period of an oscillation; DOP853's real-axis stability limit is ~3.3),
so a run of T seconds needs at least T |lambda| / pi steps; the integrator takes ~25x
more at the default tolerances (~17 ms of wall time per unit of that bound). Above
MAX_STIFF_STEPS = 1e5, about half an hour, the run is refused (red team 2026-12-17:
kp = 1e12 1/s^2 over 0.01 orbit ran past 25 s; measured here, kp = 1e6 over the same
56 s took 138 s, 2.6 million evaluations)."""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.sim import PDController
from momex_opt.sim.controllers import CombinedController, ConstantAlpha
from momex_opt.sim.simulate import MAX_STIFF_STEPS

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)


def _rate(kp, kd):
    """|lambda| of s^2 + kd s + kp, in closed form, independently of the package."""
    roots = np.roots([1.0, kd, kp])
    return float(np.abs(roots).max())


@pytest.mark.parametrize("kp, kd, field", [(1e12, 0.0, "kp"), (0.0, 1e19, "kd"),
                                           (1e8, 1e2, "kp"), (1e2, 1e7, "kd"),
                                           (1e4, math.sqrt(4.5e4), "kd"),    # just overdamped
                                           (1e4, math.sqrt(3.5e4), "kp"),    # just under
                                           (1e2, 20.0, "kd"),       # critical: kd^2 = 4 kp
                                           (1e2, 20.01, "kd"),      # kd^2 - 4 kp = 0.4
                                           (0.01, 0.5, "kd")])      # overdamped, kd < 1
def test_fastest_rate_is_the_largest_root(kp, kd, field):
    # the stiffest satellite first or last: the largest over the satellites
    for gains in (([kp, 0.5 * kp], [kd, 0.5 * kd]), ([0.5 * kp, kp], [0.5 * kd, kd])):
        c = PDController(*gains).setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
        rate, name = c.fastest_rate()
        assert rate == pytest.approx(_rate(kp, kd), rel=1e-6) and name == field


def test_a_combination_without_rates_has_none():
    c = CombinedController([ConstantAlpha(PAIR.alpha)])
    c.setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert c.fastest_rate() is None
    assert ConstantAlpha(PAIR.alpha).fastest_rate() is None


@pytest.fixture
def small_budget(monkeypatch):
    """MAX_STIFF_STEPS = 10, so that a run the rule failed to refuse is short (1 s at a rate of
    ~32 1/s), not days long."""
    import importlib
    sim_module = importlib.import_module("momex_opt.sim.simulate")
    monkeypatch.setattr(sim_module, "MAX_STIFF_STEPS", 10)
    return 10


@pytest.mark.parametrize("factor, refused", [(1.01, True), (0.99, False)])
def test_the_budget_on_both_sides(small_budget, factor, refused):
    rate = factor * math.pi * small_budget / 1.0          # T = 1 s
    for kp, kd, field in ((rate**2, 0.0, "kp"), (0.0, rate, "kd")):
        run = lambda: mx.simulate(PAIR, t_span=1.0, controller=PDController(kp, kd))
        if refused:
            with pytest.raises(mx.InputError) as e:
                run()
            assert e.value.field == field
            assert str(e.value).startswith(
                f"{field}: continuous control this stiff (fastest closed-loop rate "
                f"{rate:.3g} 1/s) needs at least {rate / math.pi:.3g} steps of an explicit "
                f"integrator over the 1 s run, more than MAX_STIFF_STEPS = 10 (~17 ms of wall "
                f"time each); ")
        else:
            assert run().status.name == "COMPLETED"


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # scipy's BDF Jacobian
@pytest.mark.parametrize("method, checked", [("RK23", True), ("RK45", True),
                                             ("DOP853", True), ("Radau", False),
                                             ("BDF", False), ("LSODA", False)])
def test_only_explicit_methods_and_continuous_control_are_checked(small_budget, method,
                                                                    checked):
    kp = (1.5 * math.pi * small_budget) ** 2
    kd = 1.4 * math.sqrt(kp)                   # oscillatory: the rate is sqrt(kp)
    run = lambda **kw: mx.simulate(PAIR, t_span=1.0, controller=PDController(kp, kd),
                                   method=method, **kw)
    if checked:
        with pytest.raises(mx.InputError, match="continuous control this stiff"):
            run()
    else:
        assert run().status.name == "COMPLETED"
    # sampled: never checked for stiffness (held commands are not in the right-hand
    # side); 0.02 s keeps the held law stable (kd T = 1.3 <= 2, kp T = 44 <= 2 kd = 132)
    assert run(control_period=0.02).status.name == "COMPLETED"
    # held for 0.5 s the same law diverges (kd T = 33 > 2): the held rule refuses it
    with pytest.raises(mx.InputError, match="the sampled PD law diverges"):
        run(control_period=0.5)


def test_a_run_beyond_max_steps_is_refused_naming_the_gain():
    T = 0.01 * ORBIT.period
    kp = (math.pi * MAX_STIFF_STEPS / T * 1.01) ** 2          # 1 % past the budget
    with pytest.raises(mx.InputError) as e:
        mx.simulate(PAIR, orbits=0.01, controller=PDController(kp))
    assert e.value.field == "kp"
    steps = T * math.sqrt(kp) / math.pi
    assert str(e.value) == (f"kp: continuous control this stiff (fastest closed-loop rate "
                            f"{math.sqrt(kp):.3g} 1/s) needs at least {steps:.3g} steps of an "
                            f"explicit integrator over the {T:.6g} s run, more than "
                            f"MAX_STIFF_STEPS = 100000 (~17 ms of wall time each); lower the "
                            f"gains or sample the law (control_period)")
    with pytest.raises(mx.InputError) as e:                 # through a combination too
        mx.simulate(PAIR, orbits=0.01, controller=CombinedController(
            [ConstantAlpha(PAIR.alpha), PDController(0.0, 1e19)]))
    assert e.value.field == "kd"


def test_the_same_gain_is_flown_sampled_or_within_the_budget():
    T = 0.01 * ORBIT.period
    kp = (math.pi * MAX_STIFF_STEPS / T * 1.01) ** 2
    # held commands are not in the right-hand side: no stiffness; but the undamped loop
    # held for 1 s at this gain diverges (it left the Hill limits), which the held rule
    # refuses before the run (check_held_pd)
    with pytest.raises(mx.InputError, match="the sampled PD law diverges") as e:
        mx.simulate(PAIR, orbits=0.01, controller=PDController(kp), control_period=1.0)
    assert e.value.field == "kp"
    # the paper's gain is nowhere near the budget
    r = mx.simulate(PAIR, orbits=1, controller=PDController(4.01 * PAIR.n**2))
    assert r.status.name == "COMPLETED"
    # 1 % inside the budget the rule does not fire (its threshold is the step count)
    c = PDController((math.pi * MAX_STIFF_STEPS / T * 0.99) ** 2).setup(
        mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert T * c.fastest_rate()[0] / math.pi < MAX_STIFF_STEPS     # just inside: accepted


def test_exactly_max_steps_is_accepted(small_budget):
    # the rule is "more than MAX_STIFF_STEPS": kd = 10 pi over 1 s is exactly 10 steps
    kd = 10 * math.pi
    c = PDController(0.0, kd).setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert 1.0 * c.fastest_rate()[0] / math.pi == 10.0
    assert mx.simulate(PAIR, t_span=1.0, controller=PDController(0.0, kd)).status.name == \
        "COMPLETED"


def test_zero_gains_have_rate_zero_without_warnings():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = PDController([0.0, 1e-6], [0.0, 0.0]).setup(
            mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
        assert c.fastest_rate() == (pytest.approx(1e-3, rel=1e-12), "kp")
        c = PDController(0.0, 0.0).setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
        assert c.fastest_rate()[0] == 0.0


def test_overflowing_state_feedback_is_infinitely_fast_without_warnings():
    import warnings
    from momex_opt.sim.controllers import StateFeedbackController
    N = PAIR.nsats
    K = np.full((2 * N, 4 * N), 1e308)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sf = StateFeedbackController(K).setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
        assert sf.fastest_rate() == (math.inf, "K")


def test_overflowing_gains_are_refused_not_waved_through():
    # kd^2 and 4 kp overflow to inf (inf - inf = NaN): the rate is computed without them
    c = PDController(1e308, 1e200).setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    rate, name = c.fastest_rate()
    assert rate == pytest.approx(1e200, rel=1e-12) and name == "kd"
    c = PDController(1e308, 0.0).setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert c.fastest_rate() == (pytest.approx(1e154, rel=1e-12), "kp")
    with pytest.raises(mx.InputError) as e:
        mx.simulate(PAIR, t_span=1.0, controller=PDController(1e308, 1e200))
    assert e.value.field == "kd"


def test_other_continuous_laws_report_their_rates(small_budget):
    from momex_opt.linear import inplane_matrices
    from momex_opt.sim.controllers import (ReconfigurationController,
                                           StateFeedbackController)
    ctx = mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n)
    N = PAIR.nsats
    K = -1e4 * np.hstack([np.eye(2 * N), np.zeros((2 * N, 2 * N))])     # kp = 1e4 on x, y
    sf = StateFeedbackController(K).setup(ctx)
    A, B = inplane_matrices(PAIR)
    assert sf.fastest_rate() == (pytest.approx(np.abs(np.linalg.eigvals(A + B @ K)).max(),
                                               rel=1e-12), "K")
    assert sf.fastest_rate()[0] == pytest.approx(100.0, rel=1e-3)     # sqrt(kp), Hill ~ n
    with pytest.raises(mx.InputError) as e:
        mx.simulate(PAIR, t_span=1.0, controller=StateFeedbackController(K))
    assert e.value.field == "K"
    rc = ReconfigurationController(20.0, 1e6).setup(ctx)
    top = rc.top
    other = 1 - top
    rate = 2 * PAIR.n * 1e6 * (1 + PAIR.masses[top] / PAIR.masses[other])
    assert rc.fastest_rate() == (pytest.approx(rate, rel=1e-12), "damping")
    with pytest.raises(mx.InputError) as e:
        mx.simulate(PAIR, t_span=1.0, controller=ReconfigurationController(20.0, 1e6))
    assert e.value.field == "damping"


def test_the_eq39_law_rate_whichever_end_of_the_link_is_on_top():
    from momex_opt.sim.controllers import ReconfigurationController
    # link (0, 1) with satellite 1 on top (the 1000 kg one, z = 10 m)
    eq = mx.solve_equilibrium([100.0, 1000.0], [[0, 0, -100.0], [0, 0, 10.0]], [(0, 1)],
                              ORBIT)
    rc = ReconfigurationController(20.0, 3.0).setup(mx.sim.SimContext(equilibrium=eq, n=eq.n))
    assert rc.top == 1
    assert rc.fastest_rate() == (pytest.approx(2 * eq.n * 3.0 * (1 + 1000.0 / 100.0),
                                               rel=1e-12), "damping")


def test_the_trajectory_tracker_reports_its_pd():
    from momex_opt.sim.controllers import TrajectoryController
    N = PAIR.nsats
    hill = np.zeros((2, N, 6))
    hill[:, :, :3] = PAIR.positions
    tc = TrajectoryController([0.0, 10.0], hill, np.tile(PAIR.alpha, (1, 1)),
                              np.zeros((1, N, 3)), kp=1e4, kd=1.0)
    tc.setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert tc.fastest_rate() == (pytest.approx(_rate(1e4, 1.0), rel=1e-9), "kp")
    tc = TrajectoryController([0.0, 10.0], hill, np.tile(PAIR.alpha, (1, 1)),
                              np.zeros((1, N, 3)), kp=1.0, kd=1e3)
    tc.setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert tc.fastest_rate() == (pytest.approx(_rate(1.0, 1e3), rel=1e-9), "kd")


def test_a_combination_reports_its_fastest_part():
    c = CombinedController([PDController(1.0), PDController(0.0, 100.0)])
    c.setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert c.fastest_rate() == (pytest.approx(100.0), "kd")


def test_campaign_noise_keeps_the_inner_rate():
    from momex_opt.campaign.noise import NoisyController
    ctx = mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n)
    noisy = NoisyController(PDController(1e4, 0.0), seed=0, period=10.0)
    noisy.setup(ctx)
    assert noisy.fastest_rate() == (pytest.approx(100.0, rel=1e-12), "kp")
