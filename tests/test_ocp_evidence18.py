"""The sign and the final hold of the exchange forces are checked in orbital units.

A manoeuvre shorter than 1/n is solved in units of its own duration (Scaling.of), and
its force unit m_ref ell / T^2 is huge: for a 1 s pair the evidence allowed 0.2 N on
``alpha_final_N`` and ``alpha_negative_N`` against a target force of 0.025 N. Both
now take m_ref ell n^2, the orbital force unit (the same for a one-orbit manoeuvre).
"""

import numpy as np
import pytest

from momex_opt import Orbit, chain_equilibrium
from momex_opt.ocp import ReconfigurationProblem, evidence, solve_reconfiguration
from momex_opt.ocp.models import Scaling

ORBIT = Orbit(radius=6800e3)


def _pair(T):
    a = chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = chain_equilibrium([1000.0, 100.0], [220.0], ORBIT, y=10.0)
    return ReconfigurationProblem(a, b, T, intervals=20, min_distance=5.0)


@pytest.mark.parametrize("T", [1.0, 60.0, ORBIT.period])
def test_the_force_tolerances_are_orbital_whatever_the_duration(T):
    p = _pair(T)
    tol = evidence.tolerances(p)
    sc = Scaling.of(p)
    orbital = evidence.RELATIVE_TOLERANCE * sc.m_ref * sc.ell * ORBIT.n ** 2
    assert tol["alpha_final_N"] == pytest.approx(orbital, rel=1e-12, abs=0)
    assert tol["alpha_negative_N"] == pytest.approx(orbital, rel=1e-12, abs=0)
    # a millionth of the target's own force, not several times it
    assert tol["alpha_final_N"] < 1e-4 * p.target.alpha.max()


def test_a_short_plan_that_drops_or_pulls_is_refused():
    p = _pair(1.0)
    s = solve_reconfiguration(p)
    assert s.success, s.message
    ev = evidence.evaluate(p, s.hill, s.alpha, s.thrust)
    assert not evidence.within(p, ev["violations"])
    # the last interval without its force (the target would not be held), and a pull of
    # 0.1 N: 0.025 N and 0.1 N were inside the old 0.2 N tolerances
    dropped = s.alpha.copy()
    dropped[-1] = 0.0
    ev = evidence.evaluate(p, s.hill, dropped, s.thrust)
    assert "alpha_final_N" in evidence.within(p, ev["violations"])
    assert ev["violations"]["alpha_final_N"] == pytest.approx(p.target.alpha.max(),
                                                             rel=1e-12, abs=0)
    pulled = s.alpha.copy()
    pulled[3] = -0.1
    ev = evidence.evaluate(p, s.hill, pulled, s.thrust)
    assert "alpha_negative_N" in evidence.within(p, ev["violations"])
