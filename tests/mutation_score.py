"""Per-module mutation score from mutmut's stored results (docs/mutation_testing.md).

Not a test module (pytest collects ``test_*.py`` only). Run from the repository root
after ``mutmut run``::

    .venv/bin/python tests/mutation_score.py [module ...]

e.g. ``stability linear sim.dynamics``; without arguments every module that has a
checked mutant. Mutants listed in ``tests/mutation_equivalent.txt`` (one name a line,
then ``#`` and the reason it changes nothing observable) are counted as equivalent
when they survived; an equivalent entry that was killed is reported, so that the list
cannot hide a mutant a test now catches.

Score = killed / (checked - equivalent). A timeout counts *against* the score: mutmut
calls it detected, but here nearly every timeout is a survivor whose long list of
covering tests did not finish inside the CPU limit (the mutant changed nothing they
check), not a hang. "no tests" (no test reaches the function) counts against it too.

``--root DIR`` reads the results of another checkout's ``mutmut run`` (a scratch
worktree), and ``--by-hand FILE`` (repeatable) merges the verdicts of
``tests/mutation_by_hand.py``: a kill there is a kill; its "survived" or "timeout"
replaces only a mutmut verdict that is not a kill (later files win, so give the file of
a second, wider test set last).
"""

from collections import Counter, defaultdict
from pathlib import Path
import re
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
EQUIVALENT = Path(__file__).with_name("mutation_equivalent.txt")
COLUMNS = ("killed", "survived", "equivalent", "timeout", "no tests", "suspicious",
           "not checked")


def equivalents():
    out = {}
    for line in EQUIVALENT.read_text(encoding="utf-8").splitlines():
        name, _, reason = line.partition("#")
        if name.strip():
            out[name.strip()] = reason.strip()
    return out


def module_of(name):
    """``momex_opt.sim.dynamics.x_f__mutmut_3`` -> ``sim.dynamics`` (methods: ``xǁClsǁm``)."""
    head = re.split(r"\.x[_ǁ]", name, maxsplit=1)[0]
    return head.removeprefix("momex_opt.")


def results(root=ROOT):
    text = subprocess.run([str(ROOT / ".venv" / "bin" / "mutmut"), "results", "--all", "true"],
                          cwd=root, capture_output=True, text=True, check=True).stdout
    for line in text.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep:
            yield name, status


def merged(root=ROOT, by_hand=()):
    """mutmut's verdicts, with those of ``mutation_by_hand.py`` files merged in."""
    out = dict(results(root))
    for path in by_hand:
        for line in Path(path).read_text(encoding="utf-8").splitlines():
            parts = line.split("\t")
            if len(parts) < 2:
                continue
            name, verdict = parts[0], parts[1]
            if name not in out:
                continue                 # a mutant of another generation
            if verdict == "killed" or out[name] != "killed":
                out[name] = verdict
    return out.items()


def main(argv):
    import argparse
    ap = argparse.ArgumentParser(description="per-module mutation score")
    ap.add_argument("modules", nargs="*")
    ap.add_argument("--root", default=str(ROOT))
    ap.add_argument("--by-hand", action="append", default=[])
    args = ap.parse_args(argv)
    argv = args.modules
    eq = equivalents()
    table = defaultdict(Counter)
    stale = []
    for name, status in merged(args.root, args.by_hand):
        if status in ("survived", "timeout") and name in eq:
            status = "equivalent"
        elif name in eq and status == "killed":
            stale.append((name, status))
        if status == "segfault":
            status = "killed"
        table[module_of(name)][status] += 1
    mods = argv or sorted(m for m, c in table.items() if sum(c.values()) > c["not checked"])
    print("| module | mutants | " + " | ".join(COLUMNS) + " | score |")
    print("|---" * (len(COLUMNS) + 3) + "|")
    for m in mods:
        c = table[m]
        checked = sum(c.values()) - c["not checked"]
        denom = checked - c["equivalent"]
        score = f"{100 * c['killed'] / denom:.1f} %" if denom else "-"
        print(f"| {m} | {sum(c.values())} | " + " | ".join(str(c[k]) for k in COLUMNS)
              + f" | {score} |")
    for name, status in stale:
        print(f"note: {name} is listed as equivalent but is {status}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
