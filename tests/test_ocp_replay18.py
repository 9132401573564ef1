"""Replay of a formation planned closer than the simulator's default collision distance."""

import numpy as np
import pytest

from momex_opt import InputError, Orbit, chain_equilibrium
from momex_opt.ocp import ReconfigurationProblem, replay, solve_reconfiguration
from momex_opt.sim import simulate
import inspect

ORBIT = Orbit(radius=6800e3)
DEFAULT = inspect.signature(simulate).parameters["collision_distance"].default


@pytest.fixture(scope="module")
def mm_plan():
    # a 2 mm pair re-spaced to 4 mm, kept 1 mm apart (20x below the 0.1 m default)
    a = chain_equilibrium([1000.0, 100.0], [0.002], ORBIT)
    b = chain_equilibrium([1000.0, 100.0], [0.004], ORBIT)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1e-4
    p = ReconfigurationProblem(a, b, ORBIT.period, intervals=40, initial_deviation=dev,
                               min_distance=0.001)
    s = solve_reconfiguration(p)
    assert s.success
    return s


def test_a_mm_formation_replays_with_the_default_capped_at_half_its_closest_pass(mm_plan):
    r = replay(mm_plan)
    closest = np.linalg.norm(mm_plan.hill[:, 0, :3] - mm_plan.hill[:, 1, :3], axis=1).min()
    assert r.simulation.settings["collision_distance"] == pytest.approx(0.5 * closest,
                                                                        rel=1e-12, abs=0)
    assert r.simulation.status.value == "completed"
    # it lands within 1 % of the 4 mm spacing (measured 4.6e-6 m, on the light craft)
    assert r.terminal_position_error_m.max() < 0.01 * 0.004


def test_an_explicit_collision_distance_is_kept(mm_plan):
    with pytest.raises(InputError, match="collision_distance = 0.1 m"):
        replay(mm_plan, collision_distance=0.1)
    r = replay(mm_plan, collision_distance=None)
    assert r.simulation.settings["collision_distance"] is None


def test_a_formation_far_above_the_default_keeps_it():
    a = chain_equilibrium([1000.0, 100.0], [10.0], ORBIT)
    p = ReconfigurationProblem(a, a, ORBIT.period, intervals=40)
    s = solve_reconfiguration(p)
    r = replay(s)
    assert r.simulation.settings["collision_distance"] == DEFAULT == 0.1
