"""Result files and figures of a :class:`~momex_opt.ocp.ReconfigurationSolution`.

The same conventions as :mod:`momex_opt.sim.io`: an :class:`xarray.Dataset` with
named dimensions and unit attributes, a NetCDF-4 file written atomically, a load that
gives every field back bit for bit (the problem's two equilibria rebuilt, its other
fields and every non-array field of the solution in typed JSON), and a long-form
:class:`pandas.DataFrame`.

File layout, format ``momex_opt.ReconfigurationSolution`` version 1
-------------------------------------------------------------------
Dimensions ``node`` (K+1 node times), ``interval`` (K), ``satellite``, ``state``,
``axis``, ``link``, ``end``. Variables ``t`` (node), ``hill`` (node x satellite x
state), ``alpha`` (interval x link), ``thrust`` (interval x satellite x axis),
``delta_v`` (satellite) and, with a problem, ``start_*`` / ``target_*`` equilibria.
Attributes ``fields`` (typed JSON of the scalar and dict fields: the source of the
load), ``problem`` (typed JSON, absent without one), readable copies ``status``,
``message``, ``objective``, and ``versions``.
"""

import json

import numpy as np

from ..exceptions import InputError
from ..sim import io as simio
from ..sim import plotting as simplot
from ..status import SolveStatus
from .problem import ReconfigurationProblem

#: Format name and version of reconfiguration solution files.
OCP_FORMAT, OCP_VERSION = "momex_opt.ReconfigurationSolution", 1
#: Plot kinds of :meth:`ReconfigurationSolution.plot`.
KINDS = ("trajectory", "alpha", "thrust")
#: Fields stored in the ``fields`` attribute.
_SCALAR_FIELDS = ("success", "message", "propellant", "objective", "violations",
                  "tolerances", "iterations", "solve_time", "method", "history", "kkt",
                  "extra")
#: Type of each stored scalar field, and what the error message calls it.
_FIELD_TYPES = {
    "success": ((bool, np.bool_), "True or False"), "message": (str, "a string"),
    "propellant": ((float, np.floating), "a real number"),
    "objective": ((float, np.floating), "a real number"),
    "violations": (dict, "a dict"), "tolerances": (dict, "a dict"),
    "iterations": ((int, np.integer), "an integer"),
    "solve_time": ((float, np.floating), "a real number"), "method": (str, "a string"),
    "history": (list, "a list"), "kkt": (dict, "a dict"), "extra": (dict, "a dict")}
#: Problem fields besides the two equilibria.
_PROBLEM_FIELDS = ("duration", "intervals", "initial_deviation", "alpha_max", "thrust_max",
                   "thrust_norm", "objective", "isp", "min_distance", "beam_clearance",
                   "alpha_rate_max", "dynamics")


def solution_to_xarray(sol):
    """The solution as an :class:`xarray.Dataset` (module docstring for the layout).

    Raises
    ------
    InputError
        A field holds something without a file form (named in the message).
    """
    from ..results import versions

    N, L = sol.hill.shape[1], sol.alpha.shape[1]
    coords = {"node": ("node", np.arange(sol.t.size, dtype=np.int64)),
              "interval": ("interval", np.arange(sol.alpha.shape[0], dtype=np.int64)),
              "satellite": ("satellite", np.arange(N, dtype=np.int64)),
              "link": ("link", np.arange(L, dtype=np.int64)),
              "state": ("state", list(simio.STATE_NAMES)),
              "state_units": ("state", list(simio.STATE_UNITS)),
              "axis": ("axis", list(simio.AXIS_NAMES))}
    variables = {
        "t": (("node",), sol.t, {"units": "s", "long_name": "node times"}),
        "hill": (("node", "satellite", "state"), sol.hill,
                 {"units": "m (x, y, z), m/s (vx, vy, vz)",
                  "long_name": "Hill-frame node states"}),
        "alpha": (("interval", "link"), sol.alpha,
                  {"units": "N", "long_name": "exchange force on each interval (held)"}),
        "thrust": (("interval", "satellite", "axis"), sol.thrust,
                   {"units": "m/s^2", "long_name": "thrust acceleration on each interval"}),
        "delta_v": (("satellite",), sol.delta_v, {"units": "m/s"}),
    }
    attrs = {simio.FORMAT_ATTR: OCP_FORMAT, simio.VERSION_ATTR: OCP_VERSION,
             "status": sol.status.value, "message": sol.message,
             "objective_value": float(sol.objective),
             "objective_unit": sol.problem.objective_unit() if sol.problem else "",
             "versions": json.dumps(versions())}
    try:
        attrs["fields"] = simio.dumps({k: getattr(sol, k) for k in _SCALAR_FIELDS})
        if sol.problem is not None:
            p = sol.problem
            attrs["problem"] = simio.dumps({k: getattr(p, k) for k in _PROBLEM_FIELDS})
    except TypeError as e:
        raise InputError(f"the solution holds {e}, which has no file form",
                         field="solution") from None
    if sol.problem is not None:
        for prefix, eq in (("start", sol.problem.start), ("target", sol.problem.target)):
            v, a = simio.equilibrium_variables(eq, prefix)
            variables.update(v)
            attrs.update(a)
    return simio.dataset(variables, coords, attrs)


def solution_fields(path):
    """Read a solution file: the keyword arguments of ``ReconfigurationSolution``.

    Raises
    ------
    InputError
        Not a momex_opt reconfiguration solution, a newer format version, a corrupt or
        truncated file, a missing or mistyped variable or attribute (names the file).
    """
    r = simio.read_netcdf(path, OCP_FORMAT, OCP_VERSION)
    r.labels("state", simio.STATE_NAMES)
    r.labels("axis", simio.AXIS_NAMES)
    out = dict(t=r.array("t", ("node",)),
               hill=r.array("hill", ("node", "satellite", "state")),
               alpha=r.array("alpha", ("interval", "link")),
               thrust=r.array("thrust", ("interval", "satellite", "axis")),
               delta_v=r.array("delta_v", ("satellite",)))
    if out["hill"].shape[2] != 6 or out["thrust"].shape[2] != 3:
        r.fail("'hill' must have 6 states and 'thrust' 3 axes")
    if out["alpha"].shape[0] == 0:
        r.fail("dimension 'interval' is empty: a solution has at least one interval")
    if out["t"].size != out["alpha"].shape[0] + 1:
        r.fail(f"{out['t'].size} nodes for {out['alpha'].shape[0]} intervals (expected "
               f"one more node than intervals)")
    try:
        out["status"] = SolveStatus(r.text("status"))
    except ValueError:
        r.fail(f"status {r.ds.attrs['status']!r} is not one of "
               f"{[s.value for s in SolveStatus]}")
    fields = r.json("fields")
    if not isinstance(fields, dict) or set(fields) != set(_SCALAR_FIELDS):
        r.fail(f"attribute 'fields' must hold exactly {sorted(_SCALAR_FIELDS)}")
    for name, (types, what) in _FIELD_TYPES.items():
        v = fields[name]
        if not isinstance(v, types) or (isinstance(v, (bool, np.bool_))
                                        and name != "success"):
            r.fail(f"attribute 'fields': {name!r} = {v!r:.60} is not {what}")
    for name in ("violations", "tolerances", "kkt"):
        for k, v in fields[name].items():
            if not isinstance(k, str) or isinstance(v, (bool, np.bool_)) \
                    or not isinstance(v, (int, float, np.integer, np.floating)):
                r.fail(f"attribute 'fields': {name}[{k!r}] = {v!r:.60} is not a real number")
    if not all(isinstance(h, dict) for h in fields["history"]):
        r.fail("attribute 'fields': 'history' is not a list of records (dicts)")
    out.update(fields)
    out["problem"] = None
    if "problem" in r.ds.attrs:
        pf = r.json("problem")
        if not isinstance(pf, dict) or set(pf) != set(_PROBLEM_FIELDS):
            r.fail(f"attribute 'problem' must hold exactly {sorted(_PROBLEM_FIELDS)}")
        if pf["intervals"] != out["alpha"].shape[0]:
            r.fail(f"the stored problem has intervals = {pf['intervals']!r} but the "
                   f"solution {out['alpha'].shape[0]}")
        start, target = simio.read_equilibrium(r, "start"), simio.read_equilibrium(r, "target")
        try:
            out["problem"] = ReconfigurationProblem(start=start, target=target, **pf)
        except InputError as e:
            r.fail(f"the stored problem is not valid: {e}")
    return out


def solution_to_dataframe(sol):
    """Long form: one row per time, satellite (or link), quantity and axis.

    Node quantities (``position``, ``velocity``) at the node times, interval quantities
    (``thrust``, ``alpha``) at the start time of their interval.

    Returns
    -------
    pandas.DataFrame
        Columns ``time`` (s), ``satellite`` (0-based; ``<NA>`` on link rows),
        ``quantity``, ``axis`` (``"x"``, ``"y"``, ``"z"``; the link ``"i-j"`` for
        alpha, its index without a problem), ``value``, ``unit``. Rows: ``(K+1) 6 N + K (3 N + L)``.
    """
    import pandas as pd

    names = ([f"{i}-{j}" for i, j in np.asarray(sol.problem.start.links)]
             if sol.problem is not None else [str(l) for l in range(sol.alpha.shape[1])])
    t_int = sol.t[:-1]
    blocks = []

    def block(t, values, quantity, axes, unit, per_sat=True):
        T, K, A = values.shape
        sat = np.tile(np.repeat(np.arange(K), A), T) if per_sat else [pd.NA] * (T * K * A)
        blocks.append(pd.DataFrame({
            "time": np.repeat(t, K * A), "satellite": pd.array(sat, dtype="Int64"),
            "quantity": quantity, "axis": np.tile(np.asarray(axes, dtype=object),
                                                  T * K if per_sat else T),
            "value": values.reshape(-1), "unit": unit}))

    block(sol.t, sol.hill[:, :, :3], "position", simio.AXIS_NAMES, "m")
    block(sol.t, sol.hill[:, :, 3:], "velocity", simio.AXIS_NAMES, "m/s")
    block(t_int, sol.thrust, "thrust", simio.AXIS_NAMES, "m/s^2")
    if sol.alpha.shape[1]:
        block(t_int, sol.alpha[:, :, None], "alpha", names, "N", per_sat=False)
    return pd.concat(blocks, ignore_index=True)


#: Planes of the trajectory plot, (horizontal, vertical) Hill axes.
PLANES = {"xy": (1, 0), "xz": (2, 0), "yz": (1, 2)}


def plot_solution(sol, kind="trajectory", ax=None, time="orbits", title=None, plane="xy"):
    """Draw a reconfiguration solution.

    Parameters
    ----------
    sol : ReconfigurationSolution
    kind : {"trajectory", "alpha", "thrust"}
        ``"trajectory"``: the path of each satellite in the Hill x-y plane (along-track
        y horizontal, radial x vertical), start (circle) and end (cross) marked, one
        panel; ``"alpha"``: the held exchange force of each link, one panel;
        ``"thrust"``: the held thrust of each satellite along each Hill axis, three
        panels.
    plane : {"xy", "xz", "yz"}
        Plane of ``"trajectory"`` (``"xy"``: along-track y horizontal, radial x
        vertical; ``"xz"``: z horizontal, x vertical; ``"yz"``: y horizontal, z vertical).
    ax : matplotlib Axes or sequence of three Axes, optional
    time : {"orbits", "s"}
        Time axis of ``"alpha"`` and ``"thrust"``.
    title : str, optional
        Default: status and objective.

    Returns
    -------
    matplotlib.figure.Figure
    """
    simplot.check_kind(kind, KINDS)
    N = sol.hill.shape[1]
    sats = [f"sat {i + 1}" for i in range(N)]
    period = sol.problem.start.orbit.period if sol.problem is not None else None
    if kind != "trajectory" and period is None and time == "orbits":
        time = "s"
    if kind == "trajectory":
        if not isinstance(plane, str) or plane not in PLANES:
            raise InputError(f"plane = {plane!r}: must be one of {tuple(PLANES)}",
                             field="plane")
        h, v = PLANES[plane]
        axes = simplot.panels(ax, 1, kind)
        a = axes[0]
        fh, ph = simplot.si_scale(sol.hill[:, :, h])
        fv, pv = simplot.si_scale(sol.hill[:, :, v])
        for i in range(N):
            line, = a.plot(sol.hill[:, i, h] * fh, sol.hill[:, i, v] * fv, lw=1.0,
                           label=sats[i])
            for k, marker in ((0, "o"), (-1, "x")):
                a.scatter(sol.hill[[k], i, h] * fh, sol.hill[[k], i, v] * fv, marker=marker,
                          color=line.get_color(), s=20, zorder=3)
        names = ("x, radial", "y, along-track", "z, orbit-normal")
        a.set_xlabel(f"{names[h]} ({ph}m)")
        a.set_ylabel(f"{names[v]} ({pv}m)")
    else:
        tx, tlabel = simplot.time_axis(sol.t, period, time)
        if kind == "alpha":
            axes = simplot.panels(ax, 1, kind)
            f, p = simplot.si_scale(sol.alpha)
            names = ([f"link {i + 1}-{j + 1}" for i, j in np.asarray(sol.problem.start.links)]
                     if sol.problem is not None
                     else [f"link {l + 1}" for l in range(sol.alpha.shape[1])])
            for l, name in enumerate(names):
                axes[0].step(tx, np.append(sol.alpha[:, l], sol.alpha[-1, l]) * f,
                             where="post", lw=0.9, label=name)
            axes[0].set_ylabel(f"exchange force $\\alpha$ ({p}N)")
        else:
            axes = simplot.panels(ax, 3, kind)
            for k, a in enumerate(axes):
                f, p = simplot.si_scale(sol.thrust[:, :, k])
                for i in range(N):
                    a.step(tx, np.append(sol.thrust[:, i, k], sol.thrust[-1, i, k]) * f,
                           where="post", lw=0.9, label=sats[i])
                a.set_ylabel(f"{('x, radial', 'y, along-track', 'z, orbit-normal')[k]}\n"
                             f"thrust ({p}m/s$^2$)")
        axes[-1].set_xlabel(tlabel)
    for a in axes:
        simplot.finish(a)
    if axes[0].get_lines():
        axes[0].legend(fontsize=7, loc="best")
    if title is None:
        unit = sol.problem.objective_unit() if sol.problem is not None else ""
        title = f"{sol.status.value}: objective {sol.objective:.4g} {unit}".strip()
    axes[0].set_title(title, fontsize=9)
    fig = axes[0].figure
    if ax is None:
        fig.tight_layout()
    return fig
