"""``momex reproduce``: the paper's cases end to end, written to a new results folder.

The equilibria of every problem file, their exact stability analysis against the
paper's bounds, the numbers quoted in Secs. II-IV recomputed beside the paper's
values, Figs. 2a-c and 3 plus the exact stable-gain sets of unequally spaced chains,
and (unless skipped) the nonlinear simulations of Sec. V, Figs. 4-10
(:func:`momex_opt.section5.reproduce_section5`), optionally with the inclination and
J2 gain studies.
"""

import math
from pathlib import Path
import time

import numpy as np

from . import plots
from .formation import chain_equilibrium
from .linear import inplane_matrices
from .orbit import Orbit
from .problems import load_problem
from .reconfiguration import reconfiguration_response
from .results import save_figure, staged_run_dir, write_json
from .section5 import reproduce_section5
from .stability import critical_gain, paper_gain_bound, stability_report, stable_gains
from .exceptions import InputError

FIGURES = {  # problem file stem -> (figure file, title)
    "fig2a_circle_pairs": ("fig2a_circle_pairs.png", "Fig. 2a: circular formation of pairs"),
    "fig2b_random_pairs": ("fig2b_random_pairs.png", "Fig. 2b: pairs at random heights"),
    "fig2c_multi_circle_pairs": ("fig2c_multi_circle_pairs.png", "Fig. 2c: several circles"),
    "fig3_five_chains": ("fig3_five_chains.png", "Fig. 3: five chains of five"),
}


def gain_verdicts(problem):
    """For each gain of the problem: inside the exact stable set? and an eigenvalue check.

    The eigenvalue check (spectral abscissa of the full 4N model, in units of n) is
    run for N <= 200.
    """
    eq = problem.equilibrium
    n = eq.n
    sets = stable_gains(eq, kd=problem.kd, along_track=problem.along_track)
    out = []
    for kp in problem.kp:
        inside = any(lo < kp < hi for lo, hi in sets)
        row = {"kp_per_s2": kp, "kp_n2": kp / n**2, "stable_exact": inside}
        if eq.nsats <= 200:
            A, _ = inplane_matrices(eq, kp, problem.kd, problem.along_track)
            row["max_real_eig_n"] = float(np.linalg.eigvals(A / n).real.max())
        out.append(row)
    return out


def gain_certificates(problem, folder=None):
    """A Lyapunov certificate for each gain of the problem, or the reason there is none.

    Uses :func:`momex_opt.certify` (modal blocks for these uniform gains; kd = 0 gives at
    best a marginal, ``"lyapunov"`` certificate). Each certificate found is re-checked by
    ``verify()`` and, when ``folder`` is given, saved there as
    ``<problem>_kp<value>n2.certificate.json``. Only for absolute along-track control
    (the relative variant has a neutral drift mode and no certificate).
    """
    from .certify import NotCertifiable, certify
    eq = problem.equilibrium
    n2 = eq.n**2
    out = []
    if problem.along_track != "absolute":
        return out
    for kp in problem.kp:
        row = {"kp_n2": kp / n2, "kd_per_s": problem.kd}
        try:
            cert = certify(eq, kp, problem.kd, name=problem.name)
        except NotCertifiable as e:
            row.update(certified=False, reason=str(e))
        else:
            row.update(certified=bool(cert.verify()), kind=cert.kind,
                       decay_rate_per_s=cert.decay_rate, model_hash=cert.model_hash)
            if folder is not None:
                name = f"{problem.name}_kp{kp / n2:g}n2.certificate.json"
                cert.save(Path(folder) / name)
                row["file"] = name
        out.append(row)
    return out


def paper_checks():
    """Numbers quoted in Secs. II-IV, recomputed. ``paper`` is the paper's printed value."""
    rows = []
    o = Orbit(radius=6800e3)
    n2 = o.n**2
    pair = chain_equilibrium([1000.0, 100.0], [110.0], o, y=10.0)
    rows.append({"quantity": "alpha_12 of Eq. (45), N", "source": "Sec. V after Eq. (45)",
                 "paper": 0.013, "computed": float(pair.alpha[0]),
                 "agrees": round(float(pair.alpha[0]), 3) == 0.013})
    kc = critical_gain(pair)
    rows.append({"quantity": "minimum Kp of Eq. (45) case, 1/s^2", "source": "Eq. (32), Sec. V",
                 "paper": 5.1e-6, "computed": kc, "agrees": round(kc, 7) == 5.1e-6})
    for alt in (160e3, 2000e3):
        r = Orbit.from_altitude(alt).exchange_rate * 1e6
        rows.append({"quantity": f"exchange rate at {alt / 1e3:.0f} km, uN/kg/m",
                     "source": "Sec. II.B.3", "paper": 1.0, "computed": r,
                     "agrees": 0.5 < r < 1.5})
    g = Orbit(radius=42164e3).exchange_rate * 1e6
    rows.append({"quantity": "exchange rate in GEO, uN/kg/m", "source": "Sec. II.B.3",
                 "paper": 0.005, "computed": g, "agrees": round(g, 3) == 0.005})
    A, _ = inplane_matrices(pair)
    ev = np.linalg.eigvals(A / o.n)
    cplx = ev[np.abs(ev.real) > 0.5]
    rows.append({"quantity": "Eq. (27) complex roots, units of n", "source": "text under Eq. (27)",
                 "paper": [1.12, 0.87],
                 "computed": [float(np.abs(cplx.real).max()), float(np.abs(cplx.imag).max())],
                 "agrees": bool(np.allclose(np.round([np.abs(cplx.real).max(),
                                                       np.abs(cplx.imag).max()], 2), [1.12, 0.87]))})
    for N in range(2, 11):
        eq = chain_equilibrium([1000.0] * N, [10.0] * (N - 1), o)
        kcn = critical_gain(eq) / n2
        pb = paper_gain_bound(N, o.n) / n2
        rows.append({"quantity": f"critical Kp/n^2, N = {N} equal masses and spacing",
                     "source": {2: "Eq. (32)", 3: "Eq. (37)"}.get(N, "Eq. (38)"),
                     "paper": pb, "computed": kcn, "agrees": math.isclose(kcn, pb, rel_tol=1e-9)})
    # unequal spacing: where Eq. (37) stops being sufficient
    eq3 = chain_equilibrium([1000.0] * 3, [10.0, 30.0], o)
    k3 = critical_gain(eq3) / n2
    rows.append({"quantity": "critical Kp/n^2, three equal masses, spacing 10 m / 30 m",
                 "source": "Eq. (37), outside its validity (unequal spacing)", "paper": 6.0,
                 "computed": k3, "agrees": math.isclose(k3, 6.0, rel_tol=1e-9),
                 "expected_to_agree": False})
    # Eq. (41)/(43) settle on z1f = 20 m, z2f = -200 m (Fig. 10)
    t = np.array([40 * o.period])
    z1, z2 = reconfiguration_response(t, 10.0, 20.0, 1000.0, 100.0, o.n, 0.5)
    rows.append({"quantity": "Eq. (41)/(43) final positions z1, z2, m", "source": "Sec. V, Fig. 10",
                 "paper": [20.0, -200.0], "computed": [float(z1[0]), float(z2[0])],
                 "agrees": bool(np.allclose([z1[0], z2[0]], [20.0, -200.0], atol=1e-6))})
    for r in rows:
        r.setdefault("expected_to_agree", True)
    return rows


#: Reconfiguration files :func:`reproduce` solves, with the intervals of a full and of a
#: ``quick`` run (None: the file's). The Fig. 2 reshaping is left out: its distance
#: constraints make the solve take minutes (docs/reconfiguration.md).
RECONFIGURATION_CASES = {"reconf_eq45_pair": (None, 40), "reconf_eq45_pair_offset": (None, 40),
                         "reconf_eq45_fast": (None, 40), "reconf_eq47_five": (40, 20)}
#: Durations (orbits) of the propellant-versus-duration trade of the fast case.
TRADE_DURATIONS = (0.22, 0.25, 0.3, 0.4, 0.5)


def reconfiguration_cases(folder, rdir, quick=False, progress=None):
    """Solve the reconfiguration files, compare with Eq. (39) + PD, trade duration.

    For each of :data:`RECONFIGURATION_CASES`: the optimum (its ``summary()``, a figure
    ``reconf_<name>.png``). For the offset case, the paper's way flown in the simulator
    for the same orbit without J2 (Eq. 39 with K_D = 0.5 on alpha, PD at 4.01 n^2 and
    8 n^2 on the thrusters): propellant (kg m/s, Euclidean thrust norm) and terminal
    error, beside the optimum's. For the fast case, the optimum's propellant against the
    duration (``TRADE_DURATIONS``, 40 intervals each; skipped with ``quick``).

    Returns
    -------
    dict
        JSON-ready results and the list of figure names written into ``folder``.
    """
    import dataclasses

    import numpy as np

    from .ocp import solve_reconfiguration
    from .problems import load_reconfiguration
    from .sim import PDController, ReconfigurationController, simulate

    say = progress or (lambda *_: None)
    out = {"quick": bool(quick), "cases": {}, "figures": [],
           "skipped": ["reconf_fig2_pairs (minutes per solve; docs/reconfiguration.md)"]
           + (["the trade curve", "file intervals (40, five craft 20)"] if quick else [])}
    sols = {}
    for name, (full, short) in RECONFIGURATION_CASES.items():
        path = Path(rdir) / f"{name}.toml"
        if not path.exists():
            out["cases"][name] = {"missing": str(path)}
            continue
        f = load_reconfiguration(path)
        k = short if quick else full
        prob = f.problem if k is None else dataclasses.replace(f.problem, intervals=k)
        sol = solve_reconfiguration(prob)
        sols[name] = sol
        out["cases"][name] = {"title": f.title, "intervals": prob.intervals,
                              **sol.summary()}
        fig = f"{name}.png"
        save_figure(plots.plot_reconfiguration(sol, title=f.title), Path(folder) / fig)
        out["figures"].append(fig)
        say(f"  {name}: {sol.headline()}")
    sol = sols.get("reconf_eq45_pair_offset")
    if sol is not None and sol.success:
        p = sol.problem
        n = p.n
        z1f = float(p.target.positions[0, 2])
        paper = {}
        for kp in (4.01, 8.0):
            res = simulate(p.start, t_span=p.duration, j2=False, reference_start="circular",
                           perturbation=p.initial_deviation,
                           controller=[PDController(kp * n ** 2, target=p.target.positions),
                                       ReconfigurationController(z_final=z1f, damping=0.5)])
            prop = float((p.start.masses * res.delta_v).sum())
            paper[f"{kp:g}"] = {
                "propellant_kg_m_s": prop, "ratio_to_optimum": prop / sol.objective,
                "terminal_error_m": float(np.abs(res.hill[-1, :, :3]
                                                 - p.target.positions).max()),
                "success": bool(res.success)}
            say(f"  Eq. (39) + PD {kp:g} n^2: {prop:.4g} kg m/s "
                f"({prop / sol.objective:.3g} x the optimum)")
        out["eq39_pd_comparison"] = {"optimum_kg_m_s": sol.objective, "pd": paper,
                                     "note": "PD flown continuously, J2 off, one orbit"}
    fast = sols.get("reconf_eq45_fast")
    if fast is not None and not quick:
        trade = []
        for d in TRADE_DURATIONS:
            prob = dataclasses.replace(fast.problem, duration=d * fast.problem.start.orbit.period,
                                       intervals=40)
            s = solve_reconfiguration(prob)
            trade.append({"duration_orbits": d, "success": bool(s.success),
                          "status": s.status.value, "propellant_kg_m_s": s.objective})
        out["trade"] = trade
        save_figure(plots.plot_trade(trade, title="Fast reconfiguration: propellant vs "
                                     "duration (alpha_max, thrust_max bound)"),
                    Path(folder) / "reconf_trade.png")
        out["figures"].append("reconf_trade.png")
    return out


def reproduce(out="results", problems_dir="problems", progress=print, simulation=True,
              quick=False, inclination_study=False, gain_study=False, optimization=True):
    """Run every case and write ``out/reproduce-<timestamp>/``.

    Parameters
    ----------
    out : str or Path
        Parent folder for the new results folder (created if missing).
    problems_dir : str or Path
        Folder of ``*.toml`` problem files (default ``problems`` in the current folder).
    progress : callable or None
        Called with one line of text per step.
    simulation : bool
        Run the Sec. V nonlinear simulations (Figs. 4-10, about half a minute).
    quick : bool
        Shorter simulations (smoke test).
    inclination_study, gain_study : bool
        Also run the inclination study (12 more runs) and the bisection for the
        critical gain with J2 (several minutes), see
        :func:`momex_opt.section5.reproduce_section5`.
    optimization : bool
        Solve the reconfiguration files of ``problems_dir/reconfiguration``
        (:func:`reconfiguration_cases`).

    Returns
    -------
    pathlib.Path
        The results folder, holding ``summary.json`` and the PNG figures.
    """
    say = progress or (lambda *_: None)
    pdir = Path(problems_dir)
    files = sorted(pdir.glob("*.toml"))
    if not files:
        raise InputError(f"problems_dir = {str(pdir)!r}: no *.toml problem files there "
                         f"(run from the repository root or pass --problems)",
                         field="problems_dir")
    t0 = time.perf_counter()
    with staged_run_dir(out, "reproduce") as (tmp, holder):
        summary = {"paper_checks": paper_checks(), "problems": {}, "figures": []}
        checks = summary["paper_checks"]
        bad = [r["quantity"] for r in checks if r["agrees"] != r["expected_to_agree"]]
        say(f"paper checks: {len(checks) - len(bad)} of {len(checks)} as expected"
            + (f"; UNEXPECTED: {'; '.join(bad)}" if bad else "")
            + f" ({sum(not r['expected_to_agree'] for r in checks)} show where a bound "
              f"stops holding)")
        for f in files:
            p = load_problem(f)
            eq = p.equilibrium
            entry = {"source": p.source, "title": p.title,
                     "equilibrium": eq.to_dict() if eq.nsats <= 100 else
                     {"nsats": eq.nsats, "alpha_N": eq.alpha.tolist()},
                     "stability": stability_report(eq, kd=p.kd, along_track=p.along_track).summary(),
                     "gains": gain_verdicts(p)}
            if p.kp and eq.nsats <= 1000:
                (tmp / "certificates").mkdir(exist_ok=True)
                entry["certificates"] = gain_certificates(p, tmp / "certificates")
                for g, c in zip(entry["gains"], entry["certificates"]):
                    if c["certified"] and not g["stable_exact"]:
                        raise AssertionError(f"{p.name}: certificate at kp = {c['kp_n2']} n^2 "
                                             f"outside the exact stable set")
            summary["problems"][p.name] = entry
            say(f"{p.name}: N = {eq.nsats}, critical Kp = "
                f"{entry['stability']['critical_gain_n2']:.4f} n^2")
            if p.name in FIGURES:
                name, title = FIGURES[p.name]
                save_figure(plots.plot_formation(eq, title=title), tmp / name)
                summary["figures"].append(name)
        o = Orbit(radius=6800e3)
        save_figure(plots.plot_stable_gain_sets(o), tmp / "stable_gain_sets.png")
        summary["figures"].append("stable_gain_sets.png")
        if simulation:
            say("Sec. V nonlinear simulations (Figs. 4-10)"
                + (", inclination study" if inclination_study else "")
                + (", J2 gain study (several minutes)" if gain_study else "") + " ...")
            sec5 = reproduce_section5(str(tmp), quick=quick, study_inclination=inclination_study,
                                      gain_study=gain_study)
            summary["section5"] = sec5
            summary["figures"] += sorted(p.name for p in tmp.glob("fig[0-9]*.png")
                                         if p.name not in summary["figures"])
            for case, fom in sec5.items():
                if isinstance(fom, dict) and "kp_over_n2" in fom:
                    say(f"  {case}: Kp = {fom['kp_over_n2']:g} n^2, J2 {'on' if fom['j2'] else 'off'}"
                        + (", unstable" if fom.get("unstable_by_growth_criterion") else ", bounded"))

        # --- MPC against the paper's PD (issue 10 item 4; docs/mpc.md, same settings) ---
        if simulation:
            from .mpc.comparison import compare_mpc_pd
            from .section5 import eq45_case, eq47_case
            mpc_orbits = 1.0 if quick else 10.0
            say(f"MPC vs the paper's PD, Eq. (45) and (47), {mpc_orbits:g} orbit(s), J2 ...")
            cmp = compare_mpc_pd({"eq45": (*eq45_case(), (4.01, 8.0)),
                                  "eq47": (*eq47_case(), (13.01,))},
                                 orbits=mpc_orbits, quick=quick, progress=say)
            write_json(tmp / "mpc_comparison.json", cmp.to_dict())
            save_figure(cmp.plot(), tmp / "mpc_comparison.png")
            summary["figures"].append("mpc_comparison.png")
            summary["mpc_comparison"] = {"file": "mpc_comparison.json", "orbits": mpc_orbits,
                                         "quick": quick}
        # --- end of the MPC comparison ---

        # --- minimum-propellant reconfiguration (issue 9; docs/reconfiguration.md) ---
        if optimization:
            say("minimum-propellant reconfiguration (SCP on the exact model) ...")
            summary["reconfiguration"] = reconfiguration_cases(
                tmp, pdir / "reconfiguration", quick=quick, progress=say)
            summary["figures"] += summary["reconfiguration"]["figures"]
        # --- end of the reconfiguration cases ---
        summary["elapsed_s"] = time.perf_counter() - t0
        write_json(tmp / "summary.json", summary)
    say(f"wrote {holder['path']}")
    return holder["path"]
