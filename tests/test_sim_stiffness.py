"""Continuous control too stiff for an explicit integrator is refused before the run.

A step of an explicit method cannot exceed about pi / |lambda| for the fastest mode
(two steps per period of an oscillation; DOP853's real-axis stability limit is ~3.3),
so a run of T seconds needs at least T |lambda| / pi steps. Above MAX_STEPS = 1e7 the
run would take days (red team 2026-12-17: kp = 1e12 1/s^2 over 0.01 orbit ran past
25 s; measured here, kp = 1e6 over the same 56 s took 138 s, 2.6 million evaluations)."""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.sim import PDController
from momex_opt.sim.controllers import CombinedController, ConstantAlpha
from momex_opt.sim.simulate import MAX_STEPS

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)


def _rate(kp, kd):
    """|lambda| of s^2 + kd s + kp, in closed form, independently of the package."""
    roots = np.roots([1.0, kd, kp])
    return float(np.abs(roots).max())


@pytest.mark.parametrize("kp, kd, field", [(1e12, 0.0, "kp"), (0.0, 1e19, "kd"),
                                           (1e8, 1e2, "kp"), (1e2, 1e7, "kd"),
                                           (1e4, math.sqrt(4.5e4), "kd"),    # just overdamped
                                           (1e4, math.sqrt(3.5e4), "kp")])   # just under
def test_fastest_rate_is_the_largest_root(kp, kd, field):
    c = PDController([kp, 0.5 * kp], [kd, 0.5 * kd]).setup(
        mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    rate, name = c.fastest_rate()
    assert rate == pytest.approx(_rate(kp, kd), rel=1e-9) and name == field


@pytest.fixture
def small_budget(monkeypatch):
    """MAX_STEPS = 10, so that a run the rule failed to refuse is short (1 s at a rate of
    ~32 1/s), not days long."""
    import importlib
    sim_module = importlib.import_module("momex_opt.sim.simulate")
    monkeypatch.setattr(sim_module, "MAX_STEPS", 10)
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
                f"integrator over the 1 s run, more than MAX_STEPS = 10; ")
        else:
            assert run().status.name == "COMPLETED"


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # scipy's BDF Jacobian
@pytest.mark.parametrize("method, checked", [("RK23", True), ("RK45", True),
                                             ("DOP853", True), ("Radau", False),
                                             ("BDF", False), ("LSODA", False)])
def test_only_explicit_methods_and_continuous_control_are_checked(small_budget, method,
                                                                    checked):
    kp = (1.5 * math.pi * small_budget) ** 2
    run = lambda **kw: mx.simulate(PAIR, t_span=1.0, controller=PDController(kp),
                                   method=method, **kw)
    if checked:
        with pytest.raises(mx.InputError, match="continuous control this stiff"):
            run()
    else:
        assert run().status.name == "COMPLETED"
    assert run(control_period=0.5).status is not None           # sampled: never checked


def test_a_run_beyond_max_steps_is_refused_naming_the_gain():
    T = 0.01 * ORBIT.period
    kp = (math.pi * MAX_STEPS / T * 1.01) ** 2          # 1 % past the budget
    with pytest.raises(mx.InputError) as e:
        mx.simulate(PAIR, orbits=0.01, controller=PDController(kp))
    assert e.value.field == "kp"
    steps = T * math.sqrt(kp) / math.pi
    assert str(e.value) == (f"kp: continuous control this stiff (fastest closed-loop rate "
                            f"{math.sqrt(kp):.3g} 1/s) needs at least {steps:.3g} steps of an "
                            f"explicit integrator over the {T:.6g} s run, more than MAX_STEPS "
                            f"= 1e+07; lower the gains or sample the law (control_period)")
    with pytest.raises(mx.InputError) as e:                 # through a combination too
        mx.simulate(PAIR, orbits=0.01, controller=CombinedController(
            [ConstantAlpha(PAIR.alpha), PDController(0.0, 1e19)]))
    assert e.value.field == "kd"


def test_the_same_gain_is_flown_sampled_or_within_the_budget():
    T = 0.01 * ORBIT.period
    kp = (math.pi * MAX_STEPS / T * 1.01) ** 2
    # held commands are not in the right-hand side: no stiffness (the loop is unstable
    # at this gain and leaves the Hill limits, which is the run's answer)
    r = mx.simulate(PAIR, orbits=0.01, controller=PDController(kp), control_period=1.0)
    assert r.status is not None
    # the paper's gain is nowhere near the budget
    r = mx.simulate(PAIR, orbits=1, controller=PDController(4.01 * PAIR.n**2))
    assert r.status.name == "COMPLETED"
    # 1 % inside the budget the rule does not fire (its threshold is the step count)
    c = PDController((math.pi * MAX_STEPS / T * 0.99) ** 2).setup(
        mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert T * c.fastest_rate()[0] / math.pi < MAX_STEPS     # just inside: accepted


def test_exactly_max_steps_is_accepted(small_budget):
    # the rule is "more than MAX_STEPS": kd = 10 pi over 1 s is exactly 10 steps
    kd = 10 * math.pi
    c = PDController(0.0, kd).setup(mx.sim.SimContext(equilibrium=PAIR, n=PAIR.n))
    assert 1.0 * c.fastest_rate()[0] / math.pi == 10.0
    assert mx.simulate(PAIR, t_span=1.0, controller=PDController(0.0, kd)).status.name == \
        "COMPLETED"
