"""``momex certify`` and ``momex verify`` (added to :mod:`momex_opt.cli` by add_parsers).

::

    momex certify FILE (--kp KP [KP ...] | --kp-n2 K [K ...]) [--kd KD] [--decay-rate S]
                  [--method {auto,modal,lmi}] [--solver NAME] [--out CERT.json]
    momex verify CERT.json [--json]

``certify`` writes one verified certificate (a new file; never overwrites) for the
problem file's formation under uniform (one value) or per-satellite (N values) PD
gains. Without ``--kp``/``--kp-n2`` the file's ``[control]`` kp is used when it is a
single value or one per satellite (a file listing gains to study asks you to pick). ``verify`` needs numpy only (no
cvxpy). Exit status: 0 certified / verified, 1 refused (no certificate, or a failed
check, or a file that is not a certificate), 2 bad input (including a missing file).
"""

import json
import sys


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
            from ..exceptions import InputError
            raise InputError(f"{problem.path}: [control] lists {len(kp)} gains to study; pick "
                             f"one with --kp or --kp-n2", field="kp")
    else:
        from ..exceptions import InputError
        raise InputError("no gains: give --kp (1/s^2) or --kp-n2 (units of n^2)", field="kp")
    return kp[0] if len(kp) == 1 else kp


def cmd_certify(args):
    from ..problems import load_problem
    from .api import certify
    p = load_problem(args.file)
    kp = _gains(args, p)
    kd = p.kd if args.kd is None else args.kd
    out = args.out or f"{p.name}.certificate.json"
    from pathlib import Path
    if Path(out).exists():
        from ..exceptions import InputError
        raise InputError(f"--out {out}: the file exists; certificates are written to new files "
                         f"only (give another --out)", field="out")
    cert = certify(p.equilibrium, kp, kd, decay_rate=args.decay_rate, method=args.method,
                   solver=args.solver, name=p.name)
    cert.save(out)
    print(cert.summary())
    print(f"wrote {out}")
    return 0


def cmd_verify(args):
    from pathlib import Path
    from ..exceptions import InputError
    from .certificate import Certificate, CertificateError
    if not Path(args.cert).is_file():
        raise InputError(f"cert = {args.cert!r}: no such file", field="cert")
    try:
        cert = Certificate.load(args.cert)
        cert.verify()
    except (CertificateError, OSError) as e:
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


def add_parsers(subparsers):
    """Add ``certify`` and ``verify`` to an argparse subparsers object.

    Each sets ``func`` (returning an exit status) via ``set_defaults``.
    """
    c = subparsers.add_parser("certify", help="write a verified stability certificate for a "
                              "problem file's formation under PD gains")
    c.add_argument("file", help="problem file (.toml)")
    g = c.add_mutually_exclusive_group()
    g.add_argument("--kp", type=float, nargs="+", default=None,
                   help="proportional gain(s), 1/s^2: one (uniform) or one per satellite")
    g.add_argument("--kp-n2", type=float, nargs="+", default=None,
                   help="proportional gain(s) in units of n^2")
    c.add_argument("--kd", type=float, default=None,
                   help="derivative gain, 1/s (default: the file's, else 0 -> Lyapunov only)")
    c.add_argument("--decay-rate", type=float, default=None,
                   help="decay rate to certify, 1/s (default: the largest found)")
    c.add_argument("--method", choices=["auto", "modal", "lmi"], default="auto")
    c.add_argument("--solver", default=None,
                   help="LMI route: CLARABEL, SCS or BARTELS_STEWART (closed form, kd > 0)")
    c.add_argument("--out", default=None,
                   help="certificate file to write (default FILESTEM.certificate.json)")
    c.set_defaults(func=cmd_certify)
    v = subparsers.add_parser("verify", help="re-check a certificate with numpy (no cvxpy)")
    v.add_argument("cert", help="certificate file (.json)")
    v.add_argument("--json", action="store_true", help="print JSON")
    v.set_defaults(func=cmd_verify)
    return c, v

