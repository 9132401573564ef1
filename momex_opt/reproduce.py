"""``momex reproduce``: the paper's cases end to end, written to a new results folder.

The equilibria of every problem file, their exact stability analysis against the
paper's bounds, the numbers quoted in Secs. II-IV recomputed beside the paper's
values, Figs. 2a-c and 3 plus the exact stable-gain sets of unequally spaced chains,
and (unless skipped) the nonlinear simulations of Sec. V, Figs. 4-10
(:func:`momex_opt.section5.reproduce_section5`), optionally with the inclination and
J2 gain studies.
"""

from pathlib import Path
import time

import numpy as np

from . import plots
from .exceptions import InputError
from .formation import chain_equilibrium
from .linear import inplane_matrices
from .orbit import Orbit
from .problems import default_problems_dir, load_problem, problem_seeds
from .progress import get_logger, progress as progress_bar
from .reconfiguration import reconfiguration_response
from .results import (file_record, next_free_path, save_figure, staged_run_dir, write_json,
                      write_manifest)
from .section5 import QUICK_ORBITS, QUICK_RTOL, reproduce_section5, section5_case
from .stability import critical_gain, paper_gain_bound, stability_report, stable_gains

log = get_logger("reproduce")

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
                # gains that print alike (4.01, 4.0100001) or repeat get numbered names
                path = next_free_path(Path(folder) / f"{problem.name}_kp{kp / n2:g}n2"
                                      f".certificate.json")
                cert.save(path, overwrite=True)     # fills the reserved, empty name
                row["file"] = path.name
        out.append(row)
    return out


def printed_value(text):
    """A number as the paper prints it, and half a unit of its last printed digit.

    ``"0.013"`` -> ``(0.013, 0.0005)``, ``"5.1e-6"`` -> ``(5.1e-06, 5e-08)``: the paper's
    printed precision, the tolerance of a check against a rounded value.
    """
    from decimal import Decimal

    d = Decimal(text)
    return float(d), float(Decimal(5).scaleb(d.as_tuple().exponent - 1))


#: Basis of the tolerance of checks against rounded printed values.
PRINTED_PRECISION = "the paper's printed precision (half a unit of its last digit)"


def paper_check(quantity, source, value, paper, tolerance, basis, relative=False,
                expected_to_agree=True):
    """One row of :func:`paper_checks`: a computed value beside the paper's, within a tolerance.

    Parameters
    ----------
    quantity, source : str
        What is compared, and where the paper states it.
    value, paper : float or list of float
        Computed value(s) and the paper's (same shape).
    tolerance : float
        Largest accepted ``|value - paper|`` (absolute), or ``|value - paper| / |paper|``
        with ``relative``.
    basis : str
        Why this tolerance (:data:`PRINTED_PRECISION`, or a stated reason).
    expected_to_agree : bool
        False for checks that show where a bound stops holding.

    Returns
    -------
    dict
        ``quantity, source, value, paper, tolerance, tolerance_kind, tolerance_basis,
        error, agrees, expected_to_agree``; ``error`` is the largest absolute (or
        relative) difference, ``agrees`` is ``error <= tolerance``.
    """
    v, pp = np.asarray(value, dtype=float), np.asarray(paper, dtype=float)
    err = np.abs(v - pp)
    if relative:
        err = err / np.abs(pp)
    err = float(err.max())
    return {"quantity": quantity, "source": source, "value": value, "paper": paper,
            "tolerance": float(tolerance), "tolerance_kind": "relative" if relative
            else "absolute", "tolerance_basis": basis, "error": err,
            "agrees": bool(err <= tolerance), "expected_to_agree": bool(expected_to_agree)}


#: Relative tolerance of the closed-form critical gains against the eigenvalue test.
CLOSED_FORM_RTOL = 1e-9
CLOSED_FORM_BASIS = ("closed form against the exact eigenvalue test: equal up to rounding; "
                     "1e-9 relative is far above the eigensolver's error at N <= 10")
#: Absolute tolerance of the Eq. (41)/(43) final positions, m.
FINAL_POSITION_ATOL = 1e-6


def paper_checks():
    """Numbers quoted in Secs. II-IV, recomputed beside the paper's, each with its
    tolerance and the tolerance's basis (see :func:`paper_check`)."""
    rows = []
    o = Orbit(radius=6800e3)
    n2 = o.n**2
    pair = chain_equilibrium([1000.0, 100.0], [110.0], o, y=10.0)
    p, tol = printed_value("0.013")
    rows.append(paper_check("alpha_12 of Eq. (45), N", "Sec. V after Eq. (45)",
                            float(pair.alpha[0]), p, tol, PRINTED_PRECISION))
    p, tol = printed_value("5.1e-6")
    rows.append(paper_check("minimum Kp of Eq. (45) case, 1/s^2", "Eq. (32), Sec. V",
                            critical_gain(pair), p, tol, PRINTED_PRECISION))
    for alt in (160e3, 2000e3):
        p, tol = printed_value("1")      # "about 1 uN/kg/m" from 160 to 2000 km
        rows.append(paper_check(f"exchange rate at {alt / 1e3:.0f} km, uN/kg/m",
                                "Sec. II.B.3", Orbit.from_altitude(alt).exchange_rate * 1e6,
                                p, tol, PRINTED_PRECISION + ": the paper says about 1"))
    p, tol = printed_value("0.005")
    rows.append(paper_check("exchange rate in GEO, uN/kg/m", "Sec. II.B.3",
                            Orbit(radius=42164e3).exchange_rate * 1e6, p, tol,
                            PRINTED_PRECISION))
    A, _ = inplane_matrices(pair)
    ev = np.linalg.eigvals(A / o.n)
    cplx = ev[np.abs(ev.real) > 0.5]
    (pr, tol), (pi, _) = printed_value("1.12"), printed_value("0.87")
    rows.append(paper_check("Eq. (27) complex roots, units of n", "text under Eq. (27)",
                            [float(np.abs(cplx.real).max()), float(np.abs(cplx.imag).max())],
                            [pr, pi], tol, PRINTED_PRECISION))
    for N in range(2, 11):
        eq = chain_equilibrium([1000.0] * N, [10.0] * (N - 1), o)
        rows.append(paper_check(f"critical Kp/n^2, N = {N} equal masses and spacing",
                                {2: "Eq. (32)", 3: "Eq. (37)"}.get(N, "Eq. (38)"),
                                critical_gain(eq) / n2, paper_gain_bound(N, o.n) / n2,
                                CLOSED_FORM_RTOL, CLOSED_FORM_BASIS, relative=True))
    # unequal spacing: where Eq. (37) stops being sufficient
    eq3 = chain_equilibrium([1000.0] * 3, [10.0, 30.0], o)
    rows.append(paper_check("critical Kp/n^2, three equal masses, spacing 10 m / 30 m",
                            "Eq. (37), outside its validity (unequal spacing)",
                            critical_gain(eq3) / n2, paper_gain_bound(3, o.n) / n2,
                            CLOSED_FORM_RTOL, CLOSED_FORM_BASIS, relative=True,
                            expected_to_agree=False))
    # Eq. (41)/(43) settle on z1f = 20 m, z2f = -m1 z1f / m2 = -200 m (Eq. 9; Fig. 10)
    t = np.array([40 * o.period])
    m1, m2, z1f = 1000.0, 100.0, 20.0
    z1, z2 = reconfiguration_response(t, 10.0, z1f, m1, m2, o.n, 0.5)
    rows.append(paper_check("Eq. (41)/(43) final positions z1, z2, m", "Sec. V, Fig. 10",
                            [float(z1[0]), float(z2[0])], [z1f, -m1 * z1f / m2],
                            FINAL_POSITION_ATOL,
                            "the targets are exact (Eq. 9); after 40 orbits the closed "
                            "form's transient (3.5e-7 m at 5 orbits, K_D = 0.5) is gone, "
                            "so 1e-6 m only allows for rounding"))
    return rows


#: Reconfiguration files :func:`reproduce` solves, with the intervals of a full and of a
#: ``quick`` run (None: the file's; False: not in a quick run). The Fig. 2 reshaping
#: needs its file's 120 intervals (its bounds sit 4 cm below the target's distances,
#: and the curvature margin between nodes grows as the interval squared) and ~1 min,
#: so a quick run leaves it out (docs/reconfiguration.md).
RECONFIGURATION_CASES = {"reconf_eq45_pair": (None, 40), "reconf_eq45_pair_offset": (None, 40),
                         "reconf_eq45_fast": (None, 40), "reconf_eq47_five": (40, 20),
                         "reconf_fig2_pairs": (None, False)}
#: What a quick run says it left out of the reconfiguration cases.
QUICK_SKIPS = ["reconf_fig2_pairs (quick; ~1 min per solve)", "the trade curve",
               "file intervals (40, five craft 20)"]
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
        JSON-ready results, the list of figure names written into ``folder``, the
        reconfiguration files read (``files``) and those not found (``missing``, also
        logged as a warning and listed in ``skipped``), the read files
        :func:`~momex_opt.results.file_record` taken as read (``inputs``) and their
        random seeds (``seeds``, ``{"<name>.<table>.seed": value}``).
    """
    import dataclasses

    import numpy as np

    from .ocp import solve_reconfiguration
    from .problems import load_reconfiguration
    from .sim import PDController, ReconfigurationController, simulate

    say = progress or log.info
    out = {"quick": bool(quick), "cases": {}, "figures": [], "files": [], "inputs": [],
           "seeds": {}, "missing": [],
           "skipped": list(QUICK_SKIPS) if quick else []}
    sols = {}
    for name, (full, short) in progress_bar(RECONFIGURATION_CASES.items(),
                                            total=len(RECONFIGURATION_CASES),
                                            desc="reconfiguration", unit="case"):
        if quick and short is False:
            continue
        path = Path(rdir) / f"{name}.toml"
        if not path.exists():
            out["cases"][name] = {"missing": str(path)}
            out["missing"].append(name)
            continue
        f = load_reconfiguration(path)
        out["files"].append(str(path))
        out["inputs"].append(file_record(path))     # as read, for the manifest
        out["seeds"].update({f"{name}.{k}": v for k, v in (problem_seeds(path) or {}).items()})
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
    if out["missing"]:      # a --problems folder without them: said, and recorded as skipped
        text = (f"reconfiguration files not in {rdir}, not solved: "
                + ", ".join(f"{n}.toml" for n in out["missing"]))
        log.warning(text)
        out["skipped"].append(text)
    sol = sols.get("reconf_eq45_pair_offset")
    if sol is not None and sol.success:
        p = sol.problem
        n = p.n
        z1f = float(p.target.positions[0, 2])
        paper = {}
        for kp in progress_bar((4.01, 8.0), desc="Eq. (39) + PD", unit="run"):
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
        for d in progress_bar(TRADE_DURATIONS, desc="trade curve", unit="solve"):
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


#: Durations of the MPC-vs-PD comparison, orbits: (full run, quick run).
MPC_ORBITS = (10.0, 1.0)


def section5_verdict(name, fom, quick):
    """The growth criterion's verdict on one Sec. V run, marked when the run was shortened.

    Parameters
    ----------
    name : str
        ``"fig4"`` ... ``"fig10"``.
    fom : dict
        Its figures of merit (``unstable_by_growth_criterion``, ``duration_s``).
    quick : bool
        The run was a ``quick`` one (shorter, looser tolerance).

    Returns
    -------
    str
        ``"unstable (growth criterion, 30 orbits)"`` / ``"bounded (growth criterion, 30
        orbits)"``; a quick run: ``"bounded (quick: 8 orbits at rtol 1e-09, the full run
        takes 30 at rtol 1e-10; not a stability verdict)"``.
    """
    case = section5_case(name)
    ran = fom["duration_s"] / case.equilibrium.orbit.period
    word = "unstable" if fom.get("unstable_by_growth_criterion") else "bounded"
    if not quick or ran >= case.orbits * (1 - 1e-9):
        return f"{word} (growth criterion, {ran:.3g} orbits)"
    return (f"{word} (quick: {ran:.3g} orbits at rtol {QUICK_RTOL:g}, the full run takes "
            f"{case.orbits:g} at rtol 1e-10; not a stability verdict)")


def skipped_parts(simulation=True, quick=False, inclination_study=False, gain_study=False,
                  optimization=True):
    """What a :func:`reproduce` run with these switches leaves out, in words."""
    out = []
    if not simulation:
        out.append("Sec. V nonlinear simulations, Figs. 4-10 (--no-simulation)")
        out.append("MPC vs the paper's PD (needs the simulations)")
    elif quick:
        out.append(f"full-length Sec. V runs: {QUICK_ORBITS:g} orbits at rtol {QUICK_RTOL:g} "
                   f"instead of 30 at 1e-10 (Fig. 10 keeps its 5): quick verdicts are not "
                   f"stability verdicts")
        out.append(f"MPC vs PD over {MPC_ORBITS[0]:g} orbits: {MPC_ORBITS[1]:g} orbit only")
    if simulation and not inclination_study:
        out.append("inclination study (--inclination-study)")
    if simulation and not gain_study:
        out.append("J2 gain study (--gain-study)")
    if not optimization:
        out.append("minimum-propellant reconfiguration (--no-optimization)")
    elif quick:
        out.append("reconf_fig2_pairs, the reconfiguration trade curve and the file "
                   "intervals (quick: 40, five craft 20)")
    return out


def reproduce(out="results", problems_dir=None, progress=None, simulation=True,
              quick=False, inclination_study=False, gain_study=False, optimization=True,
              call=None):
    """Run every case and write ``out/reproduce-<timestamp>/``.

    Parameters
    ----------
    out : str or Path
        Parent folder for the new results folder (created if missing).
    problems_dir : str or Path, optional
        Folder of ``*.toml`` problem files. Default: the paper's files shipped with the
        package (:func:`momex_opt.problems.default_problems_dir`, the repository's
        ``problems/``).
    progress : callable or None
        Called with one line of text per step (default: logged at INFO level to the
        ``momex_opt.reproduce`` logger). Progress bars (:mod:`momex_opt.progress`) show
        the steps on a terminal.
    simulation : bool
        Run the Sec. V nonlinear simulations (Figs. 4-10, about half a minute).
    quick : bool
        Shorter simulations (smoke test). Its verdicts say so, and ``summary.json``
        and ``manifest.json`` record ``quick`` and the parts skipped
        (:func:`section5_verdict`, :func:`skipped_parts`).
    inclination_study, gain_study : bool
        Also run the inclination study (12 more runs) and the bisection for the
        critical gain with J2 (several minutes), see
        :func:`momex_opt.section5.reproduce_section5`.
    optimization : bool
        Solve the reconfiguration files of ``problems_dir/reconfiguration``
        (:func:`reconfiguration_cases`).
    call : str or list of str, optional
        The command recorded in ``manifest.json`` (the CLI passes ``sys.argv``);
        default: this call written out.

    Returns
    -------
    pathlib.Path
        The results folder, holding ``summary.json``, ``manifest.json`` (provenance:
        :func:`momex_opt.results.build_manifest`) and the PNG figures.

    Raises
    ------
    InputError
        ``problems_dir`` holds no ``*.toml`` files.
    """
    say = progress or log.info
    pdir = default_problems_dir() if problems_dir is None else Path(problems_dir)
    files = sorted(pdir.glob("*.toml"))
    if not files:
        raise InputError(f"problems_dir = {str(pdir)!r}: no *.toml problem files there "
                         f"(pass --problems DIR, or leave it out for the paper's files)",
                         field="problems_dir")
    switches = dict(simulation=simulation, quick=quick, inclination_study=inclination_study,
                    gain_study=gain_study, optimization=optimization)
    if call is None:
        call = "reproduce(" + ", ".join(
            [f"out={str(out)!r}", f"problems_dir={str(pdir)!r}"]
            + [f"{k}={v!r}" for k, v in switches.items()]) + ")"
    skipped = skipped_parts(**switches)
    started, t0 = time.time(), time.perf_counter()
    steps = ["paper checks", "problem files", "stable gain sets"] + \
        (["Sec. V simulations", "MPC vs PD"] if simulation else []) + \
        (["reconfiguration"] if optimization else [])
    with staged_run_dir(out, "reproduce") as (tmp, holder), \
            progress_bar(total=len(steps), desc="reproduce", unit="step") as bar:
        def step(name):
            bar.set_postfix_str(name, refresh=False)

        step("paper checks")
        summary = {"quick": bool(quick), "skipped": skipped, "paper_checks": paper_checks(),
                   "problems": {}, "figures": []}
        checks = summary["paper_checks"]
        bad = [r["quantity"] for r in checks if r["agrees"] != r["expected_to_agree"]]
        say(f"paper checks: {len(checks) - len(bad)} of {len(checks)} as expected"
            + (f"; UNEXPECTED: {'; '.join(bad)}" if bad else "")
            + f" ({sum(not r['expected_to_agree'] for r in checks)} show where a bound "
              f"stops holding)")
        bar.update()
        step("problem files")
        seeds, inputs = {}, []
        for f in progress_bar(files, desc="problem files", unit="file"):
            p = load_problem(f)
            inputs.append(file_record(f))        # as read, not as it is when the run ends
            for k, v in (problem_seeds(f) or {}).items():
                seeds[f"{p.name}.{k}"] = v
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
        bar.update()
        step("stable gain sets")
        o = Orbit(radius=6800e3)
        save_figure(plots.plot_stable_gain_sets(o), tmp / "stable_gain_sets.png")
        summary["figures"].append("stable_gain_sets.png")
        bar.update()
        if simulation:
            step("Sec. V simulations")
            say("Sec. V nonlinear simulations (Figs. 4-10)"
                + (" (quick: shortened, verdicts are not stability verdicts)" if quick else "")
                + (", inclination study" if inclination_study else "")
                + (", J2 gain study (several minutes)" if gain_study else "") + " ...")
            sec5 = reproduce_section5(str(tmp), quick=quick, study_inclination=inclination_study,
                                      gain_study=gain_study)
            summary["section5"] = sec5
            summary["figures"] += sorted(p.name for p in tmp.glob("fig[0-9]*.png")
                                         if p.name not in summary["figures"])
            for case, fom in sec5.items():
                if isinstance(fom, dict) and "kp_over_n2" in fom:
                    fom["verdict"] = section5_verdict(case, fom, quick)
                    say(f"  {case}: Kp = {fom['kp_over_n2']:g} n^2, J2 "
                        f"{'on' if fom['j2'] else 'off'}: {fom['verdict']}")
            bar.update()

            # --- MPC against the paper's PD (issue 10 item 4; docs/mpc.md, same settings) ---
            step("MPC vs PD")
            from .mpc.comparison import compare_mpc_pd
            from .section5 import eq45_case, eq47_case
            mpc_orbits = MPC_ORBITS[1] if quick else MPC_ORBITS[0]
            say(f"MPC vs the paper's PD, Eq. (45) and (47), {mpc_orbits:g} orbit(s), J2 ...")
            cmp = compare_mpc_pd({"eq45": (*eq45_case(), (4.01, 8.0)),
                                  "eq47": (*eq47_case(), (13.01,))},
                                 orbits=mpc_orbits, quick=quick, progress=say)
            write_json(tmp / "mpc_comparison.json", cmp.to_dict())
            save_figure(cmp.plot(), tmp / "mpc_comparison.png")
            summary["figures"].append("mpc_comparison.png")
            summary["mpc_comparison"] = {"file": "mpc_comparison.json", "orbits": mpc_orbits,
                                         "quick": quick}
            bar.update()
            # --- end of the MPC comparison ---

        # --- minimum-propellant reconfiguration (issue 9; docs/reconfiguration.md) ---
        reconf_files = []
        if optimization:
            step("reconfiguration")
            say("minimum-propellant reconfiguration (SCP on the exact model) ...")
            summary["reconfiguration"] = reconfiguration_cases(
                tmp, pdir / "reconfiguration", quick=quick, progress=say)
            summary["figures"] += summary["reconfiguration"]["figures"]
            skipped += [x for x in summary["reconfiguration"]["skipped"]
                        if x.startswith("reconfiguration files not in")]
            reconf_files = summary["reconfiguration"].pop("inputs")
            seeds.update(summary["reconfiguration"].pop("seeds"))
            bar.update()
        # --- end of the reconfiguration cases ---
        summary["elapsed_s"] = time.perf_counter() - t0
        write_json(tmp / "summary.json", summary)
        write_manifest(tmp, call, problem_files=[*inputs, *reconf_files], seeds=seeds or None,
                       started=started, extra={"quick": bool(quick), "skipped": skipped,
                                               "switches": switches,
                                               "problems_dir": str(pdir)})
    return holder["path"]
