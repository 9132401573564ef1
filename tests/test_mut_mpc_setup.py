"""MPCController.setup against the run, the input bounds it derives, and the per-solve
OSQP tolerance (mutation survivors of issue 13, momex_opt.mpc.controller).

References: the bounds in scaled units computed here from the model's scales (thrust in
``l n^2``, forces in ``F = m_max n^2 l``), the adopted bound as the docstring states it
(the run's ``max_thrust`` as a norm: per axis ``T / sqrt(k)`` with k = 3 axes, or 2 with
``alpha_control``), and the tolerances on both sides of each check.
"""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCController, state_vector
from momex_opt.sim import SimContext

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0
ACC = PAIR.length_scale * PAIR.n**2
F = 1000.0 * PAIR.n**2 * PAIR.length_scale
INF = 1e30


def ctx(**kw):
    return SimContext(equilibrium=PAIR, n=PAIR.n, control_period=kw.pop("cp", DT), **kw)


@pytest.mark.parametrize("alpha_control, k", [(False, 3), (True, 2)])
def test_run_bound_adopted_per_axis(alpha_control, k):
    c = MPCController(PAIR, DT, horizon=2, alpha_control=alpha_control)
    c.setup(ctx(max_thrust=1e-5))
    nthr = 3 * 2 if not alpha_control else 2 * 2
    np.testing.assert_allclose(c._uhi[:nthr], 1e-5 / math.sqrt(k) / ACC, rtol=1e-12)
    np.testing.assert_allclose(c._ulo[:nthr], -1e-5 / math.sqrt(k) / ACC, rtol=1e-12)
    assert c._radius == INF
    if alpha_control:                  # forces: alpha >= 0, no upper limit
        np.testing.assert_allclose(c._ulo[4:], -PAIR.alpha / F, rtol=1e-12)
        assert (c._uhi[4:] == INF).all()


@pytest.mark.parametrize("alpha_control", [False, True])
def test_run_bound_adopted_as_a_norm_with_euclidean(alpha_control):
    c = MPCController(PAIR, DT, horizon=2, thrust_norm="euclidean",
                      alpha_control=alpha_control)
    c.setup(ctx(max_thrust=1e-5))
    split = 1.0 if alpha_control else 1 / math.sqrt(2)     # in-plane and |u_z| share it
    assert c._radius == pytest.approx(split * 1e-5 / ACC, rel=1e-12)
    assert (c._uhi[:4] == INF).all() and (c._ulo[:4] == -INF).all()
    if not alpha_control:
        np.testing.assert_allclose(c._uhi[4:6], split * 1e-5 / ACC, rtol=1e-12)
        np.testing.assert_allclose(c._ulo[4:6], -split * 1e-5 / ACC, rtol=1e-12)


def test_own_bound_kept_when_the_run_allows_it():
    T = 1e-5
    c = MPCController(PAIR, DT, horizon=2, thrust_max=T)          # axis: norm sqrt(3) T
    c.setup(ctx(max_thrust=math.sqrt(3) * T * (1 + 0.5e-9)))
    np.testing.assert_allclose(c._uhi[:6], T / ACC, rtol=1e-12)
    with pytest.raises(mx.InputError) as e:
        c.setup(ctx(max_thrust=math.sqrt(3) * T * (1 - 1e-6)))
    assert e.value.field == "thrust_max"
    run = math.sqrt(3) * T * (1 - 1e-6)
    assert str(e.value) == (f"thrust_max = {T:g} m/s^2 (axis) allows thrust vectors of norm "
                            f"{math.sqrt(3) * T:g} m/s^2, above the run's max_thrust = {run:g} "
                            f"m/s^2, which would cut them: use thrust_norm='euclidean' or a "
                            f"smaller thrust_max")
    a = MPCController(PAIR, DT, horizon=2, thrust_max=T, alpha_control=True)  # 2 axes
    a.setup(ctx(max_thrust=math.sqrt(2) * T))
    with pytest.raises(mx.InputError, match="norm 1.41421e-05"):
        a.setup(ctx(max_thrust=math.sqrt(2) * T * (1 - 1e-6)))


def test_control_period_tolerance_both_sides():
    c = MPCController(PAIR, DT, horizon=2)
    c.setup(ctx(cp=DT * (1 + 0.5e-9)))
    c.setup(ctx(cp=DT * (1 - 0.5e-9)))
    for cp in (DT * (1 + 2e-9), DT * (1 - 2e-9)):
        with pytest.raises(mx.InputError) as e:
            c.setup(ctx(cp=cp))
        assert e.value.field == "control_period"
        assert str(e.value) == (f"control_period = {cp!r} s: the MPC is a discrete-time law "
                                f"with dt = 60 s; run simulate(..., control_period=60)")


def test_run_force_limit_tolerances_and_adoption():
    a = PAIR.alpha
    c = MPCController(PAIR, DT, horizon=2, alpha_control=True)
    c.setup(ctx(max_alpha=a * (1 - 0.5e-12)))                    # at the force: accepted
    with pytest.raises(mx.InputError) as e:
        c.setup(ctx(max_alpha=a * (1 - 2e-12)))
    assert e.value.field == "max_alpha"
    assert str(e.value) == (f"max_alpha = {a * (1 - 2e-12)!r} N is below the equilibrium's "
                            f"forces {a.tolist()} N")
    c.setup(ctx(max_alpha=2 * a))                                # adopted as the upper limit
    np.testing.assert_allclose(c._uhi[4:], (2 * a - a) / F, rtol=1e-12)
    own = MPCController(PAIR, DT, horizon=2, alpha_control=True, alpha_max=1.5 * a)
    own.setup(ctx(max_alpha=1.5 * a * (1 - 0.5e-12)))            # within round-off
    np.testing.assert_allclose(own._uhi[4:], 0.5 * a / F, rtol=1e-12)
    with pytest.raises(mx.InputError) as e:
        own.setup(ctx(max_alpha=1.5 * a * (1 - 2e-12)))
    assert e.value.field == "alpha_max"
    run = 1.5 * a * (1 - 2e-12)
    assert str(e.value) == (f"alpha_max = {(1.5 * a).tolist()} N exceeds the run's max_alpha = "
                            f"{run!r} N, which would clip the planned forces")
    z = MPCController(PAIR, DT, horizon=2)
    with pytest.raises(mx.InputError) as e:
        z.setup(ctx(max_alpha=0.5 * a))
    assert str(e.value).endswith("N: the simulator would clip the nominal forces the MPC's "
                                 "model holds constant (alpha_control=False), so the model "
                                 "would be wrong")


def test_alpha_max_scalar_and_tolerance_both_sides():
    a = float(PAIR.alpha[0])
    c = MPCController(PAIR, DT, horizon=2, alpha_control=True, alpha_max=a * (1 - 0.5e-12))
    assert c.alpha_max.shape == (1,) and c.alpha_max[0] == a * (1 - 0.5e-12)
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, alpha_control=True, alpha_max=a * (1 - 2e-12))
    assert str(e.value) == (f"alpha_max[0] = {a * (1 - 2e-12):.6g} N is below the "
                            f"equilibrium's force {a:.6g} N on that link: the formation could "
                            f"not be held")
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, alpha_max=2 * a)
    assert str(e.value) == ("alpha_max is given but alpha_control is False: the limit "
                            "applies to forces the MPC commands")


def test_per_solve_absolute_tolerance_follows_the_state():
    """eps_abs = 1e-3 max(|x0|, |x_ref|, 1e-6) in scaled units, unless set by the user."""
    c = MPCController(PAIR, DT, horizon=3)
    hill = np.zeros((2, 6))
    hill[:, :3] = PAIR.positions
    hill[0, 1] += 0.5                                  # 0.5 m along-track
    x = state_vector(PAIR, hill)
    assert c.solve(x).status == "solved"
    scaled = np.abs(x / c.model.Sx).max()
    assert c.backend.solver.settings.eps_abs == pytest.approx(1e-3 * scaled, rel=1e-12)
    c.solve(np.zeros(12))                              # at the equilibrium: the floor
    assert c.backend.solver.settings.eps_abs == pytest.approx(1e-9, rel=1e-12)
    xr = np.zeros((4, 12))
    xr[:, 3] = 2.0                                     # a reference 2 m along-track
    r = MPCController(PAIR, DT, horizon=3, reference=xr)
    r.solve(np.zeros(12))
    assert r.backend.solver.settings.eps_abs == pytest.approx(
        1e-3 * 2.0 / PAIR.length_scale, rel=1e-12)
    u = MPCController(PAIR, DT, horizon=3, solver_options={"eps_abs": 1e-5})
    u.solve(x)
    assert u.backend.solver.settings.eps_abs == 1e-5


def test_parameters_hold_the_reference_at_its_last_sample():
    K, H = 3, 4
    xr = np.arange(K * 12, dtype=float).reshape(K, 12)
    ur = np.arange(K * 6, dtype=float).reshape(K, 6) * 1e-7
    c = MPCController(PAIR, DT, horizon=H, reference=(xr, ur))
    lay, m = c.layout, c.model
    p = c.parameters(np.ones(12), 1)
    np.testing.assert_array_equal(p[lay["x0"]], 1.0 / m.Sx)
    want_x = xr[[1, 2, 2, 2, 2]] / m.Sx                 # samples k .. k + H, held at K - 1
    np.testing.assert_allclose(p[lay["xref"]], want_x.ravel(), rtol=1e-15)
    want_u = ur[[1, 2, 2, 2]] / m.Su
    np.testing.assert_allclose(p[lay["uref"]], want_u.ravel(), rtol=1e-15)
    np.testing.assert_array_equal(p[lay["ulo"]], c._ulo)
    np.testing.assert_array_equal(p[lay["uhi"]], c._uhi)
    assert p[lay["radius"]] == c._radius
    assert lay["size"] == p.size == 12 + 12 * (H + 1) + 6 * H + 6 + 6 + 1
