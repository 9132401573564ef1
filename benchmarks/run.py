"""Run every benchmark module in this folder and print its table.

Usage, from the repository root::

    python -m benchmarks.run               # every benchmark module
    python -m benchmarks.run stability     # only modules whose name contains "stability"

A benchmark module is any ``benchmarks/<name>.py`` (not starting with ``_``, not this
file) that defines ``main()`` or ``rows()``:

* ``main()`` prints its own output; returning ``False`` marks a failed check;
* ``rows()`` returns a list of dicts (one per table row, same keys), printed here
  with :func:`format_table`.

The exit status is 1 if a module raised or its ``main()`` returned ``False``.
"""

import importlib
import pkgutil
import sys
import time
import traceback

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


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ok = True
    for name in discover(argv):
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
