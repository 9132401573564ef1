"""Run chosen mutants against a chosen set of test files, one forked process each.

Not a test module (pytest collects ``test_*.py`` only). ``mutmut run`` gives every
mutant all the tests that reach its function; for functions that nearly every test
reaches (``formation.chain_equilibrium_from_positions``, ``certify.certificate``'s
checks behind ``verify()``) one survivor or one slow fixture costs minutes, and the
CPU limit turns slow kills into "timeouts" (``docs/mutation_testing.md``). This runner
gives each mutant only the files named with ``--tests``, which is the same kind of
check (a mutant is *killed* when a test fails with it switched on) on a smaller suite:

* ``killed`` here is a kill;
* ``survived`` here is only "not killed by these files": hand those names to
  ``mutmut run`` (all covering tests) or to this runner with more files.

Run it from the mutants folder that ``mutmut run`` generated (after the
``problem_files`` link, see ``docs/mutation_testing.md``)::

    cd mutants
    ../.venv/bin/python ../tests/mutation_by_hand.py --tests tests/test_formation.py \\
        tests/test_mut_formation.py --names names.txt --out ../by_hand.tsv

``names.txt``: one mutant name a line, e.g. from
``mutmut results --all true | grep "formation.*not checked" | cut -d: -f1``.
The output has one line per mutant: name, verdict, seconds.
"""

import argparse
import os
import signal
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tests", nargs="+", default=[], help="test files or node ids")
    ap.add_argument("--tests-from", help="file with one test file or node id a line, "
                    "run in that order (e.g. fastest first)")
    ap.add_argument("--names", required=True, help="file with one mutant name a line")
    ap.add_argument("--out", required=True, help="tab-separated results, appended")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per mutant")
    ap.add_argument("-k", dest="select", help="pytest -k expression: run only the matching "
                    "tests of the chosen files (e.g. leave the slow ones for a second tier)")
    args = ap.parse_args(argv)
    if args.tests_from:
        args.tests += [ln.rstrip("\n") for ln in open(args.tests_from) if ln.strip()]
    if not args.tests:
        ap.error("name the tests with --tests or --tests-from")
    sys.path.insert(0, os.getcwd())
    import pytest
    from mutmut.mutation.trampoline import set_mutant_under_test
    names = [ln.split()[0] for ln in open(args.names) if ln.strip() and not ln.startswith("#")]
    for name in names:
        module, func = name.rsplit(".", 1)
        path = os.path.join(*module.split(".")) + ".py"
        if not os.path.isfile(path) or func not in open(path, encoding="utf-8").read():
            ap.error(f"{name} is not in {path} here: run this from the mutants folder "
                     f"that `mutmut run` generated")
    done = set()
    if os.path.exists(args.out):
        done = {ln.split("\t")[0] for ln in open(args.out) if ln.strip()}
    # --tb=no: a traceback through the mutated copy (every variant of every function
    # in one file) takes seconds to render
    pargs = list(args.tests) + ["-x", "-q", "--tb=no", "-m", "not slow", "-p", "no:cacheprovider",
                                "-p", "no:randomly"]
    if args.select:
        pargs += ["-k", args.select]
    # collect once here: the test modules stay imported, so each fork starts at once
    rc = pytest.main(pargs + ["--collect-only"])
    if rc != 0:
        sys.exit(f"collection of {args.tests} failed (exit code {rc})")
    # and the suite must pass without a mutant, or every mutant would look killed
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        _child("", pytest, pargs, set_mutant_under_test)
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit("the chosen tests fail without any mutant: fix that first")
    print(f"clean run passed in {time.perf_counter() - t0:.1f} s; {len(names)} mutants",
          flush=True)
    with open(args.out, "a") as out:
        for i, name in enumerate(names):
            if name in done:
                continue
            t0 = time.perf_counter()
            pid = os.fork()
            if pid == 0:
                _child(name, pytest, pargs, set_mutant_under_test)
            verdict = _wait(pid, args.timeout)
            dt = time.perf_counter() - t0
            out.write(f"{name}\t{verdict}\t{dt:.1f}\n")
            out.flush()
            print(f"{i + 1}/{len(names)} {name} {verdict} {dt:.1f}s", flush=True)


def _child(name, pytest, pargs, set_mutant_under_test):
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    set_mutant_under_test(name)
    try:
        rc = pytest.main(pargs)
    except BaseException:
        rc = 99
    os._exit(int(rc))


def _wait(pid, timeout):
    t_end = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            code = os.waitstatus_to_exitcode(status)
            # pytest: 0 all passed, 1 a test failed, 2 interrupted, 3 internal error,
            # 5 no tests; a crash of the mutated code (signal) is a kill as well
            return {0: "survived", 5: "no tests"}.get(code, "killed")
        if time.monotonic() > t_end:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return "timeout"
        time.sleep(0.02)


if __name__ == "__main__":
    main()
