"""Simulator controllers: what setup binds and the PD law off a non-zero target x
(mutation survivors of issue 13, sim.controllers)."""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.sim import (CombinedController, ConstantAlpha, Controller, PDController,
                           SimContext, StateFeedbackController)

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
CTX = SimContext(equilibrium=PAIR, n=PAIR.n, t0=5.0, control_period=10.0)


@pytest.mark.parametrize("make", [
    lambda: PDController(1e-6, kd=1e-3),
    lambda: StateFeedbackController(np.zeros((4, 8))),
    lambda: ConstantAlpha(),
    lambda: CombinedController([PDController(1e-6), ConstantAlpha()]),
], ids=["pd", "state_feedback", "constant_alpha", "combined"])
def test_setup_binds_the_context_and_returns_the_controller(make):
    # Controller.setup's contract: bind to the simulated system (self.context), return self
    c = make()
    assert c.setup(CTX) is c
    assert c.context is CTX
    assert c.context.t0 == 5.0 and c.context.control_period == 10.0
    if isinstance(c, CombinedController):
        assert all(sub.context is CTX for sub in c.controllers)
    assert isinstance(c, Controller)


def test_pd_law_about_a_target_off_the_radial_origin():
    # Eq. (28): u_x = -kp (x - x_target) - kd x', u_y = -kp (y - y_target) - kd y', u_z = 0.
    # A target with x != 0 (a user's choice) separates x - x_t from x + x_t.
    kp, kd = 2e-6, 3e-3
    target = np.array([[0.5, 12.0, 10.0], [-0.25, 8.0, -100.0]])
    c = PDController(kp, kd=kd, target=target).setup(CTX)
    hill = np.array([[1.5, 11.0, 10.0, 0.01, -0.02, 0.0],
                     [0.0, 8.5, -100.0, 0.0, 0.03, 0.0]])
    u = c.command(0.0, hill).thrust
    want = np.array([[-kp * (1.5 - 0.5) - kd * 0.01, -kp * (11.0 - 12.0) - kd * -0.02, 0.0],
                     [-kp * (0.0 + 0.25) - kd * 0.0, -kp * (8.5 - 8.0) - kd * 0.03, 0.0]])
    np.testing.assert_allclose(u, want, rtol=1e-15, atol=0)
