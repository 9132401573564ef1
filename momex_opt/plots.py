"""Figures: formations in the y-z plane (Figs. 2-3) and stable-gain sets.

Every function returns the Figure and leaves the backend alone: inline in a notebook,
Agg (set by ``momex``) on the command line. Unit conversion (gains to units of n^2,
small lengths and accelerations to mm, um, ...) happens here, at the boundary.
"""

import matplotlib
import matplotlib.lines
import matplotlib.ticker
import matplotlib.pyplot as plt
import numpy as np

from .formation import chain_equilibrium
from .sim.plotting import si_scale
from .stability import critical_gain, stable_gains


def _unit_scale(values, unit):
    """The factor and prefixed unit that show ``values`` with readable tick labels.

    The one rule of the package's figures (:func:`momex_opt.sim.plotting.si_scale`): the
    SI prefix that brings the largest finite magnitude into [1, 1000), so tick labels
    need neither an offset nor a power-of-ten multiplier; factor 1 for all-zero or
    non-finite data.

    Parameters
    ----------
    values : array_like
        The data in SI units (any shape).
    unit : str
        The SI unit, e.g. ``"m"``, ``"N"``, ``"m/s$^2$"``.

    Returns
    -------
    factor : float
        Multiply the data by it.
    label : str
        The prefixed unit, e.g. ``"mm"``.
    """
    factor, prefix = si_scale(values)
    return factor, prefix + unit


def _plain_ticks(fig):
    """No offset (``+1e1``) and no multiplier (``1e-7``) on any linear axis of ``fig``."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            fmt = axis.get_major_formatter()
            if isinstance(fmt, matplotlib.ticker.ScalarFormatter):
                fmt.set_useOffset(False)
                fmt.set_scientific(False)
    return fig


def _nice_below(value):
    """The largest 1, 2 or 5 times a power of ten that is <= ``value`` (> 0)."""
    exp = np.floor(np.log10(value))
    for mant in (5.0, 2.0, 1.0):
        if mant * 10.0**exp <= value * (1 + 1e-12):
            return mant * 10.0**exp
    return 10.0**exp


def _key_masses(masses, rtol=1e-9):
    """One to three masses of the formation for the size key: min, (median), max.

    Masses within ``rtol`` of each other (rounding of Eq. (9)) count as one.
    """
    m = np.sort(np.asarray(masses, dtype=float))
    u = [m[0]]
    for v in m[1:]:
        if v - u[-1] > rtol * m[-1]:
            u.append(v)
    if len(u) > 3:
        mid = u[int(np.argmin(np.abs(np.array(u[1:-1]) - np.median(m)))) + 1]
        u = [u[0], mid, u[-1]]
    return np.array(u)


def plot_formation(equilibrium, ax=None, title=None, arrow_scale=None, dot_scale=None):
    """Draw a formation in the y-z plane as the paper's Figs. 2-3, with keys.

    Dot area is proportional to mass; at each end of every link an arrow points away
    from the partner (the repulsive force on that satellite), its length proportional
    to alpha, drawn above the dots. A legend gives the dot area of two or three of the
    formation's masses (kg) and a reference arrow gives the length of a round force
    (N, with an SI prefix), the largest 1-2-5 value not above the largest alpha.

    Parameters
    ----------
    equilibrium : Equilibrium
    ax : matplotlib Axes, optional
    title : str, optional
    arrow_scale : float, optional
        Arrow length per newton, m/N (default: longest arrow = 30 % of the formation size).
    dot_scale : float, optional
        Marker area per kg, pt^2/kg (default: heaviest satellite = 120 pt^2).

    Returns
    -------
    matplotlib.figure.Figure
    """
    eq = equilibrium
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7.5, 5))
    else:
        fig = ax.figure
    y, z = eq.positions[:, 1], eq.positions[:, 2]
    size = max(np.ptp(y), np.ptp(z), 1e-9)
    act = eq.alpha > 0
    amax = float(eq.alpha.max(initial=0.0))
    if arrow_scale is None:
        longest = min(0.3 * size, 0.9 * float(eq.separations[act].min(initial=size)))
        arrow_scale = longest / amax if amax > 0 else 0.0
    if dot_scale is None:
        dot_scale = 120.0 / eq.masses.max()
    shift = 0.012 * size      # upward arrows left of the dot, downward ones right
    base, force = [], []
    for (i, j), a in zip(eq.links[act], eq.alpha[act]):
        for s, o in ((i, j), (j, i)):
            up = z[s] > z[o]
            base.append((y[s] - shift if up else y[s] + shift, z[s]))
            force.append(a if up else -a)
    dots = ax.scatter(y, z, s=eq.masses * dot_scale, c="k", zorder=3)
    if base and arrow_scale > 0:
        base, force = np.array(base), np.array(force)
        arrows = ax.quiver(base[:, 0], base[:, 1], np.zeros_like(force), force,
                           angles="xy", scale_units="xy", scale=1.0 / arrow_scale,
                           color="tab:red", width=0.004, headwidth=4, headlength=5,
                           headaxislength=4.5, zorder=dots.get_zorder() + 1)
        # keep the arrow tips in view (quiver does not autoscale to them)
        ax.plot(base[:, 0], base[:, 1] + force * arrow_scale, ls="none", marker="none")
        ref = _nice_below(amax)
        factor, unit = _unit_scale(ref, "N")
        ax.quiverkey(arrows, 1.04, 0.06, ref, f"{ref * factor:g} {unit} force", angle=90,
                     labelpos="E", coordinates="axes", color="tab:red")
    keys = [matplotlib.lines.Line2D([], [], ls="none", marker="o", color="k",
                                    markersize=float(np.sqrt(m * dot_scale)),
                                    label=f"{m:.4g} kg") for m in _key_masses(eq.masses)]
    ax.legend(handles=keys, title="mass", loc="upper left", bbox_to_anchor=(1.02, 1.0),
              borderaxespad=0.0, labelspacing=1.2, borderpad=0.8, frameon=False)
    ax.set_xlabel("y, along-track (m)")
    ax.set_ylabel("z, orbit-normal (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    if own:
        fig.tight_layout()
    return _plain_ticks(fig)


def plot_stable_gain_sets(orbit, ratios=None, nsats=(3, 5), kd=0.0, mass=1000.0, spacing=10.0):
    """Exact stable-gain sets of equal-mass chains with unequal spacing vs the paper's bound.

    For each N, the separations are geometric, ``spacing * q**i`` (q on the horizontal
    axis, log scale); q = 1 is the equal spacing of Eq. (37)/(38). Shaded: the exact
    set from :func:`~momex_opt.stability.stable_gains` (Lyapunov with kd = 0);
    solid line: :func:`~momex_opt.stability.critical_gain`; dashed: Eq. (37)/(38).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .stability import paper_gain_bound

    if ratios is None:
        ratios = np.geomspace(0.2, 5.0, 121)
    n2 = orbit.n**2
    fig, axes = plt.subplots(1, len(nsats), figsize=(5.5 * len(nsats), 4.5), squeeze=False)
    for ax, N in zip(axes[0], nsats):
        crit, wins = [], []
        for q in ratios:
            eq = chain_equilibrium([mass] * N, spacing * q ** np.arange(N - 1), orbit)
            crit.append(critical_gain(eq) / n2)
            wins += [(q, lo / n2, hi / n2) for lo, hi in stable_gains(eq, kd=kd) if hi < np.inf]
        crit = np.array(crit)
        top = 1.25 * crit.max()
        ax.fill_between(ratios, crit, top, color="tab:green", alpha=0.3, lw=0,
                        label="stable set (exact)")
        ax.plot(ratios, crit, "k-", lw=1.2, label="exact critical gain")
        if wins:
            w = np.array(wins)
            ax.vlines(w[:, 0], w[:, 1], w[:, 2] + 0.004 * top, color="darkgreen", lw=2.5,
                      label="narrow stable windows, width < $n^2/16$")
        bound = paper_gain_bound(N, orbit.n) / n2
        eqno = {2: "32", 3: "37"}.get(N, "38")
        ax.axhline(bound, color="tab:blue", ls="--", label=f"paper bound, Eq. ({eqno})")
        ax.set_xscale("log")
        ax.set_xticks([0.2, 0.5, 1, 2, 5])
        ax.get_xaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.get_xaxis().set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylim(0, top)
        ax.set_xlim(ratios[0], ratios[-1])
        ax.set_xlabel(r"spacing ratio $q$ (separations $d\,q^i$)")
        ax.set_ylabel("$K_p / n^2$")
        ax.set_title(f"$N$ = {N} equal masses, $k_d$ = {kd:g} 1/s")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper center", fontsize=8)
    fig.tight_layout()
    return _plain_ticks(fig)


# ------------------------------------------------------------ Sec. V (Figs. 4-10)
#: cases whose z panels show absolute z: Fig. 5 (the pair switches to the mirrored
#: equilibrium) and Fig. 10 (the reconfiguration moves z by 10 m and 100 m)
_ABSOLUTE_Z = ("fig5", "fig10")


def _inplane(ax, res):
    """In-plane motion as the deviation from the nominal position (y*, x* = 0)."""
    dev = res.deviation[:, :, :2]
    factor, unit = _unit_scale(dev, "m")
    for i in range(res.equilibrium.nsats):
        ax.plot(factor * dev[:, i, 1], factor * dev[:, i, 0], lw=0.8, label=f"$m_{i + 1}$")
    ax.set_xlabel(f"$y - y^*$, along-track deviation ({unit})")
    ax.set_ylabel(f"$x - x^*$, radial deviation ({unit})")
    ax.legend(fontsize=7)


def _zplot(ax, res, idx, style="-", deviation=True):
    """z of satellites ``idx`` against time: the deviation z - z* (scaled) or absolute z."""
    idx = list(idx)
    z = res.hill[:, idx, 2]
    if deviation:
        z = z - res.equilibrium.positions[idx, 2]
        factor, unit = _unit_scale(z, "m")
    else:
        factor, unit = 1.0, "m"
    for col, i in enumerate(idx):
        ax.plot(res.orbits, factor * z[:, col], style, lw=1.2,
                label=f"$z_{i + 1} - z_{i + 1}^*$" if deviation else f"$z_{i + 1}$")
    ax.set_xlabel("time (orbits)")
    ax.set_ylabel(f"$z - z^*$, out-of-plane deviation ({unit})" if deviation
                  else f"$z$, out-of-plane ({unit})")
    ax.legend(fontsize=7)


def plot_section5_case(case, res, analytic_z=None):
    """The figure of one Sec. V case with the paper's panels (Figs. 4-10).

    Small motions are drawn as deviations from the nominal positions, in m or with an
    SI prefix (mm, µm) so that tick labels need no offset: in-plane always; z except in
    Fig. 5 (absolute z: the pair switches to the mirrored equilibrium) and Fig. 10
    (absolute z of the reconfiguration, with a third panel for simulation minus
    Eq. (41)/(43) when ``analytic_z`` is given).

    Parameters
    ----------
    case : momex_opt.section5.Section5Case
        What was run (name, gain in units of n^2, J2 on or off).
    res : SimulationResult
        The run.
    analytic_z : ndarray, shape (ntimes, 2), optional
        Fig. 10 only: Eq. (41)/(43) on the run's times, m (the nominal z before the
        switch), as :func:`momex_opt.section5.fig10_analytic` returns it.

    Returns
    -------
    matplotlib.figure.Figure
    """
    name = case.name
    if name == "fig4":
        fig, ax = plt.subplots(2, 2, figsize=(10, 7))
        _inplane(ax[0, 0], res)
        ax[0, 0].set_title("a) in-plane motion")
        u = res.thrust[:, 0, :2]
        factor, unit = _unit_scale(u, "m/s$^2$")
        ax[0, 1].plot(res.orbits, factor * u[:, 0], label="$u_x$")
        ax[0, 1].plot(res.orbits, factor * u[:, 1], label="$u_y$")
        ax[0, 1].set_xlabel("time (orbits)")
        ax[0, 1].set_ylabel(f"control acceleration on $m_1$ ({unit})")
        ax[0, 1].set_title("b) control effort on $m_1$")
        ax[0, 1].legend(fontsize=7)
        _zplot(ax[1, 0], res, [0])
        ax[1, 0].set_title("c) out-of-plane motion of $m_1$")
        _zplot(ax[1, 1], res, [1])
        ax[1, 1].set_title("d) out-of-plane motion of $m_2$")
    elif name == "fig10":
        ratios = (1.0, 1.0) if analytic_z is None else (1.0, 1.0, 0.8)
        fig, ax = plt.subplots(len(ratios), 1, figsize=(8, 7), sharex=True,
                               gridspec_kw={"height_ratios": ratios})
        for i in range(2):
            ax[i].plot(res.orbits, res.hill[:, i, 2], "-", label=f"$z_{i + 1}$ simulation")
            if analytic_z is not None:
                ax[i].plot(res.orbits, analytic_z[:, i], "--",
                           label=f"$z_{i + 1}$ Eq. ({41 + 2 * i})")
            ax[i].set_ylabel(f"$z_{i + 1}$, out-of-plane (m)")
            ax[i].legend(fontsize=7)
        if analytic_z is not None:
            diff = res.hill[:, :2, 2] - analytic_z
            factor, unit = _unit_scale(diff, "m")
            for i in range(2):
                ax[2].plot(res.orbits, factor * diff[:, i],
                           label=f"$z_{i + 1}$ simulation - Eq. ({41 + 2 * i})")
            ax[2].set_ylabel(f"simulation - analytic ({unit})")
            ax[2].legend(fontsize=7)
        ax[-1].set_xlabel("time (orbits)")
        ax[0].set_title("Fig. 10 reconfiguration, $K_D$ = 0.5, J2")
    else:
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
        _inplane(ax[0], res)
        ax[0].set_title("a) in-plane motion")
        style = "-." if name in ("fig8", "fig9") else "-"
        _zplot(ax[1], res, range(res.equilibrium.nsats), style,
               deviation=name not in _ABSOLUTE_Z)
        ax[1].set_title("b) out-of-plane motion")
    for a in fig.axes:
        a.grid(True, alpha=0.3)
    j2 = "with J2" if res.settings["j2"] else "no J2"
    fig.suptitle(f"{name}: $K_p$ = {case.kp_over_n2} $n^2$, {j2}, "
                 f"{res.t[-1] / res.equilibrium.orbit.period:.0f} orbits, "
                 f"i = {np.degrees(res.settings['inclination']):.0f} deg")
    fig.tight_layout()
    return _plain_ticks(fig)


# ------------------------------------------------------------ momex simulate
def plot_simulation(res, title=None):
    """A run at a glance: deviations per satellite and axis, thrust, accumulated delta-v.

    Five panels against time in orbits: the Hill-frame deviation from the nominal
    position along x (radial), y (along-track) and z (orbit-normal), one line per
    satellite; the thrust magnitude of each satellite; the accumulated thruster
    delta-v of each satellite. Each panel is in its SI unit (m, m/s^2, m/s) or with the
    prefix (mm, µm, ...) that gives tick labels without an offset.

    Parameters
    ----------
    res : SimulationResult
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    dev = res.deviation
    names = ("x, radial", "y, along-track", "z, orbit-normal")
    for k in range(3):
        factor, unit = _unit_scale(dev[:, :, k], "m")
        for i in range(res.equilibrium.nsats):
            ax[k].plot(res.orbits, factor * dev[:, i, k], lw=0.9, label=f"sat {i + 1}")
        ax[k].set_ylabel(f"{names[k]}\ndeviation ({unit})")
    thrust = np.linalg.norm(res.thrust, axis=2)
    f_thrust, u_thrust = _unit_scale(thrust, "m/s$^2$")
    f_dv, u_dv = _unit_scale(res.delta_v_history, "m/s")
    for i in range(res.equilibrium.nsats):
        ax[3].plot(res.orbits, f_thrust * thrust[:, i], lw=0.9, label=f"sat {i + 1}")
        ax[4].plot(res.orbits, f_dv * res.delta_v_history[:, i], lw=0.9,
                   label=f"sat {i + 1}")
    ax[3].set_ylabel(f"thrust $|u|$\n({u_thrust})")
    ax[4].set_ylabel(f"accumulated\n$\\Delta v$ ({u_dv})")
    ax[4].set_xlabel("time (orbits)")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].legend(fontsize=7, ncol=min(res.equilibrium.nsats, 5), loc="upper right")
    if title:
        ax[0].set_title(title)
    fig.tight_layout()
    return _plain_ticks(fig)


def plot_reconfiguration(solution, title=None):
    """A reconfiguration optimum against time: Hill positions, exchange forces, thrust.

    Five panels sharing the time axis (orbits): x, y, z of each satellite (an axis on
    which start and target agree, such as x = 0, as the deviation from that common
    nominal); alpha of each link (with ``alpha_max`` dashed and the target's alpha
    dotted); the thrust norm of each satellite (the problem's ``thrust_norm``, with
    ``thrust_max``). SI units, or with the prefix (mm, mN, µm/s^2, ...) that gives
    tick labels without an offset.

    Parameters
    ----------
    solution : momex_opt.ocp.ReconfigurationSolution
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    p = solution.problem
    period = 2 * np.pi / p.n
    t = solution.t / period
    fig, axes = plt.subplots(5, 1, figsize=(8, 12), sharex=True)
    for k, name in enumerate("xyz"):
        ax = axes[k]
        nominal = p.start.positions[:, k]
        if np.allclose(nominal, p.target.positions[:, k], rtol=0, atol=1e-9):
            q = solution.hill[:, :, k] - nominal
            factor, unit = _unit_scale(q, "m")
            ax.set_ylabel(f"${name} - {name}^*$, deviation ({unit})")
        else:
            q, factor = solution.hill[:, :, k], 1.0
            ax.set_ylabel(f"${name}$ (m)")
        for i in range(p.nsats):
            ax.plot(t, factor * q[:, i], label=f"sat {i}")
    axes[0].legend(fontsize="small", ncol=min(p.nsats, 6))
    ax = axes[3]
    levels = [solution.alpha, p.target.alpha]
    if p.alpha_max is not None:
        levels.append(p.alpha_max)
    factor, unit = _unit_scale(np.concatenate([np.ravel(v) for v in levels]), "N")
    for l, (i, j) in enumerate(p.start.links):
        line, = ax.step(t, factor * np.append(solution.alpha[:, l], solution.alpha[-1, l]),
                        where="post", label=f"link {i}-{j}")
        ax.axhline(factor * p.target.alpha[l], color=line.get_color(), ls=":", lw=0.8)
        if p.alpha_max is not None:
            ax.axhline(factor * p.alpha_max[l], color=line.get_color(), ls="--", lw=0.8)
    ax.set_ylabel(rf"$\alpha$ ({unit})")
    ax.legend(fontsize="small", ncol=min(p.nlinks, 6),
              title="dashed: alpha_max, dotted: target" if p.alpha_max is not None
              else "dotted: target alpha")
    ax = axes[4]
    thr = solution.thrust
    norm = np.abs(thr).sum(axis=2) if p.thrust_norm == "axis" else np.linalg.norm(thr, axis=2)
    factor, unit = _unit_scale(norm if p.thrust_max is None
                               else np.append(np.ravel(norm), p.thrust_max), "m/s$^2$")
    for i in range(p.nsats):
        ax.step(t, factor * np.append(norm[:, i], norm[-1, i]), where="post",
                label=f"sat {i}")
    if p.thrust_max is not None:
        ax.axhline(factor * p.thrust_max, color="k", ls="--", lw=0.8,
                   label="thrust_max (per axis)" if p.thrust_norm == "axis" else "thrust_max")
    ax.set_ylabel(f"$|a|$ ({unit})" if p.thrust_norm == "l2"
                  else f"$|a_x|+|a_y|+|a_z|$ ({unit})")
    ax.legend(fontsize="small", ncol=min(p.nsats + 1, 6))
    ax.set_xlabel("t (orbits)")
    fig.suptitle(title or "Reconfiguration")
    fig.tight_layout()
    return _plain_ticks(fig)


def plot_trade(rows, title=None):
    """Propellant of the optimum against the manoeuvre duration.

    Parameters
    ----------
    rows : list of dict
        ``duration_orbits``, ``propellant_kg_m_s``, ``success`` per solve; failed solves
        are drawn as crosses at zero (no solution).
    """
    fig, ax = plt.subplots(figsize=(6, 4))
    ok = [r for r in rows if r["success"]]
    ax.plot([r["duration_orbits"] for r in ok], [r["propellant_kg_m_s"] for r in ok], "o-",
            label="optimum (solved)")
    bad = [r for r in rows if not r["success"]]
    if bad:
        ax.plot([r["duration_orbits"] for r in bad], [0.0] * len(bad), "rx",
                label="not solved")
    ax.set_xlabel("duration (orbits)")
    ax.set_ylabel(r"propellant $\sum_i m_i \Delta v_i$ (kg m/s)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _plain_ticks(fig)
