"""Benchmarks of the MPC (issue 10): per-step solve time against a hand-built OSQP QP,
CasADi's conic interface and do-mpc, on the same model, in one run.

Rows
----
For the two-craft Eq. (45) and five-craft Eq. (47) formations at horizons 20, 50, 100
(dt = 60 s, default weights, thrust bound 3e-5 m/s^2 per axis): a sequence of states
is recorded from one orbit of the closed loop (nonlinear simulation, J2, Eq. 46
offsets x 10), then each solver re-solves the whole sequence in order, warm-started
from its own shifted previous solution:

* ``mpc``: :meth:`momex_opt.MPCController.solve` (osqp API with ``update``, the
  QP data from CasADi) plus the shift of the warm start;
* ``hand``: the same QP written directly in ``scipy.sparse`` (the OSQP MPC example's
  form) given to osqp with ``update`` and a shifted warm start, same settings;
* ``casadi``: the controller with ``solver="casadi"`` (CasADi ``conic`` + OSQP);
* ``dompc``: do-mpc 5 on the same scaled discrete model and cost (its default
  IPOPT NLP solver), ``make_step`` per state (skipped with a message if do-mpc is not
  installed: ``pip install -e ".[bench]"``).

Columns are medians and 99th percentiles of wall time per step (ms), and the ratios
``mpc/hand`` and ``dompc/mpc``; ``du`` is the largest difference of the first moves
of ``mpc`` and ``hand`` relative to the largest move. A last row times a whole
10-orbit closed-loop run (two craft, J2, dt 60 s, horizon 50).

Run: ``python -m benchmarks.run mpc`` (``rows()`` returns the dicts).
"""

import time

import numpy as np
import osqp
import scipy.sparse as sp

from momex_opt.mpc import MPCController, state_vector
from momex_opt.mpc.solvers import ABS_TOL_FACTOR, ABS_TOL_FLOOR, DEFAULT_OSQP_OPTIONS
from momex_opt.progress import progress
from momex_opt.section5 import eq45_case, eq47_case
from momex_opt.sim import simulate

DT = 60.0
T_AXIS = 3e-5
HORIZONS = (20, 50, 100)
DOMPC_STEPS = 15
COLUMNS = ("case", "N", "H", "mpc_med_ms", "mpc_p99_ms", "hand_med_ms", "hand_p99_ms",
           "mpc/hand", "casadi_med_ms", "dompc_med_ms", "dompc/mpc", "mpc_iter", "du")


def states(eq, pert, horizon):
    """Controller states at the samples of one orbit of the closed loop, (K, 6N)."""
    ctrl = MPCController(eq, DT, horizon=horizon, thrust_max=T_AXIS)
    t = np.arange(0.0, eq.orbit.period, DT)
    res = simulate(eq, t_span=t[-1] + DT, controller=ctrl, perturbation=10 * pert, j2=True,
                   control_period=DT, t_eval=t)
    return state_vector(eq, res.hill)


def time_controller(ctrl, X):
    """Per-step wall times (s), first moves (SI) and iterations of ``ctrl.solve``."""
    ts, us, its = [], [], []
    for k, x in enumerate(X):
        t0 = time.perf_counter()
        res = ctrl.solve(x, k)
        if res.w is not None:
            ctrl._warm = (ctrl._shift(res.w), res.y)
        ts.append(time.perf_counter() - t0)
        us.append(ctrl.first_input(res))
        its.append(res.iterations)
    return np.array(ts), np.array(us), np.array(its)


class HandBuiltQP:
    """The same QP in scipy.sparse, the form of OSQP's own MPC example."""

    def __init__(self, ctrl):
        m, spec, H = ctrl.model, ctrl.spec, ctrl.horizon
        nx, nu = m.nstates, m.ninputs
        self.nx, self.nu, self.H, self.Sx, self.Su = nx, nu, H, m.Sx, m.Su
        Q, R, PN = spec.Q, spec.R, spec.P
        P = sp.block_diag([sp.kron(sp.eye(H), 2 * Q), 2 * PN, sp.kron(sp.eye(H), 2 * R)],
                          format="csc")
        Ax = sp.kron(sp.eye(H + 1), -sp.eye(nx)) + sp.kron(sp.eye(H + 1, k=-1), m.A)
        Bu = sp.kron(sp.vstack([sp.csc_matrix((1, H)), sp.eye(H)]), m.B)
        Aeq = sp.hstack([Ax, Bu])
        Aineq = sp.hstack([sp.csc_matrix((nu * H, nx * (H + 1))), sp.eye(nu * H)])
        self.A = sp.vstack([Aeq, Aineq], format="csc")
        lo, hi = ctrl._ulo, ctrl._uhi
        self.l = np.concatenate([np.zeros(nx * (H + 1)), np.tile(lo, H)])
        self.u = np.concatenate([np.zeros(nx * (H + 1)), np.tile(hi, H)])
        self.solver = osqp.OSQP()
        self.solver.setup(sp.triu(P, format="csc"), np.zeros(P.shape[0]), self.A, self.l,
                          self.u, **DEFAULT_OSQP_OPTIONS)
        self.warm = None

    def step(self, x):
        xs = x / self.Sx
        self.l[:self.nx], self.u[:self.nx] = -xs, -xs
        self.solver.update_settings(eps_abs=ABS_TOL_FACTOR * max(np.abs(xs).max(),
                                                                  ABS_TOL_FLOOR))
        self.solver.update(l=self.l, u=self.u)
        if self.warm is not None:
            self.solver.warm_start(x=self.warm)
        res = self.solver.solve(raise_error=False)
        w = res.x
        nx, nu, H = self.nx, self.nu, self.H
        X = w[:nx * (H + 1)].reshape(H + 1, nx)
        U = w[nx * (H + 1):].reshape(H, nu)
        self.warm = np.concatenate([X[1:].ravel(), X[-1], U[1:].ravel(), U[-1]])
        return U[0] * self.Su

    def run(self, X):
        ts, us = [], []
        for x in X:
            t0 = time.perf_counter()
            us.append(self.step(x))
            ts.append(time.perf_counter() - t0)
        return np.array(ts), np.array(us)


def time_dompc(ctrl, X):
    """Per-step wall times of do-mpc on the same scaled model and cost (None if absent)."""
    try:
        import do_mpc
    except ImportError:
        return None
    import casadi as ca

    m, spec, H = ctrl.model, ctrl.spec, ctrl.horizon
    model = do_mpc.model.Model("discrete")
    x = model.set_variable("_x", "x", (m.nstates, 1))
    u = model.set_variable("_u", "u", (m.ninputs, 1))
    model.set_rhs("x", ca.mtimes(ca.DM(m.A), x) + ca.mtimes(ca.DM(m.B), u))
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = H
    mpc.settings.t_step = 1.0
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0}
    mpc.set_objective(mterm=ca.bilin(ca.DM(spec.P), x, x),
                      lterm=ca.bilin(ca.DM(spec.Q), x, x) + ca.bilin(ca.DM(spec.R), u, u))
    mpc.set_rterm(u=0.0)
    mpc.bounds["lower", "_u", "u"] = np.maximum(ctrl._ulo, -1e20)
    mpc.bounds["upper", "_u", "u"] = np.minimum(ctrl._uhi, 1e20)
    mpc.setup()
    x0 = (X[0] / m.Sx)[:, None]
    mpc.x0 = x0
    mpc.set_initial_guess()
    ts = []
    for xk in X[:DOMPC_STEPS]:
        t0 = time.perf_counter()
        mpc.make_step((xk / m.Sx)[:, None])
        ts.append(time.perf_counter() - t0)
    return np.array(ts)


def closed_loop_row():
    eq, pert = eq45_case()
    ctrl = MPCController(eq, DT, horizon=50, thrust_max=T_AXIS)
    t0 = time.perf_counter()
    res = simulate(eq, orbits=10, controller=ctrl, perturbation=pert, j2=True,
                   control_period=DT)
    wall = time.perf_counter() - t0
    s = res.controller_logs["mpc"].summary()
    return {"case": "eq45 10 orbits J2 closed loop", "N": 2, "H": 50,
            "mpc_med_ms": f"{1e3 * s['solve_time_median_s']:.3f}",
            "mpc_p99_ms": f"{1e3 * s['solve_time_p99_s']:.3f}",
            "hand_med_ms": "", "hand_p99_ms": "", "mpc/hand": "",
            "casadi_med_ms": "", "dompc_med_ms": f"wall {wall:.2f} s",
            "dompc/mpc": f"{s['fallbacks']} fallbacks", "mpc_iter": s["iterations_median"],
            "du": res.status.value}


def rows():
    out = []
    for name, case in (("eq45", eq45_case), ("eq47", eq47_case)):
        eq, pert = case()
        for H in progress(HORIZONS, desc=f"mpc {name}: H", unit="horizon"):
            X = states(eq, pert, H)
            ctrl = MPCController(eq, DT, horizon=H, thrust_max=T_AXIS)
            t_m, u_m, it = time_controller(ctrl, X)
            t_h, u_h = HandBuiltQP(ctrl).run(X)
            cas = MPCController(eq, DT, horizon=H, thrust_max=T_AXIS, solver="casadi")
            t_c = time_controller(cas, X[:30])[0]
            t_d = time_dompc(ctrl, X)
            med = lambda t: 1e3 * float(np.median(t))
            p99 = lambda t: 1e3 * float(np.percentile(t, 99))
            out.append({
                "case": name, "N": eq.nsats, "H": H,
                "mpc_med_ms": f"{med(t_m):.3f}", "mpc_p99_ms": f"{p99(t_m):.3f}",
                "hand_med_ms": f"{med(t_h):.3f}", "hand_p99_ms": f"{p99(t_h):.3f}",
                "mpc/hand": f"{med(t_m) / med(t_h):.2f}",
                "casadi_med_ms": f"{med(t_c):.3f}",
                "dompc_med_ms": "not installed" if t_d is None else f"{med(t_d):.2f}",
                "dompc/mpc": "" if t_d is None else f"{med(t_d) / med(t_m):.1f}",
                "mpc_iter": float(np.median(it)),
                "du": f"{np.abs(u_m - u_h).max() / np.abs(u_h).max():.1e}"})
            print(out[-1], flush=True)
    out.append(closed_loop_row())
    return out


def main():
    from benchmarks.run import format_table

    table = rows()
    print(format_table(table, COLUMNS))
    try:
        import do_mpc  # noqa: F401
    except ImportError:
        print("do-mpc is not installed: its column is skipped (pip install -e '.[bench]')")
    return True


if __name__ == "__main__":
    main()
