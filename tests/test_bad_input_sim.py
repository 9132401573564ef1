"""Bad input to the simulator.

Each case asserts the exception type, the field it names, and the rule in the message
(issue 8, "Bad input across the API and CLI").
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.formation import HILL_EXTENT_LIMIT

ORBIT = mx.Orbit(radius=6800e3)


def test_simulate_j2_must_be_boolean():
    eq = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT)
    with pytest.raises(mx.InputError, match=r"j2 = 'no': must be True or False") as e:
        mx.simulate(eq, orbits=0.1, j2="no")
    assert e.value.field == "j2"


def test_simulate_start_outside_hill_validity():
    # the case: a perturbation that starts a satellite 580 km below the
    # reference (underground from a 6800 km orbit), 8.5 % of the radius > the 5 % limit
    eq = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT)
    pert = np.zeros((2, 6))
    pert[1, 0] = -580e3
    with pytest.raises(mx.InputError, match=r"perturbation\[1\] is .* beyond 0\.05 x the "
                       r"orbit radius") as e:
        mx.simulate(eq, orbits=0.1, perturbation=pert)
    assert e.value.field == "perturbation"


def test_simulate_stops_when_the_formation_leaves_hill_validity():
    # an unlinked satellite kicked radially at 8 % of orbital speed: by Clohessy-Wiltshire
    # its radial excursion reaches v / n = 0.08 R within a quarter orbit, past the 0.05 R
    # limit, so the run must stop there instead of reporting success
    eq = mx.Equilibrium(masses=[100.0], positions=[[0.0, 0.0, 0.0]],
                        links=np.zeros((0, 2), int), alpha=[], orbit=ORBIT)
    pert = np.zeros((1, 6))
    pert[0, 3] = 0.08 * ORBIT.n * ORBIT.radius
    r = mx.simulate(eq, orbits=0.5, perturbation=pert, j2=False)
    assert not r.success and r.status is mx.SimStatus.HILL_LIMIT
    # stopped at the limit, within the event location tolerance of the solver
    dist = np.linalg.norm(r.hill[-1, 0, :3])
    assert dist == pytest.approx(HILL_EXTENT_LIMIT * ORBIT.radius, rel=1e-6)
    assert "outside the Hill model's validity" in r.message


@pytest.mark.parametrize("kw, field, rule", [
    (dict(orbits=1e308), "orbits", "longer than MAX_ORBITS"),
    (dict(orbits=0.05, samples_per_orbit=1e308), "samples_per_orbit", "more than MAX_SAMPLES"),
    (dict(orbits=0.05, control_period=1e-308), "control_period", "more than MAX_STEPS"),
    (dict(orbits=0.05, max_step=1e-308), "max_step", "more than MAX_STEPS"),
    (dict(orbits=0.05, max_alpha=[[1.0]]), "max_alpha", r"expected a scalar or \(1,\)"),
    (dict(orbits=0.05, rtol=1e308), "rtol", r"must be in \[1e-14, 0\.01\]"),
    (dict(orbits=0.05, atol=5e-324), "atol", "stalls the step size"),
])
def test_simulate_limits_keep_runs_finite(kw, field, rule):
    # each of these ran for ever, overflowed or silently meant nothing before
    eq = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT)
    with pytest.raises(mx.InputError, match=rule) as e:
        mx.simulate(eq, **kw)
    assert e.value.field == field
