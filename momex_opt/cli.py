"""The ``momex`` command line.

::

    momex [-v | -q] COMMAND ...
    momex equilibrium FILE [--json]
    momex stability FILE [--kd KD] [--along-track {absolute,relative}] [--json]
    momex reproduce [--out DIR] [--problems DIR] [--no-simulation] [--no-optimization] [--quick]
                    [--inclination-study] [--gain-study]
    momex certify FILE (--kp KP [KP ...] | --kp-n2 K [K ...]) [--kd KD] [--decay-rate S]
                  [--method {auto,modal,lmi}] [--solver NAME] [--out CERT.json] [--force]
    momex verify CERT.json [--json]
    momex simulate FILE [--controller {pd,none,mpc}] [--kp-n2 X] [--kd-n Y] [--orbits T]
                   [--j2 | --no-j2] [--inclination-deg I] [--out DIR]
    momex reconfigure FILE [--intervals K] [--out DIR] [--quiet]
    momex campaign FILE [--workers W] [--scheduler ADDRESS] [--out DIR] [--resume] [--quiet]

``-v/--verbose`` logs debug messages, ``-q/--quiet`` only warnings and errors and no
progress bars (default: progress messages on standard error, bars on a terminal).
Requested output (tables, JSON, ``wrote PATH``) goes to standard output.

Every results folder (``reproduce``, ``simulate``, ``reconfigure``) holds a
``manifest.json`` (:func:`momex_opt.results.build_manifest`: the command line, problem
file hashes, seeds, wall time, versions, git commit).

``certify`` writes one verified certificate (a new file; ``--force`` replaces an
existing one atomically) for the problem file's formation under uniform (one value) or
per-satellite (N values) PD gains, with the run's provenance in the certificate's
informational ``stats["provenance"]`` (not part of the checked claim). It prints which
method and solver ran; ``--solver`` with ``--method modal`` is refused (the modal
route is closed form, numpy only). Without ``--kp``/``--kp-n2`` the file's
``[control]`` kp is used when it is a single value or one per satellite (a file listing
gains to study asks you to pick).
``verify`` needs numpy only (no cvxpy).

``simulate`` flies the problem file's formation and perturbation in the nonlinear J2
simulation under the file's ``[controller]`` (default: PD from ``[control]``), flags
overriding the file, and writes ``summary.json``, ``trajectory.npz`` and
``simulation.png`` into a new folder ``OUT/simulate-<problem>-<timestamp>``.

``reconfigure`` loads a reconfiguration file (docs/reconfiguration_files.md), solves the
minimum-propellant manoeuvre and writes a new folder ``OUT/FILESTEM-YYYYmmdd-HHMMSS``
holding ``solution.json`` (solution and problem summaries, convergence history),
``trajectory.npz`` (t, hill, alpha, thrust, masses, links; SI) and ``trajectory.png``.
A solver failure still writes the folder (the evidence) and exits 1.

``reproduce`` reads the paper's problem files shipped with the package
(:func:`momex_opt.problems.default_problems_dir`) unless ``--problems DIR`` is given.

Exit status 0 on success (certified, verified), 1 when refused (no certificate, a
failed check, a file that is not a certificate), a solver failed or a campaign run
raised an error (its status ``error``; the campaign folder is still written), 2 on bad input
(the message names the field and the rule; a missing file included), 141
(128 + SIGPIPE) when the reader of standard output went away (``momex ... | head``:
no traceback), 128 + signal number when interrupted.
"""

import argparse
import json
import logging
import math
import os
from pathlib import Path
import signal
import sys
import threading

import numpy as np

from . import __version__
from .exceptions import CertificateError, InputError, MomexError
from .problems import load_problem, problem_seeds
from .progress import LOGGER_NAME, set_progress
from .results import _clean
from .stability import stability_report


def _table(headers, rows):
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[k]) for r in cells) for k in range(len(headers))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _shown(text):
    """``text`` fit for a figure or a terminal: a file name that is not UTF-8 (lone
    surrogates in Python) gets U+FFFD in place of its undecodable bytes."""
    return text.encode("utf-8", "surrogateescape").decode("utf-8", "replace")


def _g(v, fmt=".6g"):
    return "inf" if isinstance(v, float) and math.isinf(v) else format(v, fmt)


def cmd_equilibrium(args):
    p = load_problem(args.file)
    eq = p.equilibrium
    if args.json:
        print(json.dumps(_clean({"problem": p.name, "source": p.source, **eq.to_dict()}), indent=2))
        return 0
    print(f"{p.title}  ({p.source})")
    print(f"orbit radius {eq.orbit.radius:.6g} m, n = {eq.n:.6g} rad/s, "
          f"exchange rate n^2 = {eq.orbit.exchange_rate * 1e6:.4g} uN/kg/m")
    print()
    print(_table(["sat", "mass kg", "x m", "y m", "z m"],
                 [[i, _g(m), _g(x), _g(y), _g(z)] for i, (m, (x, y, z))
                  in enumerate(zip(eq.masses, eq.positions))]))
    print()
    print(_table(["link", "i", "j", "d m", "alpha N", "alpha uN"],
                 [[k, i, j, _g(d), _g(a), _g(a * 1e6, ".4f")] for k, ((i, j), d, a)
                  in enumerate(zip(eq.links, eq.separations, eq.alpha))]))
    print(f"\nmax Eq. (3) residual: {abs(eq.residual()).max(initial=0.0):.3e} N")
    return 0


def _kd(args, p):
    """The derivative gain of a verb, 1/s: ``--kd`` (1/s) or ``--kd-n`` (units of n), else
    the problem file's. The value is checked by the caller."""
    if getattr(args, "kd_n", None) is not None:
        return args.kd_n * p.equilibrium.n
    return p.kd if args.kd is None else args.kd


def _kd_flag(args):
    return "--kd-n" if getattr(args, "kd_n", None) is not None else "--kd"


def cmd_stability(args):
    p = load_problem(args.file)
    kd = _kd(args, p)
    if not (math.isfinite(kd) and kd >= 0):
        raise InputError(f"{_kd_flag(args)} {args.kd_n if _kd_flag(args) == '--kd-n' else kd}: "
                         f"must be finite and >= 0 (kd = {kd:g} 1/s); a negative derivative "
                         f"gain pumps energy in", field=_kd_flag(args).lstrip("-").replace("-", "_"))
    along = args.along_track or p.along_track
    rep = stability_report(p.equilibrium, kd=kd, along_track=along).summary()
    from .reproduce import gain_verdicts
    import dataclasses
    verdicts = gain_verdicts(dataclasses.replace(p, kd=kd, along_track=along))
    if args.json:
        print(json.dumps(_clean({"problem": p.name, **rep, "gains": verdicts}), indent=2))
        return 0
    kind = "asymptotic" if kd > 0 else "Lyapunov (marginal)"
    print(f"{p.title}  ({p.source})")
    print(f"N = {rep['nsats']}, n = {rep['mean_motion_rad_s']:.6g} rad/s, kd = {kd:g} 1/s, "
          f"along-track control: {along}")
    if rep["coupling_eigenvalues_n2"] is not None:
        print("coupling eigenvalues / n^2: "
              + ", ".join(f"{v:.6g}" for v in rep["coupling_eigenvalues_n2"]))
    print(f"exact critical gain: {rep['critical_gain_n2']:.6g} n^2 = "
          f"{rep['critical_gain_per_s2']:.6g} 1/s^2")
    if "paper_bound_n2" in rep:
        valid = "valid here" if rep["paper_bound_valid"] else "NOT valid here (unequal masses or spacing)"
        suff = "sufficient" if rep["paper_bound_sufficient"] else "NOT sufficient"
        print(f"paper bound Eq. (38): {rep['paper_bound_n2']:.6g} n^2 ({valid}; {suff})")
    print(f"\n{kind} stable gains:")
    print(_table(["from n^2", "to n^2", "from 1/s^2", "to 1/s^2"],
                 [[_g(a), _g(b), _g(c), _g(d)] for (a, b), (c, d)
                  in zip(rep["stable_gains_n2"], rep["stable_gains_per_s2"])]))
    if verdicts:
        print()
        print(_table(["Kp n^2", "Kp 1/s^2", "stable", "max Re(eig)/n"],
                     [[_g(v["kp_n2"]), _g(v["kp_per_s2"]), "yes" if v["stable_exact"] else "no",
                       _g(v.get("max_real_eig_n", float("nan")), ".3e")] for v in verdicts]))
    return 0


def cmd_reproduce(args):
    from .reproduce import reproduce
    check_out_dir(args.out)
    try:
        path = reproduce(out=args.out, problems_dir=args.problems,
                         simulation=not args.no_simulation, quick=args.quick,
                         inclination_study=args.inclination_study, gain_study=args.gain_study,
                         optimization=not args.no_optimization, call=args.argv)
    except OSError as e:      # the results folder could not be made or filled
        raise _out_error("--out", args.out, e) from None
    print(f"wrote {path}")
    return 0


def _gains(args, problem):
    """kp (1/s^2) from --kp, --kp-n2, or the file's [control] kp (used as given)."""
    n2 = problem.equilibrium.n ** 2
    if args.kp is not None:
        kp = list(args.kp)
    elif args.kp_n2 is not None:
        kp = [v * n2 for v in args.kp_n2]
    elif problem.kp:
        kp = list(problem.kp)
        if len(kp) not in (1, problem.equilibrium.nsats):
            raise InputError(f"{problem.path}: [control] lists {len(kp)} gains to study; pick "
                             f"one with --kp or --kp-n2", field="kp")
    else:
        raise InputError("no gains: give --kp (1/s^2) or --kp-n2 (units of n^2)", field="kp")
    return kp[0] if len(kp) == 1 else kp


def check_new_file(path, option, force=False):
    """Refuse an output path before any work is done: it must be a new file (or, with
    ``force``, an existing regular file to replace) in an existing, writable folder, with
    a name the file system accepts.

    Raises
    ------
    InputError
        Naming ``option`` (e.g. ``--out``), the path and the rule.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    field = option.lstrip("-")
    if not folder.is_dir():
        raise InputError(f"{option} {path}: the folder {folder} does not exist", field=field)
    try:
        limit = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(path.name)) > limit:
        raise InputError(f"{option} {str(path)[:60]}...: the file name is longer than {limit} "
                         f"bytes", field=field)
    if force and (path.is_symlink() or (path.exists() and not path.is_file())):
        raise InputError(f"{option} {path}: exists and is a link or not a regular file; "
                         f"--force replaces regular files only", field=field)
    if not force and (path.exists() or path.is_symlink()):
        raise InputError(f"{option} {path}: exists; results are written to new files only "
                         f"(give another {option}, or --force to replace it)", field=field)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: the folder {folder} is not writable", field=field)
    return path


def check_out_dir(path, option="--out"):
    """Refuse a results parent folder that cannot be one, before any work is done: the
    path and every existing ancestor must be folders, and the nearest existing one
    writable (nothing is created here; :func:`momex_opt.results.staged_run_dir` does).

    Raises
    ------
    InputError
        ``momex: error: --out PATH: <reason>`` (field ``out``).
    """
    path = Path(path)
    field = option.lstrip("-")
    for folder in (path, *path.parents):
        if not (folder.exists() or folder.is_symlink()):
            continue
        if not folder.is_dir():
            what = "exists and is not a folder" if folder == path else \
                f"{folder} is a file, not a folder"
            raise InputError(f"{option} {path}: {what}", field=field)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(f"{option} {path}: the folder {folder} is not writable",
                             field=field)
        break
    return path


def _out_error(option, path, exc):
    """An OSError while making or filling the results folder, as bad ``--out`` input."""
    return InputError(f"{option} {path}: {exc.strerror or exc}", field=option.lstrip("-"))


def cmd_certify(args):
    import dataclasses
    import time

    from .certify import certify     # cvxpy only for the LMI routes, imported there
    from .results import build_manifest, file_record
    started = time.time()
    if args.method == "modal" and args.solver is not None:
        raise InputError(f"--solver {args.solver} with --method modal: the modal route is "
                         f"closed form (numpy, 4 x 4 blocks per mode) and uses no solver; "
                         f"leave --solver out, or give --method lmi", field="solver")
    p = load_problem(args.file)
    inputs, seeds = [file_record(p.path)], problem_seeds(p.path)   # as read, for the manifest
    kp = _gains(args, p)
    kd = _kd(args, p)
    if not (math.isfinite(kd) and kd >= 0):
        raise InputError(f"{_kd_flag(args)} {args.kd_n if _kd_flag(args) == '--kd-n' else kd}: "
                         f"must be finite and >= 0 (kd = {kd:g} 1/s)",
                         field=_kd_flag(args).lstrip("-").replace("-", "_"))
    out = check_new_file(args.out or f"{p.name}.certificate.json", "--out", force=args.force)
    cert = certify(p.equilibrium, kp, kd, decay_rate=args.decay_rate,
                   along_track=p.along_track, method=args.method, solver=args.solver,
                   name=p.name)
    route = "modal" if cert.form == "modal" else "lmi"
    why = ""
    if args.method == "auto":
        why = (" (auto: uniform kp and kd with absolute along-track control)" if
               route == "modal" else " (auto: per-satellite gains or relative along-track "
               "control need the full LMI)")
    provenance = build_manifest(args.argv, problem_files=inputs, seeds=seeds,
                                started=started, extra={"method": route})
    cert = dataclasses.replace(cert, stats={**cert.stats, "provenance": provenance})
    try:
        cert.save(out, overwrite=args.force)
    except OSError as e:    # --out taken while certifying (a new file, a folder), or unwritable
        raise InputError(f"--out {out}: {e.strerror or e}; nothing was written (give "
                         f"another --out, or --force to replace a file)", field="out") from None
    print(_shown(cert.summary()))
    print(f"method {route}{why}; solver {cert.solver}")
    if args.solver is not None and route == "modal":
        print(f"momex: note: --solver {args.solver} was not used: the modal route needs no "
              f"solver; give --method lmi to solve the LMI with {args.solver}",
              file=sys.stderr)
    print(_shown(f"wrote {out}"))
    return 0


def cmd_verify(args):
    from .certify import verify_file     # numpy only: no cvxpy on this path
    path = Path(args.cert)
    if not path.exists():
        raise InputError(f"cert = {args.cert!r}: no such file", field="cert")
    if not path.is_file():
        raise InputError(f"cert = {args.cert!r}: not a regular file (a folder, device or pipe)",
                         field="cert")
    try:
        cert = verify_file(args.cert)
    except OSError as e:
        raise InputError(f"cert = {args.cert!r}: cannot be read ({e.strerror or e})",
                         field="cert") from None
    except CertificateError as e:
        if args.json:
            print(json.dumps({"certificate": args.cert, "valid": False, "reason": str(e)}))
        else:
            print(f"momex: certificate {args.cert} REFUSED: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps({"certificate": args.cert, "valid": True, "kind": cert.kind,
                          "decay_rate_per_s": cert.decay_rate, "model_hash": cert.model_hash,
                          "margins": cert.margins}))
    else:
        print(cert.summary())
        print(f"certificate {args.cert}: VALID (model {cert.model_hash[:16]}...)")
    return 0


def _add_certify_parsers(subparsers):
    """Add ``certify`` and ``verify`` to an argparse subparsers object (``func`` set)."""
    c = subparsers.add_parser("certify", help="write a verified stability certificate for a "
                              "problem file's formation under PD gains")
    c.add_argument("file", help="problem file (.toml)")
    g = c.add_mutually_exclusive_group()
    g.add_argument("--kp", type=float, nargs="+", default=None,
                   help="proportional gain(s), 1/s^2: one (uniform) or one per satellite")
    g.add_argument("--kp-n2", type=float, nargs="+", default=None,
                   help="proportional gain(s) in units of n^2")
    gd = c.add_mutually_exclusive_group()
    gd.add_argument("--kd", type=float, default=None,
                    help="derivative gain, 1/s (default: the file's, else 0 -> Lyapunov only)")
    gd.add_argument("--kd-n", type=float, default=None,
                    help="derivative gain in units of n (kd = KD_N * n, 1/s)")
    c.add_argument("--decay-rate", type=float, default=None,
                   help="decay rate to certify, 1/s (default: the largest found)")
    c.add_argument("--method", choices=["auto", "modal", "lmi"], default="auto",
                   help="modal: closed-form 4 x 4 blocks per coupling mode (uniform gains, "
                   "absolute along-track; numpy, no solver); lmi: the full LMI with a "
                   "conic solver; auto (default): modal when it applies, else lmi "
                   "(the route taken is printed)")
    c.add_argument("--solver", default=None,
                   help="LMI route only (refused with --method modal; unused when auto "
                   "picks modal): CLARABEL, SCS or BARTELS_STEWART (closed form, kd > 0)")
    c.add_argument("--out", default=None,
                   help="certificate file to write (default FILESTEM.certificate.json); "
                   "must be new unless --force")
    c.add_argument("--force", action="store_true",
                   help="replace an existing --out file (atomically)")
    c.set_defaults(func=cmd_certify)
    v = subparsers.add_parser("verify", help="re-check a certificate with numpy (no cvxpy)")
    v.add_argument("cert", help="certificate file (.json)")
    v.add_argument("--json", action="store_true", help="print JSON")
    v.set_defaults(func=cmd_verify)
    return c, v


def cmd_reconfigure(args):
    """Load a reconfiguration file, solve it, write a new results folder."""
    import dataclasses
    import io

    import numpy as np

    from . import plots
    from .ocp import solve_reconfiguration
    from .ocp.models import Scaling
    from .ocp.scp import check_substeps
    from .problems import load_reconfiguration
    from .results import save_figure, staged_run_dir, write_atomic, write_json

    import time

    from .results import file_record, write_manifest
    started = time.time()
    r = load_reconfiguration(args.file, check_intervals=args.intervals is None)
    inputs, seeds = [file_record(r.path)], problem_seeds(r.path)   # as read, for the manifest
    check_out_dir(args.out)         # before the solve, as simulate and reproduce do
    problem = r.problem
    if args.intervals is not None:
        try:
            problem = dataclasses.replace(problem, intervals=args.intervals)
            check_substeps(problem, Scaling.of(problem))      # before the header and solve
        except InputError as e:
            raise InputError(f"--intervals {args.intervals}: {e}", field="intervals") from None
    say = (lambda *_: None) if args.quiet or args.verbosity < 0 else print
    say(_shown(f"{r.title}  ({r.source})"))
    say(f"N = {problem.nsats}, L = {problem.nlinks}, duration {problem.duration:.6g} s "
        f"({r.duration_orbits:.4g} orbits), {problem.intervals} intervals, "
        f"dynamics {problem.dynamics}")

    def progress(h):
        if "objective" in h:
            say(f"  subproblem {h['iteration']}: objective {h['objective']:.6g}, defect "
                f"{h['defect_max']:.2e}, trust radius {h['trust_radius']:.3g}, "
                f"{'accepted' if h.get('accepted', True) else 'rejected'}")

    sol = solve_reconfiguration(problem, progress=progress)
    print(_shown(sol.headline()))
    try:
        with staged_run_dir(args.out, r.name) as (tmp, holder):
            write_json(tmp / "solution.json", {
                "file": str(r.path), "name": r.name, "source": r.source, "title": r.title,
                "duration_orbits": problem.duration * problem.n / (2 * math.pi),
                "problem": problem.summary(), "solution": sol.summary(),
                "masses_kg": problem.start.masses.tolist(),
                "links": problem.start.links.tolist(), "history": sol.history})
            buf = io.BytesIO()
            np.savez(buf, t=sol.t, hill=sol.hill, alpha=sol.alpha, thrust=sol.thrust,
                     masses=problem.start.masses, links=problem.start.links)
            write_atomic(tmp / "trajectory.npz", buf.getvalue())
            save_figure(plots.plot_reconfiguration(sol, title=_shown(r.title)),
                        tmp / "trajectory.png")
            write_manifest(tmp, args.argv, problem_files=inputs, seeds=seeds,
                           started=started, extra={"intervals": problem.intervals,
                                                   "status": sol.status.value})
    except OSError as e:      # the results folder could not be made or filled
        raise _out_error("--out", args.out, e) from None
    print(_shown(f"wrote {holder['path']}"))
    if not sol.success:
        print(f"momex: failed: {r.name}: {sol.status.value}: {sol.message}", file=sys.stderr)
        return 1
    return 0


def _add_reconfigure_parser(subparsers):
    """Add ``reconfigure`` to an argparse subparsers object (``func`` set)."""
    c = subparsers.add_parser("reconfigure", help="solve a minimum-propellant "
                              "reconfiguration file into a new results folder")
    c.add_argument("file", help="reconfiguration file (.toml, docs/reconfiguration_files.md)")
    c.add_argument("--intervals", type=int, default=None,
                   help="number of zero-order-hold intervals (default: the file's)")
    c.add_argument("--out", default="results",
                   help="parent folder for results (default: results)")
    c.add_argument("--quiet", action="store_true",
                   help="print only the solution line and the results folder (as momex -q)")
    c.set_defaults(func=cmd_reconfigure)
    return c


def build_parser():
    ap = argparse.ArgumentParser(
        prog="momex", description="Momentum-exchange satellite formations: equilibria, "
        "stability and the paper's cases (SI units; gains also shown in units of n^2).")
    ap.add_argument("--version", action="version", version=f"momex_opt {__version__}")
    loud = ap.add_mutually_exclusive_group()
    loud.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=1,
                      default=0, help="also log debug messages (standard error)")
    loud.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=-1,
                      help="log only warnings and errors; no progress bars")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    e = sub.add_parser("equilibrium", help="solve and print a problem file's equilibrium")
    e.add_argument("file", help="problem file (.toml)")
    e.add_argument("--json", action="store_true", help="print JSON instead of tables")
    e.set_defaults(func=cmd_equilibrium)
    s = sub.add_parser("stability", help="exact stable gains of a problem file's formation")
    s.add_argument("file", help="problem file (.toml)")
    gd = s.add_mutually_exclusive_group()
    gd.add_argument("--kd", type=float, default=None,
                    help="uniform derivative gain, 1/s (default: the file's, else 0)")
    gd.add_argument("--kd-n", type=float, default=None,
                    help="uniform derivative gain in units of n (kd = KD_N * n, 1/s)")
    s.add_argument("--along-track", choices=["absolute", "relative"], default=None,
                   help="along-track law (default: the file's, else absolute)")
    s.add_argument("--json", action="store_true", help="print JSON instead of tables")
    s.set_defaults(func=cmd_stability)
    r = sub.add_parser("reproduce", help="reproduce the paper's cases into a new results folder")
    r.add_argument("--out", default="results", help="parent folder for results (default: results)")
    r.add_argument("--problems", default=None,
                   help="folder of problem files (default: the paper's files shipped with "
                   "momex_opt, i.e. the repository's problems/)")
    r.add_argument("--no-optimization", action="store_true",
                   help="skip the reconfiguration optimizations (problems/reconfiguration)")
    r.add_argument("--no-simulation", action="store_true",
                   help="skip the Sec. V nonlinear simulations (Figs. 4-10)")
    r.add_argument("--quick", action="store_true",
                   help="short simulations (smoke test; its verdicts are marked quick and are "
                   "not stability verdicts)")
    r.add_argument("--inclination-study", action="store_true",
                   help="also rerun Figs. 6-7 at 0, 45 and 90 deg inclination")
    r.add_argument("--gain-study", action="store_true",
                   help="also bisect the critical gain with J2 (several minutes)")
    r.set_defaults(func=cmd_reproduce)
    _add_certify_parsers(sub)
    _add_simulate_parser(sub)
    _add_reconfigure_parser(sub)
    _add_campaign_parser(sub)
    return ap


# ------------------------------------------------------------------ simulate
#: Longest run ``momex simulate`` accepts, orbits (a longer one is a typo, not a wait).
MAX_SIMULATE_ORBITS = 1000.0


def _simulate_flags(args):
    """Check the numeric flags of ``simulate`` before any file is read."""
    for name, value, low, high in (("orbits", args.orbits, 0.0, MAX_SIMULATE_ORBITS),
                                   ("kp-n2", args.kp_n2, 0.0, math.inf),
                                   ("kd-n", args.kd_n, 0.0, math.inf),
                                   ("inclination-deg", args.inclination_deg, -180.0, 180.0)):
        if value is None:
            continue
        ok = math.isfinite(value) and low <= value <= high
        if name == "orbits":
            ok = ok and value > 0
        if not ok:
            rule = {"orbits": f"> 0 and <= {MAX_SIMULATE_ORBITS:g} (orbital periods)",
                    "kp-n2": ">= 0 and finite (units of n^2)",
                    "kd-n": ">= 0 and finite (units of n)",
                    "inclination-deg": "in [-180, 180] (degrees)"}[name]
            raise InputError(f"--{name} {value}: must be {rule}", field=name.replace("-", "_"))


def _simulate_controller(args, p):
    """The controller, the run's keyword arguments and the JSON-ready settings."""
    from .mpc import MPCController
    from .problems import MPC_DEFAULTS
    from .sim import PDController
    eq = p.equilibrium
    n = eq.n
    filed = p.controller or {"kind": "pd"}
    kind = args.controller or filed["kind"]
    own = filed if filed["kind"] == kind else {"kind": kind}
    if kind != "pd":
        for flag, v in (("--kp-n2", args.kp_n2), ("--kd-n", args.kd_n)):
            if v is not None:
                raise InputError(f"{flag} {v}: gains are for --controller pd, not {kind}",
                                 field=flag.lstrip("-").replace("-", "_"))
    if kind == "none":
        return None, {}, {"kind": "none"}
    if kind == "pd":
        if args.kp_n2 is not None:
            kp = args.kp_n2 * n**2
        elif "kp" in own:
            kp = own["kp"]
        elif len(p.kp) in (1, eq.nsats):
            kp = p.kp[0] if len(p.kp) == 1 else list(p.kp)
        elif p.kp:
            raise InputError(f"{p.path}: [control] lists {len(p.kp)} gains to study; pick one "
                             f"with --kp-n2 or [controller] kp_n2", field="kp_n2")
        else:
            raise InputError(f"{p.path}: no PD gain: give --kp-n2 or [controller] kp_n2",
                             field="kp_n2")
        kd = args.kd_n * n if args.kd_n is not None else own.get("kd", p.kd)
        kpa = np.asarray(kp, dtype=float)
        settings = {"kind": "pd", "kp_per_s2": kp, "kp_n2": (kpa / n**2).tolist(),
                    "kd_per_s": kd, "kd_n": kd / n, "along_track": p.along_track,
                    "max_thrust_m_s2": own.get("max_thrust")}
        return (PDController(kp, kd, along_track=p.along_track),
                {"max_thrust": own.get("max_thrust")}, settings)
    m = {**MPC_DEFAULTS, **{k: v for k, v in own.items() if k != "kind"}}
    try:
        ctrl = MPCController(eq, m["dt"], horizon=m["horizon"], cost=m["cost"],
                             thrust_max=m["thrust_max"], thrust_norm=m["thrust_norm"],
                             deadband=m["deadband"], terminal=m["terminal"],
                             fallback=m["fallback"], alpha_control=m["alpha_control"])
    except InputError as e:   # a [controller] value (or default) the MPC refuses
        field = f"controller.{e.field}" if e.field in m else e.field
        raise type(e)(f"{p.path}: {field or 'controller'}: {e}", field=field) from None
    k = 2 if m["alpha_control"] else 3
    norm = m["thrust_max"] * (1.0 if m["thrust_norm"] == "euclidean" else math.sqrt(k))
    return (ctrl, {"control_period": m["dt"], "max_thrust": norm},
            {"kind": "mpc", **m, "units": {"dt": "s", "thrust_max": "m/s^2", "deadband": "m"}})


def cmd_simulate(args):
    import io

    from .plots import plot_simulation
    from .results import file_record, save_figure, staged_run_dir, write_atomic, write_json
    from .sim import simulate
    import time
    started = time.time()
    _simulate_flags(args)
    p = load_problem(args.file)
    inputs, seeds = [file_record(p.path)], problem_seeds(p.path)   # as read, for the manifest
    ctrl, run_kw, ctrl_settings = _simulate_controller(args, p)
    inclination = math.radians(args.inclination_deg)
    check_out_dir(args.out)
    try:
        with staged_run_dir(args.out, f"simulate-{p.name}") as (tmp, holder):
            res = simulate(p.equilibrium, orbits=args.orbits, controller=ctrl, j2=args.j2,
                           perturbation=p.perturbation, inclination=inclination, **run_kw)
            summary = {"problem": p.name, "source": p.source, "file": str(p.path),
                       "momex_opt": __version__,
                       "settings": {**res.settings, "orbits": args.orbits,
                                    "inclination_deg": args.inclination_deg,
                                    "perturbation": p.perturbation},
                       "controller": ctrl_settings, "result": res.summary(),
                       "files": ["summary.json", "trajectory.npz", "simulation.png",
                                 "result.nc", *_simulate_figure_names(), "manifest.json"]}
            if "mpc" in res.controller_logs:
                summary["controller_log"] = res.controller_logs["mpc"].summary()
            buf = io.BytesIO()
            np.savez(buf, t=res.t, hill=res.hill, alpha=res.alpha, thrust=res.thrust,
                     delta_v_history=res.delta_v_history,
                     nominal_positions=res.equilibrium.positions)
            write_atomic(tmp / "trajectory.npz", buf.getvalue())
            j2 = "J2" if args.j2 else "no J2"
            save_figure(plot_simulation(res, title=f"{_shown(p.name)}: {ctrl_settings['kind']}, "
                                        f"{j2}, i = {args.inclination_deg:g} deg"),
                        tmp / "simulation.png")
            res.save(tmp / "result.nc")
            _simulate_figures(res, p.name, tmp)
            write_json(tmp / "summary.json", summary)
            from .results import write_manifest
            write_manifest(tmp, args.argv, problem_files=inputs, seeds=seeds, started=started)
    except OSError as e:      # the results folder could not be made or filled
        raise _out_error("--out", args.out, e) from None
    s = summary["result"]
    print(f"{_shown(p.name)}: {ctrl_settings['kind']}, {args.orbits:g} orbits, {j2}: "
          f"{s['status']}; max in-plane deviation {max(s['max_inplane_deviation_m']):.4g} m, "
          f"delta-v "
          f"{sum(s['delta_v_m_s']):.4g} m/s")
    print(_shown(f"wrote {holder['path']}"))
    if not res.success:
        print(f"momex: failed: the simulation ended early ({res.status.value}: {res.message}); "
              f"the partial run is in {holder['path']}", file=sys.stderr)
        return 1
    return 0


def _simulate_figure_names():
    """File names of the per-kind figures of ``simulate`` (one per plot kind)."""
    from .sim.plotting import KINDS
    return [f"{kind}.png" for kind in KINDS]


def _simulate_figures(res, name, folder):
    """One figure per :meth:`SimulationResult.plot` kind, titled with the problem."""
    from .results import save_figure
    from .sim.plotting import KINDS, run_title
    title = f"{name}: {run_title(res.settings, res.equilibrium.n)}"
    for kind, fname in zip(KINDS, _simulate_figure_names()):
        save_figure(res.plot(kind, title=_shown(title)), folder / fname)


def _add_simulate_parser(subparsers):
    """Add ``simulate`` to an argparse subparsers object (``func`` set)."""
    m = subparsers.add_parser(
        "simulate", help="fly a problem file's formation in the nonlinear J2 simulation "
        "and write summary, trajectory, result.nc (SimulationResult.load) and figures to a "
        "new results folder")
    m.add_argument("file", help="problem file (.toml)")
    m.add_argument("--controller", choices=["pd", "none", "mpc"], default=None,
                   help="control law (default: the file's [controller] kind, else pd with "
                   "the [control] gains; none = nominal forces, no thrust)")
    m.add_argument("--kp-n2", type=float, default=None,
                   help="PD proportional gain in units of n^2 (overrides the file)")
    m.add_argument("--kd-n", type=float, default=None,
                   help="PD derivative gain in units of n (kd = KD_N * n, 1/s; overrides "
                   "the file)")
    m.add_argument("--orbits", type=float, default=1.0,
                   help="duration in orbital periods (default 1)")
    m.add_argument("--j2", action=argparse.BooleanOptionalAction, default=True,
                   help="include Earth's J2 (default on)")
    m.add_argument("--inclination-deg", type=float, default=45.0,
                   help="inclination of the reference orbit in DEGREES (default 45)")
    m.add_argument("--out", default="results",
                   help="parent folder of the new results folder (default: results)")
    m.set_defaults(func=cmd_simulate)
    return m


# ------------------------------------------------------------------ campaign
def cmd_campaign(args):
    """Run (or resume, or read back) a Monte Carlo campaign file; print its summary."""
    from .campaign import Campaign
    from .results import write_json

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: must be >= 1 (1 = serial, no Dask)",
                         field="workers")
    if args.workers is not None and args.scheduler is not None:
        raise InputError("--workers with --scheduler: an external scheduler brings its own "
                         "workers", field="workers")
    c = Campaign.from_toml(args.file)
    out = Path(args.out) if args.out else Path("results") / f"campaign-{c.name}"
    print(f"{c.title}: {c.kind}, {c.npoints} point(s) x {c.runs} runs, {c.orbits:g} orbits, "
          f"seed {c.seed} -> {out}")
    try:
        res = c.run(out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                    progress=False if args.quiet else None, call=sys.argv)
    except Interrupted:
        print(f"momex: campaign interrupted; its finished blocks are kept in {out} (whole "
              f"files only): continue with --resume", file=sys.stderr)
        raise
    if res.already_finished:
        print(f"{out}: this campaign is finished already; nothing was run")
    tol = c.tolerance
    summary = res.summary()
    rows = []
    for e in summary:
        dev = e["max_inplane_dev_m"] or {}
        cells = [", ".join(f"{k}={e[k]:g}" for k in c.sweep) or "-", e["runs"],
                 "{:.3f} [{:.3f}, {:.3f}]".format(*e["p_success"])]
        if tol is not None:
            cells.append("{:.3f} [{:.3f}, {:.3f}]".format(*e["p_within_tolerance"]))
        cells += [_g(dev.get("median", math.nan), ".4g"), _g(dev.get("p95", math.nan), ".4g")]
        rows.append(cells)
    head = ["point", "runs", "P(completed) 95%"]
    if tol is not None:
        head.append(f"P(max in-plane dev <= {tol:g} m) 95%")
    head += ["median dev m", "p95 dev m"]
    print(_table(head, rows))
    if not res.already_finished:
        write_json(out / "summary.json", {"campaign": c.name, "spec_hash": c.spec_hash,
                                          "confidence": 0.95, "points": summary})
        res.save_plots(threshold=tol)
    print(f"wrote {out}")
    return _campaign_errors(res, out)


def _campaign_errors(res, out):
    """1 (with a note on stderr naming the count and the first message) if any run
    ended with status ``error``: an exception inside the run, a fault of the code or the
    spec rather than an outcome of the flight, so the campaign's figures are incomplete;
    else 0. Diverged, collided or refused runs are measurements and keep status 0."""
    if res.table is None:
        return 0
    status = res.table.column("status").to_pylist()
    bad = [i for i, s in enumerate(status) if s == "error"]
    if not bad:
        return 0
    first = bad[0]
    run = res.table.column("run")[first].as_py()
    msg = res.table.column("message")[first].as_py()
    print(f"momex: {len(bad)} of {len(status)} runs of the campaign raised an error "
          f"(status 'error'; the first, run {run}: {msg}); their rows are in {out}",
          file=sys.stderr)
    return 1


def _add_campaign_parser(subparsers):
    """Add ``campaign`` to an argparse subparsers object (``func`` set)."""
    m = subparsers.add_parser(
        "campaign", help="run a Monte Carlo campaign file (local Dask cluster, serial, or a "
        "Dask scheduler) into a resumable Parquet dataset")
    m.add_argument("file", help="campaign file (.toml, problems/campaigns/)")
    m.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: the CPU count; 1 = serial)")
    m.add_argument("--scheduler", default=None,
                   help="address of a running Dask scheduler, e.g. tcp://host:8786")
    m.add_argument("--out", default=None,
                   help="campaign folder (default: results/campaign-FILESTEM)")
    m.add_argument("--resume", action="store_true",
                   help="continue an unfinished campaign in --out (never recomputes "
                   "finished runs)")
    m.add_argument("--quiet", action="store_true", help="no progress bar")
    m.set_defaults(func=cmd_campaign)
    return m


class Interrupted(BaseException):
    """SIGINT, SIGTERM or SIGHUP during a command: unwinds like KeyboardInterrupt, so a
    results folder being built is removed (:func:`momex_opt.results.staged_run_dir`)."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_received = []


def _raise_interrupted(signum, frame):
    # C code running when the signal lands (numpy, a solver) may turn the exception into
    # one of its own, so the signal is also recorded and main() reports it as such
    _received.append(signum)
    raise Interrupted(signum)


class _LogHandler(logging.Handler):
    """Log records to standard error through ``tqdm.write``, so a progress bar on the
    terminal is not torn by a message; INFO as is, other levels tagged ``momex: LEVEL:``."""

    def __init__(self, stream):
        super().__init__()
        self.stream = stream

    def emit(self, record):
        try:
            msg = record.getMessage()
            if record.levelno != logging.INFO:
                msg = f"momex: {record.levelname.lower()}: {msg}"
            from tqdm.auto import tqdm
            tqdm.write(msg, file=self.stream)
        except Exception:       # noqa: BLE001 -- logging must never raise
            self.handleError(record)


#: ``--quiet``, default, ``--verbose`` -> the level of the ``momex_opt`` logger
LOG_LEVELS = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}


def _configure_logging(verbosity):
    """Send the package's log to standard error at the level of ``-v``/``-q`` (quiet also
    turns the progress bars off); returns a function that restores the previous state."""
    logger = logging.getLogger(LOGGER_NAME)
    saved = (logger.level, logger.propagate, list(logger.handlers))
    handler = _LogHandler(sys.stderr)
    logger.handlers = [handler]
    logger.setLevel(LOG_LEVELS[verbosity])
    logger.propagate = False
    if verbosity < 0:
        set_progress(False)

    def restore():
        logger.setLevel(saved[0])
        logger.propagate = saved[1]
        logger.handlers = saved[2]
        if verbosity < 0:
            set_progress(None)
    return restore


def _stdout_gone():
    """The reader of standard output went away (``momex ... | head``): point stdout at
    /dev/null so the interpreter's last flush does not fail too, exit 128 + SIGPIPE."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):   # no real file descriptor (tests)
        pass
    return 128 + signal.SIGPIPE


def main(argv=None):
    """Run ``momex``; returns the exit status (0 ok, 1 refused or failed, 2 bad input,
    141 when standard output was closed early, 128 + signal number when interrupted)."""
    args = build_parser().parse_args(argv)
    import matplotlib    # files only, never a window (momex_opt.plots leaves the backend alone)
    matplotlib.use("Agg")
    args.argv = list(sys.argv) if argv is None else ["momex", *map(str, argv)]
    restore_logging = _configure_logging(args.verbosity)
    handled = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = ({s: signal.signal(s, _raise_interrupted) for s in handled}
                if threading.current_thread() is threading.main_thread() else {})
    _received.clear()
    saved_stdout = sys.stdout
    if sys.stdout is None:      # started with standard output closed (momex ... >&-)
        sys.stdout = open(os.devnull, "w", encoding="utf-8")
    sys.stdout = _GuardedStream(sys.stdout)
    try:
        code = _run(args)
        sys.stdout.flush()      # a closed pipe shows here, not at interpreter exit
        return _interrupted(_received[0]) if _received else code
    except BrokenPipeError:
        return _stdout_gone()
    except _OutputError as e:   # a full disk, an I/O error: said once, on standard error
        print(f"momex: failed: standard output: {e.error.strerror or e.error}",
              file=sys.stderr)
        _stdout_gone()          # the interpreter's last flush would fail again
        return 1
    except Exception:
        if not _received:
            raise
        return _interrupted(_received[0])
    except Interrupted as e:
        return _interrupted(e.signum)
    finally:
        if isinstance(sys.stdout, _GuardedStream):
            sys.stdout = saved_stdout if saved_stdout is not None else sys.stdout.stream
        for s, h in previous.items():
            signal.signal(s, h)
        restore_logging()


class _OutputError(Exception):
    """Writing standard output failed with an OSError other than a closed pipe."""

    def __init__(self, error):
        super().__init__(str(error))
        self.error = error


class _GuardedStream:
    """Standard output whose write errors (ENOSPC, EIO, ...) raise :class:`_OutputError`,
    so they are told apart from the OSErrors of the command; BrokenPipeError as is."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text):
        try:
            return self.stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as e:
            raise _OutputError(e) from None

    def flush(self):
        try:
            return self.stream.flush()
        except BrokenPipeError:
            raise
        except OSError as e:
            raise _OutputError(e) from None

    def __getattr__(self, name):
        return getattr(self.stream, name)


def _interrupted(signum):
    print(f"momex: interrupted by {signal.Signals(signum).name}; nothing partial was left "
          f"behind", file=sys.stderr)
    return 128 + signum


def _run(args):
    try:
        return args.func(args)
    except InputError as e:
        print(f"momex: error: {e}", file=sys.stderr)
        return 2
    except MomexError as e:
        print(f"momex: failed: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
