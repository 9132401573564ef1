"""Benchmarks of the nonlinear simulator: the current :func:`~momex_opt.sim.simulate`
against the simulator as it was before the sim-kernel branch, in the same run.

Rows (every one runs both simulators on the same case)
------------------------------------------------------
* ``eq45_j2_30orbits``: 30 orbits of the Eq. (45)-(46) case with J2 (PD K_p = 4.01 n^2,
  default tolerances rtol = 1e-10, atol = 1e-8, DOP853, events on). Agreement: the
  final relative position ``r_1 - r_2`` (Hill frame) of the new run against the old
  one and against a new run at rtol = 1e-12, atol = 1e-10 (``*_final_m``), and the
  largest difference of any satellite position over the run (``*_max_m``).
* ``held60s_10orbits``: the same case under sample-and-hold, controller every 60 s
  for 10 orbits (the MPC use case); ``ms_per_segment`` is wall time per held segment.
* ``one_orbit_N{25,100,1000}``: one orbit of formations of five-craft chains (N = 25
  is the Fig. 3 formation: five chains of five 1000 kg craft, 50 m apart) under PD
  control, events off, rtol = 1e-9. The ``rhs_*_us`` columns time one right-hand
  side evaluation at the same state: ``dynamics.encke_rhs`` (the reference
  definition), ``dynamics.EnckeKernel.rhs`` (what ``simulate`` integrates), and the
  per-satellite loop ``dynamics.encke_rhs_loop``.

Wall times are ``SimulationResult.solve_time`` (controller setup, integration and
output sampling; not input validation). Run: ``python -m benchmarks.run sim``, or
``python benchmarks/bench_sim.py``; ``rows()`` returns the dicts.
"""

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from momex_opt import Orbit, chain_equilibrium, combine_equilibria, critical_gain
from momex_opt._validate import real_scalar
from momex_opt.constants import J2_EARTH, MU_EARTH, R_EARTH
from momex_opt.exceptions import DimensionError, InputError, SolveFailed
from momex_opt.progress import progress
from momex_opt.sim import PDController, dynamics, simulate
from momex_opt.sim.controllers import SimContext, as_controller
from momex_opt.sim.frames import reference_initial_state
from momex_opt.section5 import eq45_case
from momex_opt.sim.simulate import (DEFAULT_INCLINATION, G0, SimStatus, SimulationResult,
                                    _beam_pairs, _pair_index, min_beam_distance,
                                    min_pair_distance)

COLUMNS = ("name", "N", "segments", "old_s", "new_s", "speedup", "old_nfev", "new_nfev",
           "old_ms_per_segment", "new_ms_per_segment", "new_vs_old_final_m",
           "new_vs_tight_final_m", "old_vs_tight_final_m", "new_vs_old_max_m",
           "rhs_ref_us", "rhs_kernel_us", "rhs_loop_us")


def chains_formation(nchains, orbit, spacing=50.0, y_step=20.0):
    """``nchains`` five-craft chains (1000 kg, ``spacing`` m apart) along-track."""
    ys = (np.arange(nchains) - (nchains - 1) / 2) * y_step
    return combine_equilibria([chain_equilibrium([1000.0] * 5, [spacing] * 4, orbit, y=y)
                               for y in ys])


def _time_call(fun, min_time=0.2):
    """Mean wall time of ``fun()``, s, over at least ``min_time`` s and 3 calls."""
    k, t0 = 0, time.perf_counter()
    while True:
        fun()
        k += 1
        el = time.perf_counter() - t0
        if el > min_time and k >= 3:
            return el / k


def _final_rel(r):
    return r.hill[-1, 0, :3] - r.hill[-1, 1, :3]


def _row(name, eq, old, new, segments=1):
    row = dict.fromkeys(COLUMNS)
    row.update(name=name, N=eq.nsats, segments=segments, old_s=round(old.solve_time, 3),
               new_s=round(new.solve_time, 3), speedup=round(old.solve_time / new.solve_time, 1),
               old_nfev=old.nfev, new_nfev=new.nfev,
               new_vs_old_max_m=float(f"{np.abs(new.hill[:, :, :3] - old.hill[:, :, :3]).max():.2e}"))
    if segments > 1:
        row.update(old_ms_per_segment=round(1e3 * old.solve_time / segments, 3),
                   new_ms_per_segment=round(1e3 * new.solve_time / segments, 3))
    return row


def _check_same_grid(old, new):
    if old.t.shape != new.t.shape or old.status is not new.status:
        raise RuntimeError(f"old and new runs differ in output grid or status: "
                           f"{old.t.shape} {old.status} vs {new.t.shape} {new.status}")


def rows():
    orbit = Orbit(radius=6800e3)
    out = []
    # 30 orbits, Eq. (45)-(46), J2, continuous PD, default tolerances and events
    eq, pert = eq45_case(orbit)
    kw = dict(orbits=30, controller=PDController(4.01 * eq.n**2), j2=True, perturbation=pert)
    old = _simulate_reference(eq, **kw)
    new = simulate(eq, **kw)
    tight = simulate(eq, rtol=1e-12, atol=1e-10, **kw)
    _check_same_grid(old, new)
    row = _row("eq45_j2_30orbits", eq, old, new)
    fmt = lambda a, b: float(f"{np.linalg.norm(_final_rel(a) - _final_rel(b)):.2e}")
    row.update(new_vs_old_final_m=fmt(new, old), new_vs_tight_final_m=fmt(new, tight),
               old_vs_tight_final_m=fmt(old, tight))
    out.append(row)
    # sample-and-hold every 60 s for 10 orbits
    kw = dict(orbits=10, controller=PDController(4.01 * eq.n**2), j2=True, perturbation=pert,
              control_period=60.0)
    old = _simulate_reference(eq, **kw)
    new = simulate(eq, **kw)
    _check_same_grid(old, new)
    row = _row("held60s_10orbits", eq, old, new,
               segments=int(math.ceil(10 * orbit.period / 60.0)))
    row.update(new_vs_old_final_m=fmt(new, old))
    out.append(row)
    # one orbit of N = 25, 100, 1000
    rng = np.random.default_rng(0)
    for nchains in progress((5, 20, 200), desc="sim: N", unit="size"):
        eq = chains_formation(nchains, orbit)
        N = eq.nsats
        pert = np.zeros((N, 6))
        pert[:, :3] = rng.normal(size=(N, 3)) * 0.01
        kw = dict(orbits=1, controller=PDController(1.2 * critical_gain(eq)), j2=True,
                  perturbation=pert, collision_distance=None, beam_clearance=None, rtol=1e-9,
                  samples_per_orbit=10)
        old = _simulate_reference(eq, **kw)
        new = simulate(eq, **kw)
        _check_same_grid(old, new)
        row = _row(f"one_orbit_N{N}", eq, old, new)
        y = np.concatenate([[6.8e6, 0, 0, 0, 7.6e3, 0], eq.positions.ravel(),
                            np.zeros(3 * N), np.zeros(N)])
        masses, links, alpha = np.array(eq.masses), np.array(eq.links), np.array(eq.alpha)
        thrust = rng.normal(size=(N, 3)) * 1e-6
        args = (masses, links, alpha, thrust, MU_EARTH, J2_EARTH, R_EARTH)
        kernel = dynamics.EnckeKernel(masses, links, MU_EARTH, J2_EARTH, R_EARTH)
        row.update(
            rhs_ref_us=round(1e6 * _time_call(lambda: dynamics.encke_rhs(0.0, y, *args)), 1),
            rhs_kernel_us=round(1e6 * _time_call(lambda: kernel.rhs(0.0, y, alpha, thrust)), 1),
            rhs_loop_us=round(1e6 * _time_call(lambda: dynamics.encke_rhs_loop(0.0, y, *args)),
                              1))
        out.append(row)
    return out


def main():
    rs = rows()
    cells = [[str(r[k]) for k in COLUMNS] for r in rs]
    widths = [max(len(k), *(len(c[i]) for c in cells)) for i, k in enumerate(COLUMNS)]
    for line in [list(COLUMNS)] + cells:
        print("  ".join(v.rjust(w) for v, w in zip(line, widths)))


# ------------------------------------------------------------------ the old simulator
# Verbatim copy of the integration path of momex_opt.sim.simulate before the
# sim-kernel branch (commit e7bf0f4): its own right-hand side closures around the
# dynamics helpers, one solve_ivp call (or one per held segment). Kept here, not in
# the package, so that every run of this benchmark compares against it live.
# Input validation is reduced to what the benchmark cases need.
def _simulate_reference(equilibrium, orbits, controller=None, j2=True, perturbation=None,
                        inclination=DEFAULT_INCLINATION, raan=0.0, reference_start="j2_mean",
                        control_period=None, max_thrust=None, max_alpha=None, isp=None,
                        samples_per_orbit=100, t_eval=None, rtol=1e-10, atol=1e-8,
                        method="DOP853", collision_distance=0.1, beam_clearance=0.1,
                        max_step=None, check=False):
    """The simulator as it was before this branch (same keywords as ``simulate``)."""
    T = orbits * equilibrium.orbit.period
    pert = (np.zeros((equilibrium.nsats, 6)) if perturbation is None
            else np.asarray(perturbation, dtype=float))
    eq = equilibrium
    N, L = eq.nsats, eq.nlinks
    n = eq.n
    masses = np.array(eq.masses)
    links = np.array(eq.links)
    if max_alpha is not None and max_alpha.ndim == 1 and max_alpha.shape != (L,):
        raise DimensionError(f"max_alpha has shape {max_alpha.shape}: expected a scalar or "
                             f"({L},)", field="max_alpha")
    mu, re = MU_EARTH, R_EARTH
    j2c = J2_EARTH if j2 else 0.0
    ctrl = as_controller(controller)
    ctrl.setup(SimContext(equilibrium=eq, n=n, t0=0.0))

    if t_eval is None:
        nout = max(2, int(math.ceil(samples_per_orbit * T / eq.orbit.period)) + 1)
        t_eval = np.linspace(0.0, T, nout)
    # (validation of a given t_eval dropped: the benchmark passes none)

    # initial state
    ref0 = reference_initial_state(eq.orbit.radius, inclination, raan, reference_start,
                                   j2=j2)
    hill0 = np.zeros((N, 6))
    hill0[:, :3] = eq.positions
    hill0 += pert
    R0, V0 = ref0[:3], ref0[3:]
    C0, om0 = dynamics.hill_basis(R0, V0, dynamics.gravity(R0, mu, j2c, re))
    d0, w0 = dynamics.hill_to_relative(hill0, C0, om0)
    y0 = np.concatenate([ref0, d0.ravel(), w0.ravel(), np.zeros(N)])

    pairs = _pair_index(N) if (collision_distance is not None and N > 1) else None
    kl = _beam_pairs(links, N) if (beam_clearance is not None and L > 0) else None
    if kl is not None and kl[0].size == 0:
        kl = None
    if pairs is not None and min_pair_distance(hill0[:, :3], pairs) <= collision_distance:
        raise InputError(f"two satellites start closer than collision_distance = "
                         f"{collision_distance} m", field="perturbation")
    if kl is not None and min_beam_distance(hill0[:, :3], links, kl) <= beam_clearance:
        raise InputError(f"a satellite starts within beam_clearance = {beam_clearance} m of "
                         f"another pair's beam", field="perturbation")

    ia, ib = 6, 6 + 3 * N

    def hill_of(y):
        R, V = y[0:3], y[3:6]
        A = dynamics.gravity(R, mu, j2c, re)
        C, om = dynamics.hill_basis(R, V, A)
        d = y[ia:ib].reshape(N, 3)
        w = y[ib:ib + 3 * N].reshape(N, 3)
        return dynamics.relative_to_hill(d, w, C, om), A, C, d, w

    def finalize(cmd):
        thrust = np.zeros((N, 3)) if cmd.thrust is None else np.asarray(cmd.thrust, float)
        alpha = np.array(eq.alpha) if cmd.alpha is None else np.asarray(cmd.alpha, float)
        if thrust.shape != (N, 3):
            raise DimensionError(f"controller thrust has shape {thrust.shape}: expected "
                                 f"({N}, 3)", field="controller")
        if alpha.shape != (L,):
            raise DimensionError(f"controller alpha has shape {alpha.shape}: expected "
                                 f"({L},)", field="controller")
        alpha = np.maximum(alpha, 0.0)
        if max_alpha is not None:
            alpha = np.minimum(alpha, max_alpha)
        if max_thrust is not None:
            mag = np.sqrt(np.sum(thrust * thrust, axis=1))
            over = mag > max_thrust
            if over.any():
                thrust = thrust.copy()
                thrust[over] *= (max_thrust / mag[over])[:, None]
        return thrust, alpha

    def forces_rhs(y, A, C, d, w, thrust, alpha):
        acc = dynamics.differential_gravity(y[0:3], d, mu, j2c, re)
        acc += dynamics.link_forces(d, links, alpha) / masses[:, None]
        acc += thrust @ C
        out = np.empty_like(y)
        out[0:3] = y[3:6]
        out[3:6] = A
        out[ia:ib] = w.ravel()
        out[ib:ib + 3 * N] = acc.ravel()
        out[ib + 3 * N:] = np.sqrt(np.sum(thrust * thrust, axis=1))
        return out

    def rhs_continuous(t, y):
        hill, A, C, d, w = hill_of(y)
        thrust, alpha = finalize(ctrl.command(t, hill))
        return forces_rhs(y, A, C, d, w, thrust, alpha)

    def rhs_held(t, y, thrust, alpha):
        R, V = y[0:3], y[3:6]
        A = dynamics.gravity(R, mu, j2c, re)
        C, _ = dynamics.hill_basis(R, V, A)
        d = y[ia:ib].reshape(N, 3)
        w = y[ib:ib + 3 * N].reshape(N, 3)
        return forces_rhs(y, A, C, d, w, thrust, alpha)

    events = []
    names = []
    if pairs is not None:
        def ev_collision(t, y, *args):
            return min_pair_distance(y[ia:ib].reshape(N, 3), pairs) - collision_distance
        ev_collision.terminal = True
        events.append(ev_collision)
        names.append("collision")
    if kl is not None:
        def ev_beam(t, y, *args):
            return min_beam_distance(y[ia:ib].reshape(N, 3), links, kl) - beam_clearance
        ev_beam.terminal = True
        events.append(ev_beam)
        names.append("beam_crossing")

    if max_step is None:
        max_step = eq.orbit.period / 50 if events else np.inf
    else:
        max_step = real_scalar("max_step", max_step, positive=True)
    ref_scale_r = eq.orbit.radius
    atol_vec = np.concatenate([np.full(3, rtol * ref_scale_r), np.full(3, rtol * ref_scale_r * n),
                               np.full(3 * N, atol), np.full(3 * N, atol * n),
                               np.full(N, atol * n)])
    opts = dict(method=method, rtol=rtol, atol=atol_vec, max_step=max_step)

    t_start = time.perf_counter()
    ts, ys, thr_out, alp_out = [], [], [], []
    nfev = 0
    status, message = SimStatus.COMPLETED, "The solver successfully reached the end of the integration interval."
    t_events = {k: np.zeros(0) for k in names}
    if control_period is None:
        sol = solve_ivp(rhs_continuous, (0.0, T), y0, t_eval=t_eval, events=events or None,
                        **opts)
        nfev = sol.nfev
        ts.append(sol.t)
        ys.append(sol.y.T)
        for tk, yk in zip(sol.t, sol.y.T):
            thrust, alpha = finalize(ctrl.command(tk, hill_of(yk)[0]))
            thr_out.append(thrust)
            alp_out.append(alpha)
        status, message = _legacy_status(sol, names, t_events)
        if status in (SimStatus.COLLISION, SimStatus.BEAM_CROSSING):
            _legacy_append_event(sol, ts, ys)
            thrust, alpha = finalize(ctrl.command(ts[-1][0], hill_of(ys[-1][0])[0]))
            thr_out.append(thrust)
            alp_out.append(alpha)
    else:
        ksamp = int(math.ceil(T / control_period - 1e-12))
        edges = np.minimum(np.arange(ksamp + 1) * control_period, T)
        y = y0
        for k in range(ksamp):
            ta, tb = edges[k], edges[k + 1]
            thrust, alpha = finalize(ctrl.command(ta, hill_of(y)[0]))
            last = k == ksamp - 1
            te = t_eval[(t_eval >= ta) & ((t_eval < tb) | (last & (t_eval <= tb)))]
            te_run = te if (te.size and te[-1] == tb) else np.append(te, tb)
            sol = solve_ivp(rhs_held, (ta, tb), y, t_eval=te_run, events=events or None,
                            args=(thrust, alpha), **opts)
            nfev += sol.nfev
            keep = np.isin(sol.t, te)
            ts.append(sol.t[keep])
            ys.append(sol.y.T[keep])
            thr_out.extend([thrust] * int(keep.sum()))
            alp_out.extend([alpha] * int(keep.sum()))
            status, message = _legacy_status(sol, names, t_events)
            if status is not SimStatus.COMPLETED:
                if status is not SimStatus.FAILED:
                    _legacy_append_event(sol, ts, ys)
                    thr_out.append(thrust)
                    alp_out.append(alpha)
                break
            y = sol.y[:, -1]
    solve_time = time.perf_counter() - t_start

    t_out = np.concatenate(ts) if ts else np.zeros(0)
    Y = np.concatenate(ys) if ys else np.zeros((0, y0.size))
    if t_out.size == 0:
        t_out, Y = np.array([0.0]), y0[None, :]
        thrust, alpha = finalize(ctrl.command(0.0, hill0))
        thr_out, alp_out = [thrust], [alpha]
    ntimes = t_out.size
    hill = np.empty((ntimes, N, 6))
    for k in range(ntimes):
        hill[k] = hill_of(Y[k])[0]
    dv_hist = Y[:, ib + 3 * N:]
    dv = dv_hist[-1] if ntimes else np.zeros(N)
    prop = None if isp is None else masses * (1.0 - np.exp(-dv / (G0 * isp)))
    result = SimulationResult(
        t=t_out, hill=hill,
        alpha=np.array(alp_out).reshape(ntimes, L), thrust=np.array(thr_out).reshape(ntimes, N, 3),
        delta_v_history=dv_hist, delta_v=dv, propellant=prop, reference=Y[:, :6],
        equilibrium=eq, success=status is SimStatus.COMPLETED, status=status,
        message=message, solver=method, nfev=int(nfev), solve_time=solve_time,
        t_events=t_events,
        settings=dict(j2=bool(j2), inclination=float(inclination), raan=float(raan),
                      reference_start=reference_start, control_period=control_period,
                      max_thrust=max_thrust, isp=isp, rtol=rtol, atol=atol, method=method,
                      duration=T))
    if check and status is SimStatus.FAILED:
        raise SolveFailed(f"integration failed: {message}", result=result)
    return result


def _legacy_append_event(sol, ts, ys):
    """Add the state at the first terminal event to the outputs."""
    for te, ye in zip(sol.t_events, sol.y_events):
        if len(te):
            ts.append(np.array([te[0]]))
            ys.append(np.array(ye[:1]))
            return


def _legacy_status(sol, names, t_events):
    if sol.status == -1:
        return SimStatus.FAILED, f"integration failed: {sol.message}"
    if sol.status == 1:
        for name, te in zip(names, sol.t_events):
            if len(te):
                t_events[name] = np.concatenate([t_events[name], te])
                kind = SimStatus.COLLISION if name == "collision" else SimStatus.BEAM_CROSSING
                what = ("two satellites closer than the collision distance"
                        if name == "collision" else
                        "a satellite crossed another pair's beam line")
                return kind, f"stopped at t = {te[0]:.6g} s: {what}"
    return SimStatus.COMPLETED, sol.message


if __name__ == "__main__":
    main()
