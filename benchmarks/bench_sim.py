"""Benchmarks of the nonlinear simulator (issue 3, benchmarks item).

Rows
----
* ``eq45_j2_30orbits``: wall time and right-hand-side evaluations of 30 orbits of the
  Eq. (45) case with J2 (PD K_p = 4.01 n^2, default tolerances and events).
* ``one_orbit_N{25,100,1000}``: one orbit of a formation of five-craft chains (N = 25
  is the Fig. 3 formation: five chains of five 1000 kg craft, 50 m apart) under PD
  control, events off; wall time of :func:`momex_opt.sim.simulate`, and the cost of
  one right-hand-side evaluation for the vectorized kernel versus the per-satellite
  Python loop (``dynamics.encke_rhs`` vs ``dynamics.encke_rhs_loop``, same state).

Run: ``python benchmarks/bench_sim.py`` (prints a table); ``rows()`` returns dicts.
"""

import time

import numpy as np

from momex_opt import Orbit, chain_equilibrium, combine_equilibria, critical_gain
from momex_opt.constants import J2_EARTH, MU_EARTH, R_EARTH
from momex_opt.sim import PDController, dynamics, simulate
from momex_opt.section5 import eq45_case


def chains_formation(nchains, orbit, spacing=50.0, y_step=20.0):
    """``nchains`` five-craft chains (1000 kg, ``spacing`` m apart) along-track."""
    ys = (np.arange(nchains) - (nchains - 1) / 2) * y_step
    return combine_equilibria([chain_equilibrium([1000.0] * 5, [spacing] * 4, orbit, y=y)
                               for y in ys])


def _time_rhs(fun, args, y, min_time=0.2):
    k, t0 = 0, time.perf_counter()
    while True:
        fun(0.0, y, *args)
        k += 1
        el = time.perf_counter() - t0
        if el > min_time and k >= 3:
            return el / k


def rows():
    orbit = Orbit(radius=6800e3)
    out = []
    eq, pert = eq45_case(orbit)
    r = simulate(eq, orbits=30, controller=PDController(4.01 * eq.n**2), j2=True,
                 perturbation=pert)
    out.append({"name": "eq45_j2_30orbits", "N": 2, "wall_s": round(r.solve_time, 3),
                "nfev": r.nfev, "us_per_rhs": round(1e6 * r.solve_time / r.nfev, 1),
                "loop_us_per_rhs": None, "speedup": None})
    rng = np.random.default_rng(0)
    for nchains in (5, 20, 200):
        eq = chains_formation(nchains, orbit)
        N = eq.nsats
        kp = 1.2 * critical_gain(eq)
        pert = np.zeros((N, 6))
        pert[:, :3] = rng.normal(size=(N, 3)) * 0.01
        r = simulate(eq, orbits=1, controller=PDController(kp), j2=True, perturbation=pert,
                     collision_distance=None, beam_clearance=None, rtol=1e-9,
                     samples_per_orbit=10)
        y = np.concatenate([[6.8e6, 0, 0, 0, 7.6e3, 0], eq.positions.ravel(),
                            np.zeros(3 * N), np.zeros(N)])
        args = (np.array(eq.masses), np.array(eq.links), np.array(eq.alpha),
                rng.normal(size=(N, 3)) * 1e-6, MU_EARTH, J2_EARTH, R_EARTH)
        tv = _time_rhs(dynamics.encke_rhs, args, y)
        tl = _time_rhs(dynamics.encke_rhs_loop, args, y)
        out.append({"name": f"one_orbit_N{N}", "N": N, "wall_s": round(r.solve_time, 3),
                    "nfev": r.nfev, "us_per_rhs": round(1e6 * tv, 1),
                    "loop_us_per_rhs": round(1e6 * tl, 1), "speedup": round(tl / tv, 1)})
    return out


def main():
    rs = rows()
    keys = list(rs[0])
    print("  ".join(f"{k:>18}" for k in keys))
    for r in rs:
        print("  ".join(f"{str(r[k]):>18}" for k in keys))


if __name__ == "__main__":
    main()
