"""Evidence of a reconfiguration: everything recomputed in numpy/scipy from the controls.

Nothing here reads what a solver reported. Given the problem, the node states and the
piecewise-constant controls, :func:`evaluate` integrates each interval with scipy
(DOP853, tight tolerances) from its node with the independent numpy right-hand side
:func:`~momex_opt.ocp.models.rhs_numpy`, and measures:

* ``dynamics_position_m``, ``dynamics_velocity_m_s``: the worst mismatch between the
  integrated end of an interval and the next node;
* ``initial_*``, ``terminal_*``: start and end conditions (terminal: at rest at the
  target);
* ``alpha_negative_N``, ``alpha_max_N``, ``alpha_final_N`` (last interval vs
  ``target.alpha``), ``alpha_rate_N_s``, ``thrust_max_m_s2``;
* ``min_distance_m``, ``beam_clearance_m``: the worst shortfall over
  ``samples_per_interval`` points of every interval (dense output), not only nodes;

and the objective, delta-v and propellant from the controls. A solution is accepted
only if every violation is within :func:`tolerances`.
"""

import numpy as np
from scipy.integrate import solve_ivp

from .models import Scaling, rhs_numpy
from .problem import _pair_distances, beam_distances

#: Relative tolerance of the evidence checks, in the problem's units (length scale,
#: speed scale, force scale, see :class:`~momex_opt.ocp.models.Scaling`).
RELATIVE_TOLERANCE = 1e-6


def tolerances(problem):
    """Largest accepted violation of each check, SI units (dict like ``violations``)."""
    sc = Scaling.of(problem)
    r = RELATIVE_TOLERANCE
    return {"dynamics_position_m": r * sc.ell, "dynamics_velocity_m_s": r * sc.speed,
            "initial_position_m": r * sc.ell, "initial_velocity_m_s": r * sc.speed,
            "terminal_position_m": r * sc.ell, "terminal_velocity_m_s": r * sc.speed,
            "alpha_negative_N": r * sc.force, "alpha_max_N": r * sc.force,
            "alpha_final_N": r * sc.force, "alpha_rate_N_s": r * sc.force * sc.n,
            "thrust_max_m_s2": r * sc.accel, "min_distance_m": r * sc.ell,
            "beam_clearance_m": r * sc.ell}


def integrate_interval(g, y0, dt, alpha, thrust, samples, rtol=1e-12):
    """Integrate one held interval with scipy; returns (end state, sampled positions)."""
    scale = max(float(np.abs(y0).max(initial=0.0)), 1e-9)
    sol = solve_ivp(lambda t, y: g(t, y, alpha, thrust), (0.0, dt), y0, method="DOP853",
                    rtol=rtol, atol=1e-13 * scale, dense_output=samples > 0)
    pts = None
    if samples > 0:
        ts = np.linspace(0.0, dt, samples + 1)
        pts = sol.sol(ts).T.reshape(samples + 1, -1, 6)[:, :, :3]
    return sol.y[:, -1], pts


def thrust_norms(problem, thrust):
    """Norm of each thrust (K, N): sum of |axes| for ``"axis"``, Euclidean for ``"l2"``."""
    if problem.thrust_norm == "axis":
        return np.abs(thrust).sum(axis=2)
    return np.linalg.norm(thrust, axis=2)


def evaluate(problem, hill, alpha, thrust, samples_per_interval=16):
    """Recompute the evidence of a candidate solution.

    Parameters
    ----------
    problem : ReconfigurationProblem
    hill : ndarray, shape (K+1, N, 6)
        Node states, m and m/s.
    alpha : ndarray, shape (K, L)
        Exchange forces per interval, N.
    thrust : ndarray, shape (K, N, 3)
        Thrust accelerations per interval, m/s^2 (Hill frame).
    samples_per_interval : int
        Points per interval at which the distance constraints are checked.

    Returns
    -------
    dict
        ``violations`` (dict of worst violations, SI, >= 0), ``delta_v`` (N,) m/s,
        ``propellant`` (kg m/s, or kg with isp), ``objective`` (in the problem's unit),
        ``open_loop_terminal_position_m`` (the controls flown from the initial state
        without the nodes: the drift of unstable dynamics, for information).
    """
    K, N = problem.intervals, problem.nsats
    g = rhs_numpy(problem)
    dt = problem.dt
    links = np.asarray(problem.start.links)
    viol = {k: 0.0 for k in tolerances(problem)}
    worst_pos = worst_vel = 0.0
    dmin = np.inf
    bmin = np.inf
    y = problem.initial_state().ravel()
    for k in range(K):
        end, pts = integrate_interval(g, hill[k].ravel(), dt, alpha[k], thrust[k],
                                      samples_per_interval)
        d = end.reshape(N, 6) - hill[k + 1]
        worst_pos = max(worst_pos, float(np.abs(d[:, :3]).max()))
        worst_vel = max(worst_vel, float(np.abs(d[:, 3:]).max()))
        if problem.min_distance is not None and N > 1:
            for p in pts:
                dmin = min(dmin, float(_pair_distances(p)[0].min()))
        if problem.beam_clearance is not None and len(links):
            for p in pts:
                bd = beam_distances(p, links)[0]
                if bd.size:
                    bmin = min(bmin, float(bd.min()))
        y, _ = integrate_interval(g, y, dt, alpha[k], thrust[k], 0)
    viol["dynamics_position_m"] = worst_pos
    viol["dynamics_velocity_m_s"] = worst_vel
    x0, xf = problem.initial_state(), problem.final_state()
    viol["initial_position_m"] = float(np.abs(hill[0, :, :3] - x0[:, :3]).max())
    viol["initial_velocity_m_s"] = float(np.abs(hill[0, :, 3:] - x0[:, 3:]).max())
    viol["terminal_position_m"] = float(np.abs(hill[-1, :, :3] - xf[:, :3]).max())
    viol["terminal_velocity_m_s"] = float(np.abs(hill[-1, :, 3:] - xf[:, 3:]).max())
    if alpha.size:
        viol["alpha_negative_N"] = float(np.maximum(-alpha, 0).max())
        if problem.alpha_max is not None:
            viol["alpha_max_N"] = float(np.maximum(alpha - problem.alpha_max, 0).max())
        viol["alpha_final_N"] = float(np.abs(alpha[-1] - problem.target.alpha).max())
        if problem.alpha_rate_max is not None and K > 1:
            rate = np.abs(np.diff(alpha, axis=0)) / dt
            viol["alpha_rate_N_s"] = float(np.maximum(rate - problem.alpha_rate_max, 0).max())
    if problem.thrust_max is not None:
        mag = np.abs(thrust) if problem.thrust_norm == "axis" else np.linalg.norm(thrust, axis=2)
        viol["thrust_max_m_s2"] = float(np.maximum(mag - problem.thrust_max, 0).max())
    if problem.min_distance is not None and np.isfinite(dmin):
        viol["min_distance_m"] = max(0.0, problem.min_distance - dmin)
    if problem.beam_clearance is not None and np.isfinite(bmin):
        viol["beam_clearance_m"] = max(0.0, problem.beam_clearance - bmin)
    norms = thrust_norms(problem, thrust)
    delta_v = norms.sum(axis=0) * dt
    w = problem.propellant_weights()
    m = np.asarray(problem.start.masses, float)
    propellant = float((m * delta_v).sum())
    if problem.isp is not None:
        propellant /= 9.80665 * problem.isp
    return {"violations": viol, "delta_v": delta_v, "propellant": propellant,
            "objective": float((w * delta_v).sum()),
            "min_pair_distance_m": None if not np.isfinite(dmin) else dmin,
            "min_beam_distance_m": None if not np.isfinite(bmin) else bmin,
            "open_loop_terminal_position_m": float(np.abs(
                y.reshape(N, 6)[:, :3] - xf[:, :3]).max())}


def within(problem, violations):
    """Names of the checks whose violation exceeds its tolerance (empty: all hold)."""
    tol = tolerances(problem)
    return [k for k, v in violations.items() if v > tol[k]]
