"""Bad input to MPCController: a momex_opt error naming the field, value and rule, raised
in __init__ before any solver is built, or in setup for a run that does not fit."""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCController
from momex_opt.sim import SimContext, simulate

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0
NX, NU = 12, 6
NOT_PSD = np.diag([1.0] * 11 + [-1.0])


@pytest.fixture(autouse=True)
def no_solver_built(monkeypatch):
    """Refusals happen before compile: make compiling fail loudly if it is reached."""
    import momex_opt.mpc.controller as c

    def boom(spec):
        raise AssertionError("compile_qp reached with bad input")

    monkeypatch.setattr(c, "compile_qp", boom)


@pytest.mark.parametrize("kwargs, error, field, rule", [
    (dict(horizon=0), mx.InputError, "horizon", r"horizon = 0: must be in 1\.\.10000"),
    (dict(horizon=2.5), mx.InputError, "horizon", r"horizon = 2\.5: must be an integer"),
    (dict(horizon=True), mx.InputError, "horizon", "must be an integer"),
    (dict(dt=0.0), mx.InputError, "dt", r"dt = 0\.0: must be > 0"),
    (dict(dt=-60.0), mx.InputError, "dt", "must be > 0"),
    (dict(dt=math.nan), mx.InputError, "dt", "must be finite"),
    (dict(Q=NOT_PSD), mx.InputError, "Q", "not positive semidefinite"),
    (dict(Q=np.ones((NX, NX)) + np.triu(np.ones((NX, NX)))), mx.InputError, "Q",
     "not symmetric"),
    (dict(Q=np.eye(4)), mx.DimensionError, "Q", r"expected \(12, 12\)"),
    (dict(R=np.diag([1.0] * 5 + [0.0])), mx.InputError, "R", "not positive definite"),
    (dict(R=-np.eye(NU)), mx.InputError, "R", "not positive definite"),
    (dict(R=np.ones(5)), mx.DimensionError, "R", r"expected \(6,\)"),
    (dict(thrust_max=0.0), mx.InputError, "thrust_max", r"thrust_max = 0\.0: must be > 0"),
    (dict(thrust_max=-1e-6), mx.InputError, "thrust_max", "must be > 0"),
    (dict(deadband=0.0), mx.InputError, "deadband", r"deadband = 0\.0: must be > 0"),
    (dict(deadband=-0.1), mx.InputError, "deadband", "must be > 0"),
    (dict(alpha_control=True, alpha_max=0.5 * PAIR.alpha), mx.InputError, "alpha_max",
     "below the equilibrium's force"),
    (dict(alpha_control=True, alpha_max=[1.0, 1.0]), mx.DimensionError, "alpha_max",
     r"expected a scalar or \(1,\)"),
    (dict(alpha_max=1.0), mx.InputError, "alpha_max", "alpha_control is False"),
    (dict(reference=np.zeros((10, 7))), mx.DimensionError, "reference",
     r"shape \(10, 7\): expected \(K, 12\)"),
    (dict(reference=(np.zeros((10, 12)), np.zeros((10, 4)))), mx.DimensionError,
     "reference", r"inputs have shape \(10, 4\): expected \(K, 6\)"),
    (dict(reference=np.zeros((10, 3, 6))), mx.DimensionError, "reference", "Hill states"),
    (dict(cost="l2"), mx.InputError, "cost", "must be one of"),
    (dict(thrust_norm="inf"), mx.InputError, "thrust_norm", "must be one of"),
    (dict(fallback="hold"), mx.InputError, "fallback", "must be one of"),
    (dict(solver="qpoases"), mx.InputError, "solver", "must be one of"),
    (dict(terminal="set"), mx.InputError, "terminal", "must be one of"),
    (dict(terminal=None), mx.InputError, "terminal", "terminal = None: must be one of"),
    (dict(thrust_max=1e305), mx.InputError, "thrust_max",
     r"thrust_max = 1e\+305 m/s\^2: must be <= 1 m/s\^2"),
    (dict(solver_options=[("max_iter", 1)]), mx.InputError, "solver_options", "dict"),
])
def test_refused_in_init(kwargs, error, field, rule):
    args = dict(dt=DT)
    args.update(kwargs)
    with pytest.raises(error, match=rule) as e:
        MPCController(PAIR, **args)
    assert e.value.field == field


def test_not_an_equilibrium():
    with pytest.raises(mx.InputError, match="must be an Equilibrium") as e:
        MPCController("pair", DT)
    assert e.value.field == "equilibrium"


@pytest.fixture
def built(monkeypatch):
    monkeypatch.undo()


@pytest.mark.parametrize("period", [None, 30.0, 60.5])
def test_control_period_must_be_dt(built, period):
    ctrl = MPCController(PAIR, DT, horizon=3)
    with pytest.raises(mx.InputError, match="control_period") as e:
        ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=period))
    assert e.value.field == "control_period"


def test_simulate_without_hold_is_refused(built):
    with pytest.raises(mx.InputError, match="discrete-time law with dt = 60 s") as e:
        simulate(PAIR, t_span=600.0, controller=MPCController(PAIR, DT, horizon=3))
    assert e.value.field == "control_period"


def test_thrust_bound_the_run_would_cut(built):
    ctrl = MPCController(PAIR, DT, horizon=3, thrust_max=1e-5, thrust_norm="axis")
    ctx = SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT, max_thrust=1e-5)
    with pytest.raises(mx.InputError, match="above the run's max_thrust") as e:
        ctrl.setup(ctx)
    assert e.value.field == "thrust_max"
    # the Euclidean bound fits; no bound of its own: the run's is adopted
    MPCController(PAIR, DT, horizon=3, thrust_max=1e-5, thrust_norm="euclidean").setup(ctx)
    free = MPCController(PAIR, DT, horizon=3).setup(ctx)
    assert np.isclose(free._uhi[0] * free.model.Su[0], 1e-5 / math.sqrt(3))


def test_force_limit_above_the_run_is_refused(built):
    ctrl = MPCController(PAIR, DT, horizon=3, alpha_control=True, alpha_max=2 * PAIR.alpha)
    with pytest.raises(mx.InputError, match="exceeds the run's max_alpha") as e:
        ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT,
                              max_alpha=1.5 * PAIR.alpha))
    assert e.value.field == "alpha_max"


def test_other_formation_is_refused(built):
    other = mx.chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    with pytest.raises(mx.InputError, match="not the one the MPC") as e:
        MPCController(PAIR, DT, horizon=3).setup(
            SimContext(equilibrium=other, n=other.n, control_period=DT))
    assert e.value.field == "equilibrium"


def test_same_formation_on_another_orbit_is_refused(built):
    """Same masses and positions at r = 7000 km: n, and so alpha* (Eq. 3), differ."""
    other = mx.chain_equilibrium([1000.0, 100.0], [110.0], mx.Orbit(radius=7000e3), y=10.0)
    assert np.array_equal(other.positions, PAIR.positions)
    ctrl = MPCController(PAIR, DT, horizon=3)
    with pytest.raises(mx.InputError, match="orbit radius 7000000.0 vs the MPC's 6800000.0") as e:
        ctrl.setup(SimContext(equilibrium=other, n=other.n, control_period=DT))
    assert e.value.field == "equilibrium" and "alpha" in str(e.value)
    # an equal copy (not the same object) is accepted
    copy = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    ctrl.setup(SimContext(equilibrium=copy, n=copy.n, control_period=DT))


@pytest.mark.parametrize("solver", ["osqp", "casadi"])
@pytest.mark.parametrize("options, rule", [
    ({"max_itr": 10}, r"solver_options\['max_itr'\]: not a known OSQP setting"),
    ({"max_iter": 0}, r"solver_options\['max_iter'\] = 0: must be an integer, in 1\.\.1000000"),
    ({"max_iter": "10"}, r"solver_options\['max_iter'\] = '10': must be an integer"),
    ({"max_iter": math.nan}, r"solver_options\['max_iter'\] = nan: must be an integer"),
    ({"max_iter": True}, r"solver_options\['max_iter'\] = True: must be an integer"),
    ({"eps_abs": -1e-6}, r"solver_options\['eps_abs'\] = -1e-06: must be a finite number, >= 0"),
    ({"eps_rel": math.inf}, r"solver_options\['eps_rel'\] = inf: must be a finite number"),
    ({"eps_abs": 0.0, "eps_rel": 0.0}, "eps_abs = eps_rel = 0: OSQP cannot terminate"),
    ({"verbose": "yes"}, r"solver_options\['verbose'\] = 'yes': must be a bool"),
    ({"alpha": 2.0}, r"solver_options\['alpha'\] = 2.0: must be a finite number, in \(0, 2\)"),
])
def test_bad_solver_options(options, rule, solver):
    with pytest.raises(mx.InputError, match=rule) as e:
        MPCController(PAIR, DT, horizon=3, solver=solver, solver_options=options)
    assert e.value.field == "solver_options"


@pytest.mark.parametrize("solver, error", [
    ("osqp", r"solver_options\['time_limit'\] = -1.0: must be a finite number, > 0"),
    ("casadi", r"solver_options\['time_limit'\]: not an option of CasADi's osqp interface"),
])
def test_time_limit(solver, error):
    with pytest.raises(mx.InputError, match=error) as e:
        MPCController(PAIR, DT, horizon=3, solver=solver, solver_options={"time_limit": -1.0})
    assert e.value.field == "solver_options"


def test_good_solver_options_are_used(built):
    ctrl = MPCController(PAIR, DT, horizon=3, solver_options={"max_iter": 7, "polishing": True,
                                                              "time_limit": 5.0})
    assert ctrl.backend.options["max_iter"] == 7 and ctrl.backend.options["polishing"] is True
    MPCController(PAIR, DT, horizon=3, solver="casadi", solver_options={"polishing": True})


@pytest.mark.parametrize("links, alpha", [(np.zeros((0, 2), int), np.zeros(0)),
                                          ([[0, 1]], [0.0])])
def test_alpha_control_without_a_link_that_moves_z(links, alpha):
    """No links, or one along-track link (no z component, alpha* = 0 by Eq. 3)."""
    eq = mx.Equilibrium(masses=[100.0, 100.0], positions=[[0.0, 0.0, 0.0], [0.0, 10.0, 0.0]],
                        links=links, alpha=alpha, orbit=ORBIT)
    with pytest.raises(mx.InputError, match="no link can move z") as e:
        MPCController(eq, DT, horizon=3, alpha_control=True)
    assert e.value.field == "alpha_control"


@pytest.mark.parametrize("alpha_control", [False, True])
def test_run_force_limit_below_the_equilibrium_is_refused(built, alpha_control):
    ctrl = MPCController(PAIR, DT, horizon=3, alpha_control=alpha_control)
    with pytest.raises(mx.InputError, match="below the equilibrium's forces") as e:
        ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT,
                              max_alpha=0.5 * PAIR.alpha))
    assert e.value.field == "max_alpha"
    ctrl.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT,
                          max_alpha=PAIR.alpha))                 # at the force: accepted


@pytest.mark.parametrize("kwargs, field, rule", [
    (dict(dt=1e-9), "dt", r"dt = 1e-09 s is too short against the orbital time scale"),
    (dict(dt=DT, R=np.full(NU, 1e300)), "R", r"R is 1\.\d+e\+292 times Q in scaled units"),
    (dict(dt=DT, R=np.full(NU, 1e30)), "R", "badly scaled against each other"),
    (dict(dt=DT, Q=np.zeros(NX)), "Q", "the unstable in-plane modes must be seen by Q"),
])
def test_riccati_failure_names_its_cause(built, kwargs, field, rule):
    with pytest.raises(mx.InputError, match=rule) as e:
        MPCController(PAIR, horizon=3, **kwargs)
    assert e.value.field == field and "no stabilizing solution" in str(e.value)


@pytest.mark.parametrize("f", [1 + 1e-12, 1.001, 2.0, 36.0, 1e9])
def test_dt_beyond_half_the_period_is_refused_before_any_design(built, monkeypatch, f):
    # n dt > pi: fewer than two samples per orbit (Nyquist for the orbital rate n). Such
    # designs were built before, every QP reported solved, and the simulated pair left
    # the Hill limits at 1.3 periods a step; now refused before dlqr is called
    import control

    def no_design(*a, **k):
        raise AssertionError("dlqr called")

    monkeypatch.setattr(control, "dlqr", no_design)
    T = PAIR.orbit.period
    dt = f * math.pi / PAIR.n
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, dt, horizon=3)
    assert e.value.field == "dt"
    assert str(e.value) == (f"dt = {dt!r} s is longer than half the orbital period, "
                            f"pi / n = {math.pi / PAIR.n!r} s (the period is {T:.6g} s; "
                            f"n dt = {PAIR.n * dt!r} > pi): the sampled model aliases the "
                            f"orbital modes")


def test_dt_at_half_the_period_reaches_the_design(built, monkeypatch):
    # the rule is n dt > pi, not >=: exactly half the period is left to the design (and
    # to its own diagnosis of the held inputs there)
    import control
    calls = []

    def spy(*a, **k):
        calls.append(1)
        raise ValueError("forced")

    monkeypatch.setattr(control, "dlqr", spy)
    dt = math.pi / PAIR.n
    assert PAIR.n * dt <= math.pi
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, dt, horizon=3)
    assert calls == [1] and e.value.field == "dt" and "is half the orbital period" in str(e.value)
