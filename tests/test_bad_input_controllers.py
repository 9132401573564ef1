"""Bad input to the simulator's controllers: an InputError naming the field, raised at
construction or at ``setup`` (before any integration), and valid input kept as given.

Each case asserts the exception type, the field, and the rule in the message (issue 8;
the mutation report of issue 13 found these paths unpinned).
"""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.sim import (CombinedController, ConstantAlpha, PDController,
                           ReconfigurationController, SimContext, StateFeedbackController)
from momex_opt.sim.controllers import as_controller

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
CTX = SimContext(equilibrium=PAIR, n=PAIR.n)


def setup(ctrl):
    return ctrl.setup(CTX)


@pytest.mark.parametrize("make, field, rule", [
    (lambda: PDController(-1e-6), "kp", r"kp = -1e-06: must be >= 0"),
    (lambda: PDController(math.nan), "kp", "kp = nan: must be finite"),
    (lambda: PDController("1e-6"), "kp", "not strings"),
    (lambda: PDController(1e-6, kd=-1.0), "kd", r"kd = -1\.0: must be >= 0"),
    (lambda: PDController(1e-6, kd=[0.0, math.inf]), "kd", r"kd\[1\] = inf: must be finite"),
    (lambda: PDController(1e-6, target=[1.0, 2.0, 3.0]), "target",
     r"target has shape \(3,\): expected 2 dimension"),
    (lambda: PDController(1e-6, target=[[0.0, 0.0, math.nan]] * 2), "target", "must be finite"),
    (lambda: StateFeedbackController(np.zeros(8)), "K", r"K has shape \(8,\): expected 2"),
    (lambda: StateFeedbackController([[math.nan]]), "K", "must be finite"),
    (lambda: StateFeedbackController(np.zeros((4, 8)), target=[0.0, 0.0, 0.0]), "target",
     "expected 2 dimension"),
    (lambda: ConstantAlpha([-0.01]), "alpha", r"alpha\[0\] = -0\.01: must be >= 0"),
    (lambda: ConstantAlpha([[0.01]]), "alpha", "expected 1 dimension"),
    (lambda: ReconfigurationController(-20.0, 0.5), "z_final", r"z_final = -20\.0: must be > 0"),
    (lambda: ReconfigurationController(20.0, 0.0), "damping", r"damping = 0\.0: must be > 0"),
    (lambda: ReconfigurationController(20.0, 0.5, t_switch=-1.0), "t_switch",
     r"t_switch = -1\.0: must be >= 0"),
    (lambda: ReconfigurationController(20.0, 0.5, link=-1), "link",
     r"link = -1: must be a link index >= 0"),
    (lambda: ReconfigurationController(20.0, 0.5, link=0.0), "link",
     r"link = 0\.0: must be a link index >= 0"),
    (lambda: CombinedController([PDController(1e-6), "pd"]), "controller[1]",
     r"controller\[1\] = 'pd': must be a Controller"),
    (lambda: as_controller("pd"), "controller",
     r"controller = 'pd': must be a Controller, a list of them, or None"),
])
def test_controller_construction_refuses(make, field, rule):
    with pytest.raises(mx.InputError, match=rule) as e:
        make()
    assert e.value.field == field


@pytest.mark.parametrize("make, field, rule", [
    (lambda: PDController([1e-6] * 3), "kp",
     r"kp has shape \(3,\): expected a scalar or shape \(2,\)"),
    (lambda: PDController(1e-6, kd=[0.0] * 3), "kd",
     r"kd has shape \(3,\): expected a scalar or shape \(2,\)"),
    (lambda: PDController(1e-6, target=np.zeros((3, 3))), "target",
     r"target has shape \(3, 3\): expected \(2, 3\)"),
    (lambda: StateFeedbackController(np.zeros((4, 6))), "K",
     r"K has shape \(4, 6\): expected \(4, 8\) for 2 satellites \(u = K x, in-plane\)"),
    (lambda: StateFeedbackController(np.zeros((4, 8)), target=np.zeros((1, 3))), "target",
     r"target has shape \(1, 3\): expected \(2, 3\)"),
    (lambda: ConstantAlpha([0.01, 0.02]), "alpha",
     r"alpha has shape \(2,\): expected \(1,\), one per link"),
    (lambda: ReconfigurationController(20.0, 0.5, link=1), "link",
     r"link = 1: the formation has 1 link\(s\)"),
    (lambda: CombinedController([PDController([1e-6] * 3)]), "kp", "expected a scalar"),
])
def test_controller_setup_refuses(make, field, rule):
    ctrl = make()
    with pytest.raises(mx.InputError, match=rule) as e:
        setup(ctrl)
    assert e.value.field == field


def test_valid_controllers_keep_their_settings():
    # what setup() stores is what was given (SI), per satellite where a scalar was given
    n2 = PAIR.n**2
    pd = setup(PDController(4.01 * n2, kd=[0.1 * PAIR.n, 0.2 * PAIR.n]))
    np.testing.assert_array_equal(pd.kp, [4.01 * n2] * 2)
    np.testing.assert_array_equal(pd.kd, [0.1 * PAIR.n, 0.2 * PAIR.n])
    np.testing.assert_array_equal(pd.target, PAIR.positions)
    tgt = PAIR.positions + 1.0
    np.testing.assert_array_equal(setup(PDController(0.0, target=tgt)).target, tgt)
    K = np.arange(32.0).reshape(4, 8) * 1e-9
    sf = setup(StateFeedbackController(K, target=tgt))
    np.testing.assert_array_equal(sf.K, K)
    np.testing.assert_array_equal(sf.target, tgt)
    np.testing.assert_array_equal(setup(ConstantAlpha()).alpha, PAIR.alpha)
    np.testing.assert_array_equal(setup(ConstantAlpha([0.02])).alpha, [0.02])
    rc = setup(ReconfigurationController(20.0, 0.5, t_switch=3.0, link=0))
    assert (rc.z_final, rc.damping, rc.t_switch, rc.link, rc.top, rc.m) == (
        20.0, 0.5, 3.0, 0, 0, 1000.0)
    # the upper satellite is found by z, whichever end of the link it is
    flipped = mx.Equilibrium(PAIR.masses[::-1], PAIR.positions[::-1], [[0, 1]], PAIR.alpha,
                             ORBIT)
    rc2 = ReconfigurationController(20.0, 0.5).setup(SimContext(equilibrium=flipped,
                                                                n=flipped.n))
    assert (rc2.top, rc2.m) == (1, 1000.0)


def test_commands_follow_their_laws():
    # Eq. (28) with the sign of Eq. (29); Eq. (39) after t_switch; thrusts add, last alpha wins
    n = PAIR.n
    hill = np.zeros((2, 6))
    hill[:, :3] = PAIR.positions
    hill[0, 0] += 0.3
    hill[1, 1] -= 0.2
    hill[0, 3], hill[1, 4], hill[0, 5] = 1e-3, -2e-3, 5e-4
    kp, kd = 5 * n**2, 0.3 * n
    u = setup(PDController(kp, kd)).command(0.0, hill).thrust
    # the displacements are differences of positions ~10-100 m: rounded at ~eps 100 / 0.2
    np.testing.assert_allclose(u, [[-kp * 0.3 - kd * 1e-3, 0.0, 0.0],
                                   [0.0, kp * 0.2 + kd * 2e-3, 0.0]], rtol=1e-12, atol=0)
    rc = setup(ReconfigurationController(20.0, 0.5, t_switch=10.0))
    np.testing.assert_array_equal(rc.command(9.9, hill).alpha, PAIR.alpha)
    a = rc.command(10.0, hill).alpha
    assert a[0] == pytest.approx(-2 * 1000.0 * n * 0.5 * 5e-4 + 1000.0 * n**2 * 20.0,
                                 rel=1e-15)
    both = setup(CombinedController([PDController(kp), PDController(kp),
                                     ConstantAlpha([0.5]), ConstantAlpha([0.7])]))
    cmd = both.command(0.0, hill)
    np.testing.assert_allclose(cmd.thrust, 2 * setup(PDController(kp)).command(0.0, hill).thrust,
                               rtol=1e-15)
    np.testing.assert_array_equal(cmd.alpha, [0.7])
    none = setup(CombinedController([]))
    c0 = none.command(0.0, hill)
    assert c0.thrust is None and c0.alpha is None
    assert isinstance(as_controller(None), CombinedController)
    assert isinstance(as_controller([PDController(kp)]), CombinedController)
    pd = PDController(kp)
    assert as_controller(pd) is pd
