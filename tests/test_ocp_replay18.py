"""Replay's default collision and beam thresholds follow the problem's geometry.

simulate's defaults (0.1 m) refused a formation planned a few mm apart at t = 0. They
are capped now by the problem (half its ``min_distance`` / ``beam_clearance``, else
``replay.CLOSE_FRACTION`` of the closest pair / satellite-beam distance at the initial
state and the target), never by the plan itself: a plan through a collision must
still be stopped (red team, eighteenth session).
"""

import inspect

import numpy as np
import pytest

from momex_opt import InputError, Orbit, chain_equilibrium
from momex_opt.ocp import ReconfigurationProblem, replay, solve_reconfiguration
from momex_opt.ocp.replay import CLOSE_FRACTION
from momex_opt.sim import simulate

ORBIT = Orbit(radius=6800e3)
PARAMS = inspect.signature(simulate).parameters
DEFAULT = PARAMS["collision_distance"].default
BEAM_DEFAULT = PARAMS["beam_clearance"].default


@pytest.fixture(scope="module")
def mm_plan():
    # a 2 mm pair re-spaced to 4 mm, kept 1 mm apart (100x below the 0.1 m default)
    a = chain_equilibrium([1000.0, 100.0], [0.002], ORBIT)
    b = chain_equilibrium([1000.0, 100.0], [0.004], ORBIT)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1e-4
    p = ReconfigurationProblem(a, b, ORBIT.period, intervals=40, initial_deviation=dev,
                               min_distance=0.001)
    s = solve_reconfiguration(p)
    assert s.success
    return s


def test_a_mm_formation_replays_with_half_its_min_distance(mm_plan):
    r = replay(mm_plan)
    assert r.simulation.settings["collision_distance"] == 0.5 * 0.001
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
    p = ReconfigurationProblem(a, a, ORBIT.period, intervals=40, min_distance=5.0)
    r = replay(solve_reconfiguration(p))
    assert r.simulation.settings["collision_distance"] == DEFAULT == 0.1
    assert r.simulation.settings["beam_clearance"] == BEAM_DEFAULT == 0.1


def test_a_mm_chain_caps_the_beam_threshold_too():
    # three craft 2 mm apart, no bounds of its own: both thresholds 0.1 x 2 mm (the
    # closest pair; each outer craft against the beam it is not on, 2 mm from its end;
    # the middle craft is on both beams). The beam default alone refused it at t = 0
    a = chain_equilibrium([1000.0, 100.0, 1000.0], [0.002, 0.002], ORBIT)
    s = solve_reconfiguration(ReconfigurationProblem(a, a, ORBIT.period, intervals=20))
    r = replay(s)
    assert r.simulation.status.value == "completed"
    assert r.simulation.settings["collision_distance"] == pytest.approx(
        CLOSE_FRACTION * 0.002, rel=1e-9, abs=0)
    assert r.simulation.settings["beam_clearance"] == pytest.approx(
        CLOSE_FRACTION * 0.002, rel=1e-9, abs=0)


def test_a_plan_through_a_collision_is_still_stopped():
    # satellite 1 starts 10 m above satellite 0 (no min_distance): the unsolved plan
    # passes them within 8e-11 m at a node; capped by that pass, the threshold was
    # 4e-11 m and a 6 mm pass flew on as "completed" (red team)
    a = chain_equilibrium([1000.0, 100.0], [10.0], ORBIT)
    dev = np.zeros((2, 6))
    dev[1, 2] = 20.0
    p = ReconfigurationProblem(a, a, ORBIT.period, intervals=20, initial_deviation=dev)
    s = solve_reconfiguration(p, solver_options={"max_iter": 2})
    d = np.linalg.norm(s.hill[:, 0, :3] - s.hill[:, 1, :3], axis=1)
    assert d.min() < 1e-3
    for tracking in ("pd", "none"):
        r = replay(s, allow_unsolved=True, tracking=tracking)
        assert r.simulation.settings["collision_distance"] == DEFAULT
        assert r.simulation.status.value == "collision"


def test_a_start_on_a_beam_turns_the_uncapped_beam_check_off():
    # satellite 2 starts on the beam of link (0, 1) (the problem has no beam_clearance):
    # a cap of 0.1 x 0 m refused the replay "within beam_clearance = 0.0 m" (red team)
    a = chain_equilibrium([100.0] * 3, [10.0, 10.0], ORBIT)
    dev = np.zeros((3, 6))
    dev[2, 2] = (a.positions[0, 2] + a.positions[1, 2]) / 2 - a.positions[2, 2]
    p = ReconfigurationProblem(a, a, 0.25 * ORBIT.period, intervals=10,
                               initial_deviation=dev)
    s = solve_reconfiguration(p, solver_options={"max_iter": 1}, warm_start="straight")
    r = replay(s, allow_unsolved=True, j2=False)
    assert r.simulation.settings["beam_clearance"] is None
    assert r.simulation.settings["collision_distance"] == DEFAULT


def test_the_caps_take_positions_only_and_each_threshold_on_its_own():
    from momex_opt.ocp.replay import _distance_defaults
    # a 2 mm chain whose middle craft starts with 1 cm/s: distances are of positions
    # (with velocities counted the closest "distance" would be 1e-2, not 2e-3)
    # (re-spaced to 4 mm, so the start is the closer end)
    a = chain_equilibrium([1000.0, 100.0, 1000.0], [0.002, 0.002], ORBIT)
    b = chain_equilibrium([1000.0, 100.0, 1000.0], [0.004, 0.004], ORBIT)
    dev = np.zeros((3, 6))
    dev[1, 3:] = 0.01
    p = ReconfigurationProblem(a, b, ORBIT.period, intervals=20, initial_deviation=dev)
    got = _distance_defaults(p, PARAMS, {})
    assert got["collision_distance"] == pytest.approx(CLOSE_FRACTION * 0.002, rel=1e-9, abs=0)
    assert got["beam_clearance"] == pytest.approx(CLOSE_FRACTION * 0.002, rel=1e-9, abs=0)
    # a collision distance given by the caller leaves the beam cap to be computed
    got = _distance_defaults(p, PARAMS, {"collision_distance": 1e-4})
    assert "collision_distance" not in got
    assert got["beam_clearance"] == pytest.approx(CLOSE_FRACTION * 0.002, rel=1e-9, abs=0)


def test_a_lone_satellite_replays_with_the_defaults():
    from momex_opt.ocp.replay import _distance_defaults
    a = chain_equilibrium([100.0], [], ORBIT)
    p = ReconfigurationProblem(a, a, ORBIT.period, intervals=40)
    assert _distance_defaults(p, PARAMS, {}) == {}
    r = replay(solve_reconfiguration(p))
    assert r.simulation.settings["collision_distance"] == DEFAULT
