"""Figures: formations in the y-z plane (Figs. 2-3) and stable-gain sets.

Every function returns the Figure and leaves the backend alone: inline in a notebook,
Agg (set by ``momex``) on the command line. Unit conversion (gains to units of n^2,
small lengths and accelerations to mm, um, ...) happens here, at the boundary.
"""

import matplotlib
import matplotlib.ticker
import matplotlib.pyplot as plt
import numpy as np

from .formation import chain_equilibrium
from .stability import critical_gain, stable_gains


def plot_formation(equilibrium, ax=None, title=None, arrow_scale=None, dot_scale=None):
    """Draw a formation in the y-z plane as the paper's Figs. 2-3.

    Dot area is proportional to mass; at each end of every link an arrow points away
    from the partner (the repulsive force on that satellite), its length proportional
    to alpha.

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
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 5))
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
    tips = []
    for (i, j), a in zip(eq.links[act], eq.alpha[act]):
        for s, o in ((i, j), (j, i)):
            up = z[s] > z[o]
            y0 = y[s] - shift if up else y[s] + shift
            tip = z[s] + (1 if up else -1) * a * arrow_scale
            ax.annotate("", xy=(y0, tip), xytext=(y0, z[s]), annotation_clip=False,
                        arrowprops=dict(arrowstyle="->", color="tab:red", lw=1.0))
            tips.append((y0, tip))
    if tips:
        t = np.array(tips)
        ax.plot(t[:, 0], t[:, 1], ls="none", marker="none")  # keep arrow tips in view
    ax.scatter(y, z, s=eq.masses * dot_scale, c="k", zorder=3)
    ax.set_xlabel("y, along-track (m)")
    ax.set_ylabel("z, orbit-normal (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    return fig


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
                      label="narrow stable windows, width < n^2/16")
        bound = paper_gain_bound(N, orbit.n) / n2
        eqno = {2: "32", 3: "37"}.get(N, "38")
        ax.axhline(bound, color="tab:blue", ls="--", label=f"paper bound, Eq. ({eqno})")
        ax.set_xscale("log")
        ax.set_xticks([0.2, 0.5, 1, 2, 5])
        ax.get_xaxis().set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.get_xaxis().set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylim(0, top)
        ax.set_xlim(ratios[0], ratios[-1])
        ax.set_xlabel("spacing ratio q (separations d q^i)")
        ax.set_ylabel("K_p / n^2")
        ax.set_title(f"N = {N} equal masses, kd = {kd:g} 1/s")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper center", fontsize=8)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------ Sec. V (Figs. 4-10)
def _inplane(ax, res):
    for i in range(res.equilibrium.nsats):
        ax.plot(res.hill[:, i, 1], res.hill[:, i, 0], lw=0.8, label=f"m{i + 1}")
    ax.set_xlabel("y, along-track (m)")
    ax.set_ylabel("x, radial (m)")
    ax.legend(fontsize=7)


def _zplot(ax, res, idx, style="-", deviation=False):
    for i in idx:
        z = res.hill[:, i, 2] - (res.equilibrium.positions[i, 2] if deviation else 0.0)
        ax.plot(res.orbits, z, style, lw=1.2, label=f"z{i + 1}" + (" - z*" if deviation else ""))
    ax.set_xlabel("time (orbits)")
    ax.set_ylabel("z - z*, out-of-plane deviation (m)" if deviation
                  else "z, out-of-plane (m)")
    ax.legend(fontsize=7)


def plot_section5_case(case, res, analytic_z=None):
    """The figure of one Sec. V case with the paper's panels (Figs. 4-10).

    Parameters
    ----------
    case : momex_opt.section5.Section5Case
        What was run (name, gain in units of n^2, J2 on or off).
    res : SimulationResult
        The run.
    analytic_z : ndarray, shape (ntimes, 2), optional
        Fig. 10 only: Eq. (41)/(43) on the run's times, m.

    Returns
    -------
    matplotlib.figure.Figure
    """
    name = case.name
    if name == "fig4":
        fig, ax = plt.subplots(2, 2, figsize=(10, 7))
        _inplane(ax[0, 0], res)
        ax[0, 0].set_title("a) in-plane motion")
        ax[0, 1].plot(res.orbits, res.thrust[:, 0, 0], label="u_x")
        ax[0, 1].plot(res.orbits, res.thrust[:, 0, 1], label="u_y")
        ax[0, 1].set_xlabel("time (orbits)")
        ax[0, 1].set_ylabel("control acceleration on m1 (m/s^2)")
        ax[0, 1].set_title("b) control effort on m1")
        ax[0, 1].legend(fontsize=7)
        _zplot(ax[1, 0], res, [0])
        ax[1, 0].set_title("c) out-of-plane motion of m1")
        _zplot(ax[1, 1], res, [1])
        ax[1, 1].set_title("d) out-of-plane motion of m2")
    elif name == "fig10":
        fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        for i in range(2):
            ax[i].plot(res.orbits, res.hill[:, i, 2], "-", label=f"z{i + 1} simulation")
            if analytic_z is not None:
                ax[i].plot(res.orbits, analytic_z[:, i], "--", label=f"z{i + 1} Eq. ({41 + 2 * i})")
            ax[i].set_ylabel("z (m)")
            ax[i].legend(fontsize=7)
        ax[1].set_xlabel("time (orbits)")
        ax[0].set_title("Fig. 10 reconfiguration, K_D = 0.5, J2")
    else:
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
        _inplane(ax[0], res)
        ax[0].set_title("a) in-plane motion")
        style = "-." if name in ("fig8", "fig9") else "-"
        _zplot(ax[1], res, range(res.equilibrium.nsats), style,
               deviation=name in ("fig6", "fig7", "fig8"))
        ax[1].set_title("b) out-of-plane motion")
    j2 = "with J2" if res.settings["j2"] else "no J2"
    fig.suptitle(f"{name}: Kp = {case.kp_over_n2} n^2, {j2}, "
                 f"{res.t[-1] / res.equilibrium.orbit.period:.0f} orbits, "
                 f"i = {np.degrees(res.settings['inclination']):.0f} deg")
    fig.tight_layout()
    return fig


# ------------------------------------------------------------ momex simulate
def plot_simulation(res, title=None):
    """A run at a glance: deviations per satellite and axis, thrust, accumulated delta-v.

    Five panels against time in orbits: the Hill-frame deviation from the nominal
    position along x (radial), y (along-track) and z (orbit-normal), m, one line per
    satellite; the thrust magnitude of each satellite, m/s^2; the accumulated thruster
    delta-v of each satellite, m/s.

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
        for i in range(res.equilibrium.nsats):
            ax[k].plot(res.orbits, dev[:, i, k], lw=0.9, label=f"sat {i + 1}")
        ax[k].set_ylabel(f"{names[k]}\ndeviation (m)")
    for i in range(res.equilibrium.nsats):
        ax[3].plot(res.orbits, np.linalg.norm(res.thrust[:, i, :], axis=1), lw=0.9,
                   label=f"sat {i + 1}")
        ax[4].plot(res.orbits, res.delta_v_history[:, i], lw=0.9, label=f"sat {i + 1}")
    ax[3].set_ylabel("thrust |u|\n(m/s$^2$)")
    ax[4].set_ylabel("accumulated\n$\\Delta v$ (m/s)")
    ax[4].set_xlabel("time (orbits)")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.yaxis.get_major_formatter().set_useOffset(False)
    ax[0].legend(fontsize=7, ncol=min(res.equilibrium.nsats, 5), loc="upper right")
    if title:
        ax[0].set_title(title)
    fig.tight_layout()
    return fig


def plot_reconfiguration(solution, title=None):
    """A reconfiguration optimum against time: Hill positions, exchange forces, thrust.

    Five panels sharing the time axis (orbits): x, y, z of each satellite (m); alpha of
    each link (N, with ``alpha_max`` dashed and the target's alpha dotted); the thrust
    norm of each satellite (m/s^2, the problem's ``thrust_norm``, with ``thrust_max``).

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
        for i in range(p.nsats):
            ax.plot(t, solution.hill[:, i, k], label=f"sat {i}")
        ax.set_ylabel(f"{name} (m)")
        ax.ticklabel_format(axis="y", useOffset=False)
    axes[0].legend(fontsize="small", ncol=min(p.nsats, 6))
    ax = axes[3]
    for l, (i, j) in enumerate(p.start.links):
        line, = ax.step(t, np.append(solution.alpha[:, l], solution.alpha[-1, l]),
                        where="post", label=f"link {i}-{j}")
        ax.axhline(p.target.alpha[l], color=line.get_color(), ls=":", lw=0.8)
        if p.alpha_max is not None:
            ax.axhline(p.alpha_max[l], color=line.get_color(), ls="--", lw=0.8)
    ax.set_ylabel("alpha (N)")
    ax.legend(fontsize="small", ncol=min(p.nlinks, 6),
              title="dashed: alpha_max, dotted: target" if p.alpha_max is not None
              else "dotted: target alpha")
    ax = axes[4]
    thr = solution.thrust
    norm = np.abs(thr).sum(axis=2) if p.thrust_norm == "axis" else np.linalg.norm(thr, axis=2)
    for i in range(p.nsats):
        ax.step(t, np.append(norm[:, i], norm[-1, i]), where="post", label=f"sat {i}")
    if p.thrust_max is not None:
        ax.axhline(p.thrust_max, color="k", ls="--", lw=0.8, label="thrust_max (per axis)"
                   if p.thrust_norm == "axis" else "thrust_max")
    ax.set_ylabel("|a| (m/s^2)" if p.thrust_norm == "l2" else "|a_x|+|a_y|+|a_z| (m/s^2)")
    ax.legend(fontsize="small", ncol=min(p.nsats + 1, 6))
    ax.set_xlabel("t (orbits)")
    fig.suptitle(title or "Reconfiguration")
    fig.tight_layout()
    return fig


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
    return fig
