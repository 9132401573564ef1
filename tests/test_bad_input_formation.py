"""Bad input to formations and orbits: never coerced, never outside the Hill model.

Each case asserts the exception type, the field it names, and the rule in the message
(issue 8, "Bad input across the API and CLI").
"""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import momex_opt as mx
from momex_opt.formation import HILL_EXTENT_LIMIT

ROOT = Path(__file__).resolve().parents[1]
EQ45 = str(ROOT / "problems" / "eq45_two_craft.toml")
ORBIT = mx.Orbit(radius=6800e3)


# ---------- coercions
@pytest.mark.parametrize("bad, rule", [
    ([True, True], "not booleans"),
    (np.array([True, False]), "not booleans"),
    (["1000", "100"], "not strings"),
    ([1000.0, "100"], "not strings"),
    ([1000 + 0j, 100], "not complex"),
    (np.array([1000.0, 100.0], dtype=complex), "not complex"),
])
def test_masses_are_never_coerced(bad, rule):
    with pytest.raises(mx.InputError, match=rule) as e:
        mx.chain_equilibrium(bad, [110.0], ORBIT)
    assert e.value.field == "masses"


@pytest.mark.parametrize("bad, rule", [("6.8e6", "not strings"), (True, "not a boolean"),
                                       (np.complex128(6.8e6), "not complex")])
def test_scalars_are_never_coerced(bad, rule):
    with pytest.raises(mx.InputError, match=rule) as e:
        mx.Orbit(radius=bad)
    assert e.value.field == "radius"

# ---------- formation physics
def test_hill_extent_limit_both_sides():
    # a chain whose top satellite sits just inside / just outside the documented
    # validity bound of the Hill model (HILL_EXTENT_LIMIT x orbit radius)
    limit = HILL_EXTENT_LIMIT * ORBIT.radius
    # equal masses: z1 = d/2, so a separation of 2 x limit puts both ends at the limit
    inside = mx.chain_equilibrium([1.0, 1.0], [2 * limit * (1 - 1e-9)], ORBIT)
    assert np.abs(inside.positions).max() < limit
    with pytest.raises(mx.InputError, match=r"positions\[0\] is .* from the reference: "
                       r"beyond 0\.05 x the orbit radius") as e:
        mx.chain_equilibrium([1.0, 1.0], [2 * limit * (1 + 1e-9)], ORBIT)
    assert e.value.field == "positions"
    # the case: a 1e7 m chain in a 6.8e6 m orbit
    with pytest.raises(mx.InputError, match="linearized Hill model"):
        mx.chain_equilibrium([1000.0, 100.0], [1e7], ORBIT)


def test_coincident_linked_satellites_refused():
    # before: the Eq. (3) residual was NaN (0/0 beam direction) and NaN > tol is False
    with pytest.raises(mx.InputError, match=r"links\[0\] = \(0, 1\): the two satellites "
                       r"coincide") as e:
        mx.Equilibrium(masses=[1.0, 1.0], positions=[[0, 0, 0], [0, 0, 0]], links=[[0, 1]],
                       alpha=[0.0], orbit=ORBIT)
    assert e.value.field == "links"

# ---------- property
BAD_VALUES = st.sampled_from([math.nan, math.inf, -math.inf, "1", None, True, [1.0, 2.0],
                              1 + 2j, {}, -1.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(which=st.sampled_from(["masses", "separations", "radius", "y", "dt", "kp"]),
       bad=BAD_VALUES)
def test_random_bad_arguments_raise_input_error(which, bad):
    # every argument, replaced by a non-finite, wrongly typed or out-of-range value,
    # either still gives a valid object (a value that happens to be allowed, e.g. y = 0)
    # or raises InputError naming that field -- never another exception, never a hang
    args = dict(masses=[1000.0, 100.0], separations=[110.0], radius=6800e3, y=10.0,
                dt=60.0, kp=5e-6)
    args[which] = bad
    try:
        orbit = mx.Orbit(radius=args["radius"])
        eq = mx.chain_equilibrium(args["masses"], args["separations"], orbit, y=args["y"])
        sysd = mx.discretize(mx.inplane_model(eq, kp=args["kp"]), args["dt"])
    except mx.InputError as e:
        assert e.field is not None and e.field.split("[")[0] in (which, "positions")
        return
    assert np.all(np.isfinite(sysd.A))


# ---------- overflow and underflow
@pytest.mark.parametrize("value", [2**1100, 10**5000], ids=["2**1100", "10**5000"])
def test_huge_integers_are_an_input_error(value):
    # float(2**1100) raises OverflowError; repr(10**5000) raises ValueError (int digit limit)
    with pytest.raises(mx.InputError, match=r"radius = <an integer of \d+ bits>: too large") as e:
        mx.Orbit(radius=value)
    assert e.value.field == "radius"


def test_mean_motion_range_both_sides():
    from momex_opt.orbit import MEAN_MOTION_RANGE
    lo = MEAN_MOTION_RANGE[0]
    mu = 1.32712440018e20             # the Sun's GM, m^3/s^2: heliocentric orbits are fine
    r_lo = (mu / lo**2) ** (1 / 3)    # n = lo exactly here (Kepler's third law)
    assert mx.Orbit(radius=0.999 * r_lo, mu=mu).n > lo
    with pytest.raises(mx.InputError, match=r"mean motion .* is outside \[1e-12, 1\] rad/s") as e:
        mx.Orbit(radius=1.001 * r_lo, mu=mu)
    assert e.value.field == "radius"
    with pytest.raises(mx.InputError, match="is outside"):
        mx.Orbit(radius=6800e3, mu=5e-324)
    with pytest.raises(mx.InputError, match="is outside"):
        mx.Orbit(radius=1e300)


def test_mean_motion_of_an_orbit_whose_cube_overflows():
    # in range (n = 1e-4.5 rad/s) although radius**3 is not a float: the constructor
    # accepted it and .n raised OverflowError (sixteenth-session red team)
    o = mx.Orbit(radius=1e103, mu=1e300)
    assert o.n == pytest.approx(10.0 ** -4.5, rel=1e-14, abs=0)
    assert o.period == pytest.approx(2 * np.pi * 10.0 ** 4.5, rel=1e-14, abs=0)
    assert o.exchange_rate == pytest.approx(1e-9, rel=1e-14, abs=0)


def test_subnormal_masses_refused():
    # a 1e-320 kg pair: alpha = m n^2 z underflows to 0 and the pair loses its n^2 tilt
    # mode, so critical_gain would say 3 n^2 instead of 4 n^2 (Eq. 32) -- refused instead
    with pytest.raises(mx.InputError, match=r"masses\[0\] = 1e-320 kg: its force scale") as e:
        mx.chain_equilibrium([1e-320, 1e-320], [10.0], ORBIT)
    assert e.value.field == "masses"
    light = mx.chain_equilibrium([1e-3, 1e-3], [10.0], ORBIT)    # a gram-scale pair is fine
    assert mx.critical_gain(light) == pytest.approx(4 * ORBIT.n**2, rel=1e-12)
