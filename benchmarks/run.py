"""Run every benchmark module in this folder and print its table.

Usage, from the repository root::

    python -m benchmarks.run               # every benchmark module
    python -m benchmarks.run stability     # only modules whose name contains "stability"
    python -m benchmarks.run --list        # the suites, one per line
    python -m benchmarks.run --help        # the same, with usage

A benchmark module is any ``benchmarks/<name>.py`` (not starting with ``_``, not this
file) that defines ``main()`` or ``rows()``:

* ``main()`` prints its own output; returning ``False`` marks a failed check;
* ``rows()`` returns a list of dicts (one per table row, same keys), printed here
  with :func:`format_table`.

The exit status is 1 if a module raised or its ``main()`` returned ``False``.
"""

import argparse
import importlib
import pkgutil
import sys
import time
import traceback

from momex_opt.progress import progress

PACKAGE = "benchmarks"


def format_table(rows, columns=None):
    """Plain-text table of a list of dicts; ``columns`` picks and orders the keys."""
    if not rows:
        return "(no rows)"
    columns = list(columns or rows[0].keys())
    cells = [[str(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[k]) for row in cells)) for k, c in enumerate(columns)]
    line = lambda vals: "  ".join(v.rjust(w) for v, w in zip(vals, widths))
    out = [line(columns), line(["-" * w for w in widths])]
    out += [line(row) for row in cells]
    return "\n".join(out)


def discover(filters=()):
    """Names of the benchmark modules (``benchmarks.x``), sorted, matching any filter."""
    pkg = importlib.import_module(PACKAGE)
    names = sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)
                   if not m.name.startswith("_") and m.name != "run")
    if filters:
        names = [n for n in names if any(f in n for f in filters)]
    return [f"{PACKAGE}.{n}" for n in names]


def run_module(name):
    """Import and run one module; returns True when it ran and its checks passed."""
    mod = importlib.import_module(name)
    if hasattr(mod, "main"):
        return mod.main() is not False
    if hasattr(mod, "rows"):
        print(format_table(mod.rows()))
        return True
    return None  # not a benchmark module


def build_parser():
    """The argument parser; its help lists the suites found in this folder."""
    suites = [n.split(".", 1)[1] for n in discover()]
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.run",
        description="Run the benchmark suites of benchmarks/ and print their tables "
        "(timings depend on the machine and its load: run them on a quiet one).",
        epilog="suites: " + ", ".join(suites) + ". Each also runs alone: "
        "python -m benchmarks.<suite>. Environment switches are in benchmarks/README.md.")
    ap.add_argument("filters", nargs="*", metavar="SUITE",
                    help="run only suites whose name contains one of these (default: all)")
    ap.add_argument("--list", action="store_true", help="print the suites and exit")
    return ap


def main(argv=None):
    """Run the suites picked by ``argv`` (see :func:`build_parser`); exit status 0 if every
    suite ran and passed its checks, 1 otherwise, 2 when no suite matches."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    names = discover(args.filters)
    if args.list:
        print("\n".join(n.split(".", 1)[1] for n in names))
        return 0
    if not names:
        print(f"no benchmark suite matches {' '.join(args.filters)}; suites: "
              f"{', '.join(n.split('.', 1)[1] for n in discover())}", file=sys.stderr)
        return 2
    ok = True
    for name in progress(names, desc="benchmarks", unit="suite"):
        print(f"=== {name} ===", flush=True)
        t0 = time.perf_counter()
        try:
            res = run_module(name)
        except Exception:  # keep going: report every module
            traceback.print_exc()
            res = False
        if res is None:
            print("(no main() or rows(): skipped)\n")
            continue
        ok &= bool(res)
        print(f"--- {name}: {'ok' if res else 'FAILED'} in {time.perf_counter() - t0:.1f} s\n",
              flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
