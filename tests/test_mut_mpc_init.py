"""MPCController.__init__: what it builds from its arguments and where its limits are
(mutation survivors of issue 13, momex_opt.mpc.controller).

References: the QP spec's entries as the docstring defines them (default L1 weight
2 R_s,jj u_ref with u_ref the scaled thrust bound or 1e-3, the deadband in units of the
length scale, free states), the limits (horizon 1..10000, thrust_max <= 1 m/s^2) on
both sides, and the refusals' exact field and text.
"""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCController
from momex_opt.sim import simulate

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0
ACC = PAIR.length_scale * PAIR.n**2


class Reached(Exception):
    pass


@pytest.fixture
def no_compile(monkeypatch):
    import momex_opt.mpc.controller as c

    def reached(spec):
        raise Reached(spec.horizon)

    monkeypatch.setattr(c, "compile_qp", reached)


def test_horizon_limit_both_sides(no_compile):
    with pytest.raises(Reached):
        MPCController(PAIR, DT, horizon=10_000)
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=10_001)
    assert str(e.value) == "horizon = 10001: must be in 1..10000" and e.value.field == "horizon"
    with pytest.raises(Reached):
        MPCController(PAIR, DT, horizon=np.int64(1))
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=np.bool_(True))
    assert str(e.value) == "horizon = np.True_: must be an integer >= 1"


def test_thrust_limit_both_sides(no_compile):
    with pytest.raises(Reached):
        MPCController(PAIR, DT, thrust_max=1.0)
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, thrust_max=1.0 + 1e-9)
    assert str(e.value) == ("thrust_max = 1 m/s^2: must be <= 1 m/s^2 (0.1 g, far above any "
                            "formation-keeping thruster; None for no bound)")


@pytest.mark.parametrize("name", ["", 3, None])
def test_name_must_be_a_non_empty_string(name):
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, name=name)
    assert e.value.field == "name"
    assert str(e.value) == f"name = {name!r}: must be a non-empty string"


def test_name_keys_the_log():
    c = MPCController(PAIR, DT, horizon=2, name="hold")
    r = simulate(PAIR, t_span=120.0, controller=c, control_period=DT)
    assert list(r.controller_logs) == ["hold"] and r.controller_logs["hold"] is c.log


def test_not_an_equilibrium_exact_message():
    with pytest.raises(mx.InputError) as e:
        MPCController([1, 2], DT)
    assert str(e.value) == "equilibrium = [1, 2]: must be an Equilibrium"


@pytest.mark.parametrize("kw, T", [({}, None), ({"thrust_max": 2e-6}, 2e-6)])
def test_spec_entries(kw, T):
    c = MPCController(PAIR, DT, horizon=3, cost="l1", deadband=0.4, **kw)
    s = c.spec
    uref = 1e-3 if T is None else T / ACC
    np.testing.assert_allclose(s.l1_weight, 2.0 * uref * np.ones(6), rtol=1e-12)
    assert s.deadband == pytest.approx(0.4 / PAIR.length_scale, rel=1e-15)
    np.testing.assert_array_equal(s.deadband_states, [0, 1, 2, 3, 8, 9])
    np.testing.assert_array_equal(s.free_states, np.arange(12))
    np.testing.assert_array_equal(s.thrust, np.arange(6))
    assert s.l1_regularization == 1e-2 and s.deadband_weight == 1.0 and s.nsats == 2
    assert s.horizon == 3 and s.thrust_norm == "axis" and s.P is not None
    assert (c.nx, c.nu) == (12, 6)
    a = MPCController(PAIR, DT, horizon=3, alpha_control=True, deadband=0.4, terminal="none",
                      l1_regularization=0.5, deadband_weight=2.0)
    assert a.spec.P is None and a.spec.l1_weight is None and a.nu == 5
    np.testing.assert_array_equal(a.spec.free_states, np.arange(8))
    np.testing.assert_array_equal(a.spec.deadband_states, np.arange(4))
    assert a.spec.l1_regularization == 0.5 and a.spec.deadband_weight == 2.0


def test_default_weights_are_identity_in_scaled_units():
    c = MPCController(PAIR, DT, horizon=2)
    np.testing.assert_allclose(c.Q * np.outer(c.model.Sx, c.model.Sx), np.eye(12), rtol=1e-12)
    np.testing.assert_allclose(c.R * np.outer(c.model.Su, c.model.Su), np.eye(6), rtol=1e-12)


@pytest.mark.parametrize("w, want", [(0.5, [0.5] * 6), ([1, 2, 3, 4, 5, 6], [1, 2, 3, 4, 5, 6]),
                                     ([0.25], [0.25] * 6)])
def test_l1_weight_given(w, want):
    c = MPCController(PAIR, DT, horizon=2, cost="l1", l1_weight=w)
    np.testing.assert_array_equal(c.spec.l1_weight, want)
    assert c.spec.l1_weight.dtype == float


@pytest.mark.parametrize("w", [[1.0, 2.0, 3.0], np.ones((6, 1))])
def test_l1_weight_of_another_shape(w):
    with pytest.raises(mx.DimensionError) as e:
        MPCController(PAIR, DT, horizon=2, cost="l1", l1_weight=w)
    assert e.value.field == "l1_weight"
    assert str(e.value) == (f"l1_weight has shape {np.shape(w)}: expected a scalar or (6,)")


def test_l1_weight_negative_is_refused():
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2, cost="l1", l1_weight=-1.0)
    assert e.value.field == "l1_weight"


def test_reference_forms():
    xr = np.zeros((3, 12))
    xr[:, 1] = 0.25
    hill = np.zeros((3, 2, 6))
    hill[:, :, :3] = PAIR.positions
    hill[:, 0, 1] += 0.25
    ur = np.full((2, 6), 1e-8)
    forms = [xr, hill, (xr, None), [xr, ur], (hill, ur)]
    ps = [MPCController(PAIR, DT, horizon=2, reference=f).parameters(np.zeros(12), 0)
          for f in forms]
    lay = MPCController(PAIR, DT, horizon=2).layout
    for p in ps[1:]:
        np.testing.assert_allclose(p[lay["xref"]], ps[0][lay["xref"]], rtol=0, atol=1e-18)
    assert (ps[2][lay["uref"]] == 0).all() and (ps[4][lay["uref"]] != 0).all()
    np.testing.assert_allclose(ps[3][lay["uref"]], ps[4][lay["uref"]], rtol=1e-15)
    for bad, msg in ((np.zeros((0, 12)), r"reference states have shape \(0, 12\): expected "
                      r"\(K, 12\) deviation states or \(K, 2, 6\) Hill states"),
                     ((xr, np.zeros((0, 6))), r"reference inputs have shape \(0, 6\): "
                      r"expected \(K, 6\)"),
                     ((xr, np.zeros(6)), r"reference inputs have shape \(6,\)")):
        with pytest.raises(mx.DimensionError, match=msg) as e:
            MPCController(PAIR, DT, horizon=2, reference=bad)
        assert e.value.field == "reference"


def test_alpha_max_of_another_shape_exact_message():
    with pytest.raises(mx.DimensionError) as e:
        MPCController(PAIR, DT, horizon=2, alpha_control=True, alpha_max=[1.0, 2.0])
    assert str(e.value) == "alpha_max has shape (2,): expected a scalar or (1,), one per link"
    assert e.value.field == "alpha_max"


def test_alpha_control_without_a_z_link_exact_message():
    eq = mx.Equilibrium(masses=[100.0, 100.0], positions=[[0.0, 0.0, 0.0], [0.0, 10.0, 0.0]],
                        links=[[0, 1]], alpha=[0.0], orbit=ORBIT)
    with pytest.raises(mx.InputError) as e:
        MPCController(eq, DT, horizon=2, alpha_control=True)
    assert str(e.value) == ("alpha_control = True: no link can move z (the formation has 1 "
                            "links and none has an out-of-plane component at the "
                            "equilibrium); use z thrust (alpha_control=False)")
