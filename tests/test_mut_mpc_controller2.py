"""MPCController: argument names in refusals and the round-off test of a formation's
forces (issue 13, eighth mutation pass, momex_opt.mpc.controller).

References: the field names of the public signature; the documented rule of
``_equilibrium_differences`` for the exchange forces (``numpy.allclose`` with rtol 1e-12
and an absolute floor of 1e-12 times the largest force), probed on both sides.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCController
from momex_opt.sim import SimContext

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_alpha_control_must_be_a_boolean(value):
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, alpha_control=value)
    assert e.value.field == "alpha_control"
    assert str(e.value).startswith("alpha_control = ") and "must be True or False" in str(e.value)


def _with_alpha(alpha):
    return mx.Equilibrium(masses=PAIR.masses, positions=PAIR.positions, links=PAIR.links,
                          alpha=alpha, orbit=PAIR.orbit)


@pytest.mark.parametrize("rel, refused", [(1.5e-12, False), (3e-12, True), (1e-11, True)])
def test_exchange_force_round_off_threshold(rel, refused):
    # |a - b| <= 1e-12 max|b| + 1e-12 |b|: 2e-12 relative for one link
    c = MPCController(PAIR, DT, horizon=2)
    other = _with_alpha(PAIR.alpha * (1 + rel))
    ctx = SimContext(equilibrium=other, n=other.n, control_period=DT)
    if not refused:
        c.setup(ctx)
        return
    with pytest.raises(mx.InputError) as e:
        c.setup(ctx)
    assert e.value.field == "equilibrium"
    assert f"alpha {other.alpha.tolist()} N vs the MPC's {PAIR.alpha.tolist()} N" in str(e.value)


@pytest.mark.parametrize("field", ["l1_regularization", "deadband_weight", "deadband",
                                   "thrust_max"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_positive_scalars_are_refused_by_name(field, value):
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, **{field: value})
    assert e.value.field == field
    assert str(e.value) == f"{field} = {value}: must be > 0"


def test_alpha_max_refusals_name_the_field_and_the_link():
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, alpha_control=True, alpha_max=-1.0)
    assert e.value.field == "alpha_max" and str(e.value) == "alpha_max = -1.0: must be >= 0"
    # at the equilibrium's force less its round-off allowance: accepted
    c = MPCController(PAIR, DT, horizon=2, alpha_control=True,
                      alpha_max=PAIR.alpha * (1 - 1e-12))
    np.testing.assert_array_equal(c.alpha_max, PAIR.alpha * (1 - 1e-12))
    three = mx.chain_equilibrium([1000.0, 100.0, 100.0], [110.0, 110.0], ORBIT, y=10.0)
    amax = three.alpha * np.array([2.0, 0.5])          # only the second link is short
    with pytest.raises(mx.InputError) as e:
        MPCController(three, DT, horizon=2, alpha_control=True, alpha_max=amax)
    assert e.value.field == "alpha_max"
    assert str(e.value).startswith(f"alpha_max[1] = {amax[1]:.6g} N is below the "
                                   f"equilibrium's force {three.alpha[1]:.6g} N")


def test_reference_of_two_rows_is_states_not_a_pair():
    c0 = MPCController(PAIR, DT, horizon=2)
    ref = np.zeros((2, c0.nx))
    ref[:, 0] = 0.1
    c = MPCController(PAIR, DT, horizon=2, reference=ref)   # an array, not (states, inputs)
    xs, us = c._reference
    np.testing.assert_array_equal(xs, ref)
    assert us is None
    one = MPCController(PAIR, DT, horizon=2, reference=(ref[:1], np.zeros((1, c0.nu))))
    assert one._reference[0].shape == (1, c0.nx) and one._reference[1].shape == (1, c0.nu)
    bad = ref.copy()
    bad[1, 3] = np.nan
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, reference=bad)
    assert e.value.field == "reference"
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, reference=(ref, np.full((2, c0.nu), np.inf)))
    assert e.value.field == "reference"


def test_a_new_controller_has_an_empty_log():
    from momex_opt.mpc.log import MPCLog
    c = MPCController(PAIR, DT, horizon=2)
    assert isinstance(c.log, MPCLog) and len(c.log) == 0


@pytest.mark.parametrize("thrust_max", [None, 2e-5])
def test_default_l1_weight_is_the_quadratic_cost_slope_at_the_bound(thrust_max):
    # docstring: "Default 2 R_s,jj u_ref with u_ref the scaled thrust bound (or 1e-3
    # unbounded)"; R_s = R scaled by the input units Su (momex_opt.mpc.model)
    c = MPCController(PAIR, DT, horizon=2, cost="l1", thrust_max=thrust_max)
    Su = c.model.Su
    Rs = c.R * np.outer(Su, Su)
    thr = c.model.thrust_inputs
    uref = 1e-3 if thrust_max is None else thrust_max / (PAIR.length_scale * PAIR.n ** 2)
    np.testing.assert_allclose(c.spec.l1_weight, 2 * np.diag(Rs)[thr] * uref, rtol=1e-12)
    assert c.spec.l1_weight.dtype == float
    # a weight R of 4 per scaled unit: the slope is 8 u_ref (not 2 u_ref / 4)
    c4 = MPCController(PAIR, DT, horizon=2, cost="l1", thrust_max=thrust_max, R=4.0 / Su**2)
    np.testing.assert_allclose(c4.spec.l1_weight, 8 * uref, rtol=1e-12)
    w = MPCController(PAIR, DT, horizon=2, cost="l1", l1_weight=3).spec.l1_weight
    assert w.dtype == float and np.all(w == 3.0) and w.shape == thr.shape


def test_a_non_finite_state_is_not_handed_to_the_solver():
    c = MPCController(PAIR, DT, horizon=2)
    x = np.zeros(c.nx)
    x[[3, 7]] = [np.nan, np.inf]                  # the first non-finite entry is named
    r = c.solve(x)
    assert r.status == "numerical_error" and r.w is None and r.y is None
    assert r.iterations == 0 and np.isnan(r.objective) and r.solve_time == 0.0
    assert r.message == "the measured state x[3] = nan is not finite"
    assert c._backend_used is False               # the solver never ran
    r = c.solve([0.0] * (c.nx - 1) + [float("-inf")])   # a list: converted to floats
    assert r.message == f"the measured state x[{c.nx - 1}] = -inf is not finite"


def test_a_new_controller_starts_from_no_plan_at_time_zero():
    c = MPCController(PAIR, DT, horizon=2)
    assert c._plan is None and c._plan_age == 0 and c.t0 == 0.0 and c.last_result is None
    assert c._backend_used is False


def test_setup_binds_the_context_and_accepts_a_copy_of_a_lone_satellite():
    lone = mx.chain_equilibrium([1000.0], [], ORBIT)
    c = MPCController(lone, DT, horizon=2)
    copy = mx.Equilibrium(masses=lone.masses, positions=lone.positions, links=lone.links,
                          alpha=lone.alpha, orbit=mx.Orbit(radius=6800e3))
    ctx = SimContext(equilibrium=copy, n=copy.n, control_period=DT)
    assert c.setup(ctx) is c and c.context is ctx


def test_solve_defaults_to_step_zero_of_the_reference():
    c0 = MPCController(PAIR, DT, horizon=2)
    ref = np.zeros((3, c0.nx))
    ref[1:, 0] = 0.5                              # the reference moves after step 0
    fresh = lambda: MPCController(PAIR, DT, horizon=2, reference=ref)   # no warm start
    x = np.zeros(c0.nx)
    assert fresh().solve(x).objective == fresh().solve(x, 0).objective \
        != fresh().solve(x, 1).objective


def test_default_horizon_is_the_documented_50():
    assert "(>= 1; default 50)" in MPCController.__doc__
    assert MPCController(PAIR, DT).horizon == 50


def test_the_stored_plan_is_in_si_and_starts_with_the_applied_input():
    c = MPCController(PAIR, DT, horizon=10)
    c.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    hill = np.zeros((2, 6))
    hill[:, :3] = PAIR.positions
    hill[0, 0] += 1.0                             # a 1 m radial offset
    cmd = c.command(0.0, hill)
    # the plan's first row is the input applied now (m/s^2: in-plane thrust of both)
    np.testing.assert_allclose(c._plan[0, :4], cmd.thrust[:, :2].ravel(), rtol=1e-12,
                               atol=1e-30)
    assert np.abs(cmd.thrust).max() > 0
    log = c.log.as_arrays()
    assert log["t"].tolist() == [0.0] and log["solve_time"][0] > 0


def test_a_raise_fallback_logs_its_step_before_raising():
    c = MPCController(PAIR, DT, horizon=10, fallback="raise", solver_options={"max_iter": 1})
    c.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    hill = np.zeros((2, 6))
    hill[:, :3] = PAIR.positions
    hill[0, 0] += 1.0
    with pytest.raises(mx.SolveFailed, match=r"MPC QP at t = 120 s not solved: status "
                                             r"'max_iter'"):
        c.command(120.0, hill)
    log = c.log.as_arrays()
    assert log["t"].tolist() == [120.0] and log["action"].tolist() == ["raise"]
    assert np.isfinite(log["solve_time"][0]) and log["solve_time"][0] > 0
    assert log["fallback"].tolist() == [True] and np.isnan(log["objective"][0])
    assert log["status"].tolist() == ["max_iter"] and log["iterations"].tolist() == [1]
