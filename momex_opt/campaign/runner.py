"""One run of a campaign: draw, build the formation and the controller, fly, measure.

:func:`run_one` never raises for a failing run: a simulation stopped early, a solver
failure, a draw with no equilibrium or one the simulator refuses, or any other
exception inside the run is a row with its ``status`` and ``message`` (the figures of a
run that flew part of the way are those of the part it flew; of one that never flew,
NaN).

Statuses
--------
``completed``, ``collision``, ``beam_crossing``, ``hill_limit``, ``failed`` (the
simulator's :class:`~momex_opt.sim.SimStatus`), ``no_equilibrium`` (the dispersed
formation has no equilibrium: a mass or link length drawn <= 0, or forces that would
have to pull), ``bad_dispersion`` (the simulator refused the drawn start, e.g. two
satellites closer than the collision distance), ``solver_failed`` (an MPC with
``fallback = "raise"``), ``error`` (anything else, including a command the simulator
refuses mid-run, e.g. a non-finite thrust; the message names the exception).
"""

import math
import time

import numpy as np

from ..exceptions import InputError, SolveFailed
from ..mpc import MPCController
from ..progress import get_logger
from ..sim import PDController, StateFeedbackController, TrajectoryController, simulate
from ..sim.simulate import min_pair_distance
from .draws import disperse, draw_inputs, noise_stream
from .noise import NoisyController

_log = get_logger("campaign")

#: Columns whose values are wall-clock times: the only ones that differ between two
#: computations of the same run (left out of every determinism comparison).
TIMING_COLUMNS = ("wall_time_s", "mpc_solve_time_median_s", "mpc_solve_time_max_s")
#: Statuses of a run that never reached the simulator.
PRE_STATUSES = ("no_equilibrium", "bad_dispersion", "solver_failed", "error")

#: ``field`` of the simulator's InputErrors about a controller's command.
_COMMAND_FIELDS = ("thrust", "alpha", "controller")

_AXES = ("x", "y", "z", "vx", "vy", "vz")
_AXIS_UNITS = ("m", "m", "m", "m_s", "m_s", "m_s")


def columns(campaign):
    """``[(name, kind)]`` of a campaign's rows, in order; kind in int, float, bool, str.

    Per-satellite columns end in ``_<i>``, per-link ones in ``_<l>``; ``sweep_<key>`` are
    the sweep settings of the row's point (in the file's units).
    """
    eq = campaign.nominal_equilibrium
    N, L = eq.nsats, eq.nlinks
    cols = [("run", "int"), ("point", "int"), ("sample", "int")]
    cols += [(f"sweep_{k}", "float") for k in campaign.sweep]
    cols += [(f"init_{a}_{u}_{i}", "float") for i in range(N)
             for a, u in zip(_AXES, _AXIS_UNITS)]
    cols += [(f"mass_kg_{i}", "float") for i in range(N)]
    cols += [(f"separation_m_{l}", "float") for l in range(L)]
    cols += [("inclination_deg", "float")]
    cols += [(f"alpha_bias_rel_{l}", "float") for l in range(L)]
    cols += [("success", "bool"), ("within_tolerance", "bool"), ("status", "str"),
             ("message", "str"), ("duration_s", "float"),
             ("max_abs_dev_x_m", "float"), ("max_abs_dev_y_m", "float"),
             ("max_abs_dev_z_m", "float"), ("max_inplane_dev_m", "float")]
    cols += [(f"final_dev_{a}_m_{i}", "float") for i in range(N) for a in ("x", "y", "z")]
    cols += [("min_pair_distance_m", "float")]
    cols += [(f"delta_v_m_s_{i}", "float") for i in range(N)]
    cols += [(f"propellant_kg_{i}", "float") for i in range(N)]
    cols += [("nfev", "int"), ("mpc_steps", "int"), ("mpc_fallbacks", "int"),
             ("mpc_solve_time_median_s", "float"), ("mpc_solve_time_max_s", "float"),
             ("wall_time_s", "float")]
    return cols


def build_controller(campaign, point, eq, inputs):
    """The controller of a run and the simulator's keyword arguments.

    Parameters
    ----------
    campaign : Campaign
    point : int
        Sweep point.
    eq : Equilibrium
        The run's (dispersed) formation: every law is built for it, as a designer who
        measured it would (an MPC refuses any other); the actuator noise and bias are
        what it does not know.
    inputs : RunInputs

    Returns
    -------
    controller : Controller
    kwargs : dict
        ``control_period``, ``max_thrust`` for :func:`~momex_opt.sim.simulate`.
    """
    s = campaign.settings[point]
    kind = s["kind"]
    period = campaign.control_period
    max_thrust = s.get("max_thrust")
    if kind == "pd":
        ctrl = PDController(s["kp"], s["kd"], along_track=s["along_track"])
    elif kind == "state_feedback":
        ctrl = StateFeedbackController(np.array(s["K"]))
    elif kind == "mpc":
        ctrl = MPCController(eq, s["dt"], horizon=s["horizon"], cost=s["cost"],
                             thrust_max=s["thrust_max"], thrust_norm=s["thrust_norm"],
                             deadband=s["deadband"], terminal=s["terminal"],
                             fallback=s["fallback"], alpha_control=s["alpha_control"])
        period = s["dt"]
        # the simulator saturates the (noisy) thrust at the MPC's own bound, as a norm
        k = 2 if s["alpha_control"] else 3
        max_thrust = s["thrust_max"] * (1.0 if s["thrust_norm"] == "euclidean"
                                        else math.sqrt(k))
    else:
        plan = campaign.plan()
        ctrl = TrajectoryController(plan["t"], plan["hill"], plan["alpha"], plan["thrust"],
                                    kp=s.get("kp"), kd=s.get("kd"),
                                    along_track=s["along_track"])
        if period is None:
            # the plan's interval: on its uniform grid (t = linspace(0, T, K + 1)) the
            # samples k T / K are its nodes exactly; min(diff(t)) was one rounding step
            # short at K = 5000 and drifted the samples off the nodes, so most
            # intervals flew the previous interval's controls (red team, as replay)
            t = np.asarray(plan["t"], float)
            dt = np.diff(t)
            step = float(t[-1] - t[0]) / dt.size
            period = step if np.abs(dt - step).max() <= 1e-9 * step else float(dt.min())
    d = campaign.dispersions
    if d.actuator_noise:
        ctrl = NoisyController(ctrl, noise_stream(campaign.seed, inputs.sample),
                               # a bias alone needs no period: the orbit's is as good
                               d.noise_period or period or eq.orbit.period,
                               alpha_noise_rel=d.alpha_noise_rel,
                               alpha_bias=inputs.alpha_bias,
                               thrust_noise_rel=d.thrust_noise_rel)
    return ctrl, {"control_period": period, "max_thrust": max_thrust}


def _input_values(campaign, point, inputs):
    eq = campaign.nominal_equilibrium
    row = {f"sweep_{k}": float(v) for k, v in campaign.points[point].items()}
    for i in range(eq.nsats):
        for a, u, v in zip(_AXES, _AXIS_UNITS, inputs.initial[i]):
            row[f"init_{a}_{u}_{i}"] = float(v)
        row[f"mass_kg_{i}"] = float(inputs.masses[i])
    for l in range(eq.nlinks):
        row[f"separation_m_{l}"] = float(inputs.separations[l])
        row[f"alpha_bias_rel_{l}"] = float(inputs.alpha_bias[l])
    row["inclination_deg"] = math.degrees(inputs.inclination)
    return row


def _figures(campaign, res, ctrl):
    """Figures of merit of a simulation result (dict of row values)."""
    if campaign.kind == "trajectory":
        inner = ctrl.inner if isinstance(ctrl, NoisyController) else ctrl
        ref = np.array([inner.reference(t)[0] for t in res.t])
        dev = res.hill[:, :, :3] - ref
    else:
        dev = res.deviation
    N = dev.shape[1]
    out = {"duration_s": float(res.t[-1]),
           "max_abs_dev_x_m": float(np.abs(dev[:, :, 0]).max()),
           "max_abs_dev_y_m": float(np.abs(dev[:, :, 1]).max()),
           "max_abs_dev_z_m": float(np.abs(dev[:, :, 2]).max()),
           "max_inplane_dev_m": float(np.hypot(dev[:, :, 0], dev[:, :, 1]).max())}
    for i in range(N):
        for k, a in enumerate("xyz"):
            out[f"final_dev_{a}_m_{i}"] = float(dev[-1, i, k])
        out[f"delta_v_m_s_{i}"] = float(res.delta_v[i])
        out[f"propellant_kg_{i}"] = (math.nan if res.propellant is None
                                     else float(res.propellant[i]))
    if N > 1:
        pairs = np.triu_indices(N, k=1)
        out["min_pair_distance_m"] = min(min_pair_distance(h[:, :3], pairs) for h in res.hill)
    out["nfev"] = int(res.nfev)
    log = res.controller_logs.get("mpc")
    if log is not None and len(log):
        st = np.array(log.solve_time, dtype=float)
        out.update(mpc_steps=len(log), mpc_fallbacks=int(np.sum(log.fallback)),
                   mpc_solve_time_median_s=float(np.median(st)),
                   mpc_solve_time_max_s=float(st.max()))
    return out


def empty_row(campaign):
    """A row with every column at its missing value (NaN, 0, False, "")."""
    fill = {"int": 0, "float": math.nan, "bool": False, "str": ""}
    return {name: fill[kind] for name, kind in columns(campaign)}


def run_one(campaign, index):
    """Fly run ``index`` of ``campaign`` and return its row (never raises for a failing
    run: module docstring).

    Parameters
    ----------
    campaign : Campaign
    index : int
        ``0 <= index < campaign.total_runs``.

    Returns
    -------
    dict
        One value per :func:`columns` entry.
    """
    t0 = time.perf_counter()
    point, sample = campaign.split(index)
    row = empty_row(campaign)
    row.update(run=int(index), point=int(point), sample=int(sample))
    inputs = draw_inputs(campaign, sample)
    row.update(_input_values(campaign, point, inputs))
    row["within_tolerance"] = None
    try:
        row.update(_fly(campaign, point, inputs))
    except Exception as e:          # a failing run is a row, never a crashed campaign
        _log.warning("run %d: %s: %s", index, type(e).__name__, e)
        row.update(status="error", message=f"{type(e).__name__}: {e}")
    row["success"] = row["status"] == "completed"
    if campaign.tolerance is not None:
        dev = row["max_inplane_dev_m"]
        row["within_tolerance"] = bool(row["success"] and dev <= campaign.tolerance)
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _fly(campaign, point, inputs):
    nominal = campaign.nominal_equilibrium
    d = campaign.dispersions
    try:
        eq = (disperse(nominal, inputs.masses, inputs.separations)
              if d.mass_rel_sigma or d.separation_rel_sigma else nominal)
    except InputError as e:
        return {"status": "no_equilibrium", "message": f"dispersed formation: {e}"}
    pert = inputs.initial
    if campaign.kind == "trajectory" and campaign.problem.problem.initial_deviation is not None:
        pert = pert + campaign.problem.problem.initial_deviation
    try:
        ctrl, kw = build_controller(campaign, point, eq, inputs)
        res = simulate(eq, orbits=campaign.orbits, controller=ctrl, j2=campaign.j2,
                       perturbation=pert, inclination=inputs.inclination, isp=campaign.isp,
                       **kw)
    except SolveFailed as e:
        return {"status": "solver_failed", "message": str(e)}
    except InputError as e:
        # a command the simulator refuses mid-run (non-finite, wrong shape) is the
        # controller's failure, not a start the simulator refused
        status = "error" if e.field in _COMMAND_FIELDS else "bad_dispersion"
        return {"status": status, "message": f"{type(e).__name__}: {e}"}
    out = {"status": res.status.value, "message": res.message}
    out.update(_figures(campaign, res, ctrl))
    return out
