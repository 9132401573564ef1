"""Figures of a :class:`~momex_opt.sim.SimulationResult` (``SimulationResult.plot``).

Each kind returns the matplotlib :class:`~matplotlib.figure.Figure` it drew on:

``"deviation"``
    Hill-frame deviation from the nominal positions (``equilibrium.positions``), three
    panels x (radial), y (along-track), z (orbit-normal), one line per satellite.
``"alpha"``
    Exchange force of each link, N, one panel, one line per link.
``"thrust"``
    Thruster acceleration of each satellite along each Hill axis, three panels.
``"delta_v"``
    Accumulated thruster delta-v of each satellite, m/s, one panel.

Values are shown with an SI prefix chosen from their largest magnitude (mm, µN, ...)
so that tick labels need no offset or power-of-ten text. The time axis is in orbits
of the reference (``time="orbits"``) or seconds (``time="s"``). The helpers here are
shared with :mod:`momex_opt.ocp` for the reconfiguration plots.
"""

import math

import numpy as np

from ..exceptions import InputError

#: Plot kinds of :meth:`SimulationResult.plot`.
KINDS = ("deviation", "alpha", "thrust", "delta_v")
#: Time axes.
TIME_UNITS = ("orbits", "s")
_PREFIX = {-9: "n", -6: "µ", -3: "m", 0: "", 3: "k", 6: "M"}
_AXIS_LABELS = ("x, radial", "y, along-track", "z, orbit-normal")


def si_scale(values):
    """``(factor, prefix)`` that brings the largest finite ``|values|`` into [1, 1000).

    ``prefix`` is an SI prefix (``"m"``, ``"µ"``, ...) or, beyond nano and mega, a
    power of ten in mathtext followed by a space. Returns ``(1.0, "")`` for all-zero or
    non-finite data.
    """
    v = np.asarray(values, dtype=float)
    v = np.abs(v[np.isfinite(v)])
    top = float(v.max()) if v.size else 0.0
    if top == 0.0:
        return 1.0, ""
    # clamped so that 10**-e stays a finite float for subnormal data (top < 1e-308)
    e = max(3 * math.floor(math.log10(top) / 3), -300)
    return 10.0 ** -e, _PREFIX.get(e, f"$10^{{{e}}}$ ")


def finish(ax):
    """Grid, and plain tick labels without offset or multiplier text."""
    ax.grid(True, alpha=0.3)
    ax.ticklabel_format(axis="both", style="plain", useOffset=False)


def panels(ax, count, kind):
    """A list of ``count`` Axes: new ones in a new figure for ``ax=None``, else the
    given Axes (one, or a sequence of ``count``)."""
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes

    if ax is None:
        fig, axes = plt.subplots(count, 1, figsize=(8, 2.4 * count + 0.8), sharex=True,
                                 squeeze=False)
        return list(axes[:, 0])
    axes = [ax] if isinstance(ax, Axes) else list(np.ravel(np.asarray(ax, dtype=object)))
    if len(axes) != count or not all(isinstance(a, Axes) for a in axes):
        raise InputError(f"ax = {ax!r}: plot kind {kind!r} draws {count} panel(s); give "
                         f"{'an Axes' if count == 1 else f'a sequence of {count} Axes'} "
                         f"or None", field="ax")
    return axes


def check_kind(kind, kinds):
    if not isinstance(kind, str) or kind not in kinds:
        raise InputError(f"kind = {kind!r}: must be one of {kinds}", field="kind")


def time_axis(t, period, time):
    """(values, label) of the time axis."""
    if not isinstance(time, str) or time not in TIME_UNITS:
        raise InputError(f"time = {time!r}: must be one of {TIME_UNITS}", field="time")
    if time == "orbits":
        return np.asarray(t) / period, f"time (orbits of {period:.0f} s)"
    return np.asarray(t), "time (s)"


def run_title(settings, n):
    """A title from a run's ``settings``: controller and gains in units of n^2 and n
    (mathtext) when the run knows them, J2 and the inclination."""
    parts = []
    ctrl = settings.get("controller")
    if ctrl:
        parts.append(str(ctrl))
    for key, unit, power in (("kp", "n^2", 2), ("kd", "n", 1)):
        g = settings.get(key)
        if g is None:
            continue
        try:
            g = np.atleast_1d(np.asarray(g, dtype=float)).ravel() / n ** power
        except (TypeError, ValueError):      # a loaded file's settings: not numbers
            continue
        if g.size == 0:
            continue
        text = f"{g[0]:.3g}" if np.all(g == g[0]) else \
            "(" + ", ".join(f"{v:.3g}" for v in g) + ")"
        sym = "K_p" if key == "kp" else "K_d"
        parts.append(f"${sym} = {text}\\,{unit}$")
    if "j2" in settings:
        parts.append("J2" if settings["j2"] else "no J2")
    inc = settings.get("inclination")
    if isinstance(inc, (int, float, np.integer, np.floating)) and not isinstance(inc, bool):
        parts.append(f"$i = {math.degrees(inc):.4g}^\\circ$")
    return ", ".join(parts) if parts else None


def plot_simulation(res, kind="deviation", ax=None, time="orbits", title=None):
    """Draw one kind of figure of a simulation result (module docstring).

    Parameters
    ----------
    res : SimulationResult
    kind : {"deviation", "alpha", "thrust", "delta_v"}
    ax : matplotlib Axes or sequence of Axes, optional
        Where to draw: one Axes for ``"alpha"`` and ``"delta_v"``, three for
        ``"deviation"`` and ``"thrust"``; None makes a new figure.
    time : {"orbits", "s"}
        Unit of the time axis.
    title : str, optional
        Title of the first panel; default built from ``res.settings``
        (:func:`run_title`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    check_kind(kind, KINDS)
    eq = res.equilibrium
    tx, tlabel = time_axis(res.t, eq.orbit.period, time)
    sats = [f"sat {i + 1}" for i in range(eq.nsats)]
    if kind in ("deviation", "thrust"):
        data, unit, what = ((res.deviation, "m", "deviation") if kind == "deviation"
                            else (res.thrust, "m/s$^2$", "thrust"))
        axes = panels(ax, 3, kind)
        for k, a in enumerate(axes):
            f, p = si_scale(data[:, :, k])
            for i in range(eq.nsats):
                a.plot(tx, data[:, i, k] * f, lw=0.9, label=sats[i])
            a.set_ylabel(f"{_AXIS_LABELS[k]}\n{what} ({p}{unit})")
    elif kind == "alpha":
        axes = panels(ax, 1, kind)
        f, p = si_scale(res.alpha)
        for l, (i, j) in enumerate(np.asarray(eq.links)):
            axes[0].plot(tx, res.alpha[:, l] * f, lw=0.9, label=f"link {i + 1}-{j + 1}")
        axes[0].set_ylabel(f"exchange force $\\alpha$ ({p}N)")
    else:
        axes = panels(ax, 1, kind)
        f, p = si_scale(res.delta_v_history)
        for i in range(eq.nsats):
            axes[0].plot(tx, res.delta_v_history[:, i] * f, lw=0.9, label=sats[i])
        axes[0].set_ylabel(f"accumulated $\\Delta v$ ({p}m/s)")
    for a in axes:
        finish(a)
    axes[-1].set_xlabel(tlabel)
    if axes[0].get_lines():
        axes[0].legend(fontsize=7, ncol=min(len(axes[0].get_lines()), 5), loc="best")
    title = run_title(res.settings, eq.n) if title is None else title
    if title:
        axes[0].set_title(title, fontsize=9)
    fig = axes[0].figure
    if ax is None:
        fig.tight_layout()
    return fig
