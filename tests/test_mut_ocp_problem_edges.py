"""ReconfigurationProblem's bounds on their exact boundary (mutation survivors of
issue 13, momex_opt.ocp.problem): the rule says each interval is *at least* 1e-9 / n,
so a duration whose n * duration is exactly 1e-9 K is accepted and the nearest float
below it whose product falls short is refused; alpha_max may sit exactly 1e-12 (relative)
below the target force.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem as RP

ORB = mx.Orbit(6800e3)
PAIR = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)


def _exact(K):
    """A duration d with d * n == 1e-9 * K in floating point, or None."""
    d = 1e-9 * K / PAIR.n
    for c in (d, np.nextafter(d, 0.0), np.nextafter(d, 1.0)):
        if c * PAIR.n == 1e-9 * K:
            return float(c)
    return None


@pytest.mark.parametrize("K", [1, 4, 10])
def test_each_interval_exactly_1e_9_over_n_is_accepted(K):
    d = _exact(K)
    assert d is not None
    assert RP(PAIR, PAIR, d, intervals=K).dt == d / K
    below = d
    while below * PAIR.n >= 1e-9 * K:                # the first float whose product is below
        below = float(np.nextafter(below, 0.0))
    assert below > d * (1 - 1e-15)
    with pytest.raises(InputError) as e:
        RP(PAIR, PAIR, below, intervals=K)
    assert e.value.field == "duration" and "too short" in str(e.value)


def test_alpha_max_on_the_relative_margin_is_accepted():
    # alpha_max may sit 1e-12 (relative) below the target force, no further
    three = mx.chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [10.0, -50.0, -500.0],
                                                ORB)
    edge = three.alpha * (1 - 1e-12)
    p = RP(three, three, ORB.period, alpha_max=edge)
    np.testing.assert_array_equal(p.alpha_max, edge)
    under = np.nextafter(edge, 0.0)
    with pytest.raises(InputError) as e:
        RP(three, three, ORB.period, alpha_max=under)
    assert e.value.field == "alpha_max" and str(e.value).startswith("alpha_max[0] = ")


def test_the_first_link_below_the_margin_is_named_not_one_on_it():
    three = mx.chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [10.0, -50.0, -500.0],
                                                ORB)
    edge = three.alpha * (1 - 1e-12)
    amax = [edge[0], three.alpha[1] * 0.5]          # link 0 on the margin, link 1 below
    with pytest.raises(InputError) as e:
        RP(three, three, ORB.period, alpha_max=amax)
    assert str(e.value).startswith(f"alpha_max[1] = {amax[1]:.6g} N is below the "
                                   f"{three.alpha[1]:.6g} N that link (1, 2) needs")


def test_satellites_exactly_1e_6_length_scales_apart_count_as_on_top():
    # "on top of each other" is d <= 1e-6 x the length scale (100 m here): satellite 0
    # moved onto the radial line through satellite 1, exactly that far from it
    assert PAIR.length_scale == 100.0
    tol = 1e-6 * 100.0
    dev = np.zeros((2, 6))
    dev[0, 2] = -110.0                               # z = 10 - 110 = -100 m exactly
    dev[0, 0] = tol
    assert np.linalg.norm(PAIR.positions[0] + dev[0, :3] - PAIR.positions[1]) == tol
    with pytest.raises(InputError) as e:
        RP(PAIR, PAIR, ORB.period, initial_deviation=dev)
    assert e.value.field == "initial_deviation" and "on top of each other" in str(e.value)
    dev[0, 0] = float(np.nextafter(tol, 1.0))
    RP(PAIR, PAIR, ORB.period, initial_deviation=dev)
