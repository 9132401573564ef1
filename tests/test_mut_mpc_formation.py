"""MPCController.setup refuses a run of another formation and names what differs
(mutation survivors of issue 13, momex_opt.mpc.controller._equilibrium_differences).

Each other formation differs from Eq. (45) in one thing by 1e-9 (relative), which still
balances Eq. (3) within its tolerance; a copy within 1e-13 is the same formation.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.constants import MU_EARTH
from momex_opt.mpc import MPCController
from momex_opt.sim import SimContext

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0


def _like(**kw):
    args = dict(masses=PAIR.masses, positions=PAIR.positions, links=PAIR.links,
                alpha=PAIR.alpha, orbit=PAIR.orbit)
    args.update(kw)
    return mx.Equilibrium(**args)


def _refusal(other):
    c = MPCController(PAIR, DT, horizon=2)
    with pytest.raises(mx.InputError) as e:
        c.setup(SimContext(equilibrium=other, n=other.n, control_period=DT))
    assert e.value.field == "equilibrium"
    head = "equilibrium: the simulated formation is not the one the MPC was built for ("
    assert str(e.value).startswith(head) and str(e.value).endswith(")")
    return str(e.value)[len(head):-1]


def test_each_difference_is_named():
    m2 = PAIR.masses * (1 + 1e-9)
    assert _refusal(_like(masses=m2)) == (f"masses {m2.tolist()} vs the MPC's "
                                          f"{PAIR.masses.tolist()}")
    p2 = PAIR.positions * (1 + 1e-9)
    assert _refusal(_like(positions=p2)) == (f"positions {p2.tolist()} vs the MPC's "
                                             f"{PAIR.positions.tolist()}")
    o2 = mx.Orbit(radius=6800e3, mu=MU_EARTH * (1 + 1e-9))
    assert _refusal(_like(orbit=o2)) == f"orbit mu {o2.mu!r} vs the MPC's {MU_EARTH!r}"
    a2 = PAIR.alpha * (1 + 1e-9)
    assert _refusal(_like(alpha=a2)) == (f"alpha {a2.tolist()} N vs the MPC's "
                                         f"{PAIR.alpha.tolist()} N")
    assert _refusal(_like(links=[[1, 0]])) == "links [[1, 0]] vs the MPC's [[0, 1]]"
    five = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT, y=10.0)
    assert _refusal(five) == "5 satellites and 4 links, the MPC's 2 and 1"
    two = _like(masses=m2, alpha=a2)
    assert _refusal(two) == (f"masses {m2.tolist()} vs the MPC's {PAIR.masses.tolist()}; "
                             f"alpha {a2.tolist()} N vs the MPC's {PAIR.alpha.tolist()} N")


def test_round_off_copies_are_the_same_formation():
    c = MPCController(PAIR, DT, horizon=2)
    same = _like(masses=PAIR.masses * (1 + 1e-13), positions=PAIR.positions * (1 - 1e-13),
                 alpha=PAIR.alpha * (1 + 1e-13),
                 orbit=mx.Orbit(radius=6800e3 * (1 + 1e-13), mu=MU_EARTH * (1 - 1e-13)))
    c.setup(SimContext(equilibrium=same, n=same.n, control_period=DT))
    # the relative test compares entry by entry: a 1e-11 change of the smallest
    # coordinate (10 m, against 100 m) is refused
    p = PAIR.positions.copy()
    p[0, 2] *= 1 + 1e-11
    p[1, 2] = -10 * p[0, 2]                          # keep the centre of mass at 0
    assert "positions" in _refusal(_like(positions=p))
