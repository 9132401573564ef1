"""Evidence of a reconfiguration: everything recomputed in numpy/scipy from the controls.

Nothing here reads what a solver reported. Given the problem, the node states and the
piecewise-constant controls, :func:`evaluate` integrates each interval with scipy
(DOP853, tight tolerances) from its node with the independent numpy right-hand side
:func:`~momex_opt.ocp.models.rhs_numpy` (up to :data:`BATCH` intervals in one scipy
system, tolerances tightened so that each is held as if integrated alone, see
:func:`integrate_batch`; one at a time if a right-hand side is not finite), and
measures:

* ``dynamics_position_m``, ``dynamics_velocity_m_s``: the worst mismatch between the
  integrated end of an interval and the next node;
* ``initial_*``, ``terminal_*``: start and end conditions (terminal: at rest at the
  target);
* ``alpha_negative_N``, ``alpha_max_N``, ``alpha_final_N`` (last interval vs
  ``target.alpha``), ``alpha_rate_N_s`` (the first interval's change from
  ``start.alpha`` included), ``thrust_max_m_s2``;
* ``min_distance_m``, ``beam_clearance_m``: the worst shortfall of a *lower bound* of
  the distance over every interval, from ``samples_per_interval`` points (dense
  output): between two samples a relative position stays within
  ``1.1 a_rel h^2 / 8`` of its chord (a_rel the pair's largest sampled relative
  acceleration; for beams ``2 a_max``, a_max the largest sampled acceleration of any
  satellite), so the chord's distance (pairs) or a separating plane's margin (beams)
  minus that bounds the true distance from below, and a pass between samples is
  caught;
* ``link_length_m``: a link shorter than its floor, ``LINK_LENGTH_MIN`` times the
  shorter of its lengths at the initial state and at the target (:func:`link_floors`,
  with the pair margin above; a beam of zero length
  has no direction: the model is singular there; not checked for ``"frozen"``, whose
  directions are fixed);
* a non-finite input or right-hand side makes every check infinite (never a hang);

and the objective, delta-v and propellant from the controls. A solution is accepted
only if every violation is within :func:`tolerances`.
"""

import numpy as np
from scipy.integrate import solve_ivp

from .models import Scaling, rhs_numpy

#: Relative tolerance of the evidence checks, in the problem's units (length scale,
#: speed scale, force scale, see :class:`~momex_opt.ocp.models.Scaling`).
RELATIVE_TOLERANCE = 1e-6
#: The rate tolerance is at least this many ulps of the largest force, per interval.
RATE_ROUNDING_ULPS = 64


def tolerances(problem):
    """Largest accepted violation of each check, SI units (dict like ``violations``).

    Relative to the problem's scales, and for a bound also relative to the bound itself
    (``thrust_max``, ``alpha_max``, ``alpha_rate_max``: the smaller of the two), so a
    tiny bound is not drowned by a tolerance larger than it; the rate's no smaller
    than :data:`RATE_ROUNDING_ULPS` ulps of the largest force (start, target,
    ``alpha_max``, the force scale) per interval, below which a change of the forces
    cannot be told from rounding.
    """
    sc = Scaling.of(problem)
    r = RELATIVE_TOLERANCE
    # a bound per link: no links (an empty bound) bounds nothing
    low = lambda t, bound: (t if bound is None else
                            min(t, r * float(np.min(bound, initial=np.inf))))
    out = {"dynamics_position_m": r * sc.ell, "dynamics_velocity_m_s": r * sc.speed,
            "initial_position_m": r * sc.ell, "initial_velocity_m_s": r * sc.speed,
            "terminal_position_m": r * sc.ell, "terminal_velocity_m_s": r * sc.speed,
            "alpha_negative_N": r * sc.force, "alpha_max_N": r * sc.force,
            "alpha_final_N": r * sc.force, "alpha_rate_N_s": r * sc.force * sc.n,
            "thrust_max_m_s2": r * sc.accel, "min_distance_m": r * sc.ell,
            "beam_clearance_m": r * sc.ell, "link_length_m": r * sc.ell}
    # the link floors are bounds too (a 0.1 mm floor with a tolerance of 0.2 mm would
    # let a link collapse to zero)
    # the sign of the forces and the hold at the target are orbital quantities: in the
    # force unit of a short manoeuvre (m_ref ell / T^2, Scaling.of) a 1 s pair's
    # tolerance was 0.2 N against a target force of 0.025 N, so a plan ending with no
    # force at all, or pulling with 0.1 N, passed. They take the orbital force unit
    # m_ref ell n^2 (= sc.force w^2; the same for a manoeuvre of at least 1/n)
    orbital = r * sc.force * sc.w ** 2
    out["alpha_negative_N"] = min(out["alpha_negative_N"], orbital)
    out["alpha_final_N"] = min(out["alpha_final_N"], orbital)
    out["link_length_m"] = low(out["link_length_m"], link_floors(problem))
    out["thrust_max_m_s2"] = low(out["thrust_max_m_s2"], problem.thrust_max)
    out["alpha_max_N"] = low(out["alpha_max_N"], problem.alpha_max)
    out["alpha_rate_N_s"] = low(out["alpha_rate_N_s"], problem.alpha_rate_max)
    # but not below the rounding of the forces themselves: a change of alpha is known to
    # a few ulps of the largest force, so a rate of 1e-20 N/s held exactly by a formation
    # that keeps its forces showed a "violation" of 5e-20 N/s (red team)
    big = max(sc.force, float(np.max(np.abs(problem.start.alpha), initial=0.0)),
              float(np.max(np.abs(problem.target.alpha), initial=0.0)),
              float(np.max(problem.alpha_max, initial=0.0)) if problem.alpha_max is not None
              else 0.0)
    out["alpha_rate_N_s"] = max(out["alpha_rate_N_s"],
                                RATE_ROUNDING_ULPS * np.finfo(float).eps * big / problem.dt)
    return out

#: Shortest link the evidence accepts, in units of the link's own start and target
#: lengths (the shorter): at zero length a beam has no direction (the model is
#: singular), so a trajectory through it is refused.
LINK_LENGTH_MIN = 1e-3


class _NonFinite(Exception):
    pass


def _checked(g, alpha, thrust):
    """``g(t, y, alpha, thrust)`` as ``rhs(t, y)`` that raises ``_NonFinite`` on a
    non-finite value (a collapsed link) instead of letting the integrator loop.

    The floating-point warnings of such a value (0/0 at a collapsed link) are silenced
    around the whole integration (:func:`_quiet_ivp`), not per call: numpy's
    ``errstate`` cost ~30 us a call, a third of the evidence's time (issue 9, measured).
    """
    def rhs(t, y):
        out = g(t, y, alpha, thrust)
        if not np.isfinite(out).all():
            raise _NonFinite("non-finite right-hand side")
        return out
    return rhs


def _quiet_ivp(*args, **kwargs):
    """``scipy.integrate.solve_ivp`` with numpy's floating-point warnings silenced (a
    non-finite right-hand side is caught by :func:`_checked` instead)."""
    with np.errstate(all="ignore"):
        return solve_ivp(*args, **kwargs)


def integrate_interval(g, y0, dt, alpha, thrust, samples, rtol=1e-12):
    """Integrate one held interval with scipy; returns (end state, sampled states).

    Raises ``_NonFinite`` if the right-hand side is not finite (a collapsed link) or the
    integration fails, so that the caller reports it instead of looping.
    """
    scale = max(float(np.abs(y0).max(initial=0.0)), 1e-9)
    rhs = _checked(g, alpha, thrust)
    sol = _quiet_ivp(rhs, (0.0, dt), y0, method="DOP853", rtol=rtol, atol=1e-13 * scale,
                    dense_output=samples > 0)
    if not sol.success:
        raise _NonFinite(sol.message)
    pts = None
    if samples > 0:
        ts = np.linspace(0.0, dt, samples + 1)
        pts = sol.sol(ts).T.reshape(samples + 1, -1, 6)
    return sol.y[:, -1], pts


#: Intervals integrated together by :func:`integrate_batch`.
BATCH = 100


def integrate_batch(problem, nodes, dt, alpha, thrust, samples, rtol=1e-12):
    """Integrate C held intervals at once, each from its own node (scipy, DOP853).

    scipy's error norm is the RMS over all components, so with C intervals in one
    system one interval's error could reach sqrt(C) times the tolerance; both
    tolerances are therefore divided by sqrt(C) (C <= :data:`BATCH`), which keeps every
    interval at least as tight as integrating it alone with ``rtol``.

    Parameters
    ----------
    nodes : ndarray, shape (C, N, 6)
        Initial states, m and m/s.
    alpha : ndarray, shape (C, L)
    thrust : ndarray, shape (C, N, 3)

    Returns
    -------
    ends : ndarray, shape (C, N, 6)
    pts : ndarray, shape (C, samples + 1, N, 6)
        States at ``samples + 1`` equally spaced times of each interval.
    acc : ndarray, shape (C, samples + 1, N, 3)
        Accelerations at those points.

    Raises ``_NonFinite`` if the right-hand side is not finite or the integration fails.
    """
    C, N = nodes.shape[0], nodes.shape[1]
    g = rhs_numpy(problem, copies=C)
    a, th = np.ascontiguousarray(alpha).ravel(), np.ascontiguousarray(thrust).reshape(-1, 3)
    scale = np.maximum(np.abs(nodes).reshape(C, -1).max(axis=1), 1e-9)
    shrink = np.sqrt(C)
    atol = np.repeat(1e-13 * scale / shrink, 6 * N)
    rhs = _checked(g, a, th)
    sol = _quiet_ivp(rhs, (0.0, dt), nodes.ravel(), method="DOP853",
                    rtol=max(rtol / shrink, 3e-14), atol=atol, dense_output=True)
    if not sol.success:
        raise _NonFinite(sol.message)
    ts = np.linspace(0.0, dt, samples + 1)
    Y = sol.sol(ts).T                                     # (samples + 1, 6NC)
    pts = Y.reshape(samples + 1, C, N, 6).transpose(1, 0, 2, 3)
    with np.errstate(all="ignore"):
        acc = np.array([g(0.0, y_, a, th) for y_ in Y]).reshape(samples + 1, C, N, 6)
    acc = acc[..., 3:].transpose(1, 0, 2, 3)
    return sol.y[:, -1].reshape(C, N, 6), pts, acc


def _curvature(amax, h):
    """How far a relative position (relative acceleration <= 2 amax, +10 %) can leave the
    chord between two samples h apart: 2.2 amax h^2 / 8 (linear-interpolation error)."""
    return 2.2 * amax * h * h / 8.0


def _pair_lower_each(pos, pairs, amax, h, acc=None):
    """Lower bound of each pair's distance over the sampled span, m, shape (P,).

    Between consecutive samples r_i - r_j stays within :func:`_curvature` of its chord,
    so the chord's distance from 0 minus that bounds the true distance from below.
    With ``acc`` (the sampled accelerations, shape (samples, N, 3)) each pair's own
    relative acceleration sets its margin, ``1.1 max|a_i - a_j| h^2 / 8`` (at most the
    ``2 amax`` of :func:`_curvature`): with the largest acceleration of any satellite,
    a 1 cm link at rest beside a thrusting satellite was "0.2 m short" (red team).
    """
    i, j = pairs
    p = pos[:, i] - pos[:, j]
    p0, d = p[:-1], p[1:] - p[:-1]
    s = np.clip(-np.sum(p0 * d, axis=2) / np.maximum(np.sum(d * d, axis=2), 1e-300), 0, 1)
    chord = np.linalg.norm(p0 + s[..., None] * d, axis=2)
    margin = _curvature(amax, h)
    if acc is not None:
        rel = np.linalg.norm(acc[:, i] - acc[:, j], axis=2).max(axis=0, initial=0.0)
        margin = np.minimum(margin, 1.1 * rel * h * h / 8.0)
    return chord.min(axis=0) - margin


def _pair_lower(pos, pairs, amax, h, acc=None):
    """Lower bound of the pairs' distances over the sampled span, m (min over pairs)."""
    return float(_pair_lower_each(pos, pairs, amax, h, acc).min())


def link_floors(problem):
    """Shortest length each link may take, m, shape (L,): :data:`LINK_LENGTH_MIN` times
    the shorter of its lengths at the initial state (``initial_deviation`` included: a
    deviation that starts a 100 m link at 5 cm made every plan "too short") and at the
    target.

    Relative to the link itself, not to the formation's length scale: that scale is
    the largest coordinate, along-track offsets included, and a floor of 1e-3 of it
    refused every trajectory of a 10 m pair placed 20 km along-track, or of a 0.1 m
    link beside a 200 m one (red team, issue 9).
    """
    i, j = np.asarray(problem.start.links).reshape(-1, 2).T
    p0 = problem.initial_state()[:, :3]                 # initial_deviation included
    start = np.linalg.norm(p0[i] - p0[j], axis=1)
    return LINK_LENGTH_MIN * np.minimum(start, problem.target.separations)


def _beam_lower(pos, links, amax, h):
    """Lower bound of every satellite's distance from the other links' beams, m.

    For two consecutive samples: a plane with the normal of the nearer sample; the
    satellite's distance from the beam is at least the smallest of e.(s - a), e.(s - b)
    at both samples (the beam lies between a and b), each a function whose values
    between samples stay within :func:`_curvature` of the chord.
    """
    N, L = pos.shape[1], links.shape[0]
    kk, ll = np.meshgrid(np.arange(N), np.arange(L), indexing="ij")
    kk, ll = kk.ravel(), ll.ravel()
    keep = (links[ll, 0] != kk) & (links[ll, 1] != kk)
    kk, ll = kk[keep], ll[keep]
    if not kk.size:
        return np.inf
    a, b = pos[:, links[ll, 0]], pos[:, links[ll, 1]]
    ab = b - a
    t = np.clip(np.sum((pos[:, kk] - a) * ab, axis=2) / np.sum(ab * ab, axis=2), 0, 1)
    r = pos[:, kk] - (a + t[..., None] * ab)
    dist = np.linalg.norm(r, axis=2)
    pick = dist[1:] < dist[:-1]
    e = np.where(pick[..., None], r[1:], r[:-1])
    e = e / np.maximum(np.linalg.norm(e, axis=2), 1e-300)[..., None]
    m = np.full(e.shape[:2], np.inf)
    for n in (0, 1):
        sl = slice(n, n + e.shape[0])
        for end in (a, b):
            m = np.minimum(m, np.sum(e * (pos[sl, kk] - end[sl]), axis=2))
    return float(m.min()) - _curvature(amax, h)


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
    bad = {"hill": hill, "alpha": alpha, "thrust": thrust}
    for name, arr in bad.items():
        if not np.all(np.isfinite(arr)):
            viol = {k: float("inf") for k in tolerances(problem)}
            return {"violations": viol, "delta_v": np.full(N, np.nan), "propellant": np.nan,
                    "objective": np.nan, "min_pair_distance_m": None,
                    "min_beam_distance_m": None, "open_loop_terminal_position_m": np.inf,
                    "nonfinite": name}
    g = rhs_numpy(problem)
    dt = problem.dt
    links = np.asarray(problem.start.links)
    viol = {k: 0.0 for k in tolerances(problem)}
    worst_pos = worst_vel = 0.0
    dmin = np.inf
    bmin = np.inf
    lmin = np.full(len(links), np.inf)        # lower bound of each link's length
    h = dt / samples_per_interval
    for k0 in range(0, K, BATCH):
        k1 = min(K, k0 + BATCH)
        try:
            ends, pts, acc = integrate_batch(problem, hill[k0:k1], dt, alpha[k0:k1],
                                             thrust[k0:k1], samples_per_interval)
        except _NonFinite:
            # one interval's right-hand side is not finite: each on its own, so the
            # others are still measured
            ends, pts, acc = [], [], []
            for k in range(k0, k1):
                try:
                    e, q = integrate_interval(g, hill[k].ravel(), dt, alpha[k], thrust[k],
                                              samples_per_interval)
                except _NonFinite:
                    ends.append(None)
                    pts.append(None)
                    acc.append(None)
                    continue
                ends.append(e.reshape(N, 6))
                pts.append(q)
                acc.append(np.array([g(0.0, y_, alpha[k], thrust[k]).reshape(N, 6)[:, 3:]
                                     for y_ in q.reshape(q.shape[0], -1)]))
        for j, k in enumerate(range(k0, k1)):
            if ends[j] is None:
                worst_pos = worst_vel = float("inf")
                lmin[:] = 0.0
                continue
            d = ends[j] - hill[k + 1]
            worst_pos = max(worst_pos, float(np.abs(d[:, :3]).max()))
            worst_vel = max(worst_vel, float(np.abs(d[:, 3:]).max()))
            pos = pts[j][:, :, :3]
            amax = float(np.linalg.norm(acc[j], axis=2).max())       # relative <= 2 amax
            if N > 1:
                if problem.min_distance is not None:
                    dmin = min(dmin, _pair_lower(pos, np.triu_indices(N, 1), amax, h,
                                                 acc[j]))
                if len(links) and problem.dynamics != "frozen":   # frozen: fixed directions
                    lmin = np.minimum(lmin, _pair_lower_each(pos, (links[:, 0], links[:, 1]),
                                                             amax, h, acc[j]))
            if problem.beam_clearance is not None and len(links):
                bmin = min(bmin, _beam_lower(pos, links, amax, h))
    y = problem.initial_state().ravel()
    open_loop_ok = True
    for k in range(K):
        try:
            y, _ = integrate_interval(g, y, dt, alpha[k], thrust[k], 0)
        except _NonFinite:
            open_loop_ok = False
            break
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
        if problem.alpha_rate_max is not None:
            # from start.alpha, held before t = 0, through every interval
            held = np.asarray(problem.start.alpha, float)[None, :]
            rate = np.abs(np.diff(np.concatenate([held, alpha]), axis=0)) / dt
            viol["alpha_rate_N_s"] = float(np.maximum(rate - problem.alpha_rate_max, 0).max())
    if problem.thrust_max is not None:
        mag = np.abs(thrust) if problem.thrust_norm == "axis" else np.linalg.norm(thrust, axis=2)
        viol["thrust_max_m_s2"] = float(np.maximum(mag - problem.thrust_max, 0).max())
    if problem.min_distance is not None and np.isfinite(dmin):
        viol["min_distance_m"] = max(0.0, problem.min_distance - dmin)
    if problem.beam_clearance is not None and np.isfinite(bmin):
        viol["beam_clearance_m"] = max(0.0, problem.beam_clearance - bmin)
    if np.isfinite(lmin).any():
        viol["link_length_m"] = max(0.0, float(np.max(link_floors(problem) - lmin)))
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
                y.reshape(N, 6)[:, :3] - xf[:, :3]).max()) if open_loop_ok else float("inf")}


def within(problem, violations):
    """Names of the checks whose violation exceeds its tolerance (empty: all hold)."""
    tol = tolerances(problem)
    return [k for k, v in violations.items() if not v <= tol[k]]     # NaN fails too
