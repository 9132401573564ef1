"""``python -m benchmarks.run --help`` lists the suites and runs none of them."""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]
#: the suites, found independently of benchmarks.run.discover: the files themselves
SUITES = sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py")
                if not p.stem.startswith("_") and p.stem != "run")


def run(*args):
    return subprocess.run([sys.executable, "-m", "benchmarks.run", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_help_lists_every_suite_and_runs_nothing():
    r = run("--help")
    assert r.returncode == 0
    assert "usage: python -m benchmarks.run" in r.stdout
    flat = " ".join(r.stdout.split())     # argparse wraps the epilog
    assert "suites: " + ", ".join(SUITES) + "." in flat
    assert "===" not in r.stdout            # no suite ran


def test_list_and_unknown_filter():
    r = run("--list")
    assert r.returncode == 0 and r.stdout.split() == SUITES
    r = run("--list", "stab")
    assert r.stdout.split() == [s for s in SUITES if "stab" in s]
    r = run("no_such_suite")
    assert r.returncode == 2 and "no benchmark suite matches no_such_suite" in r.stderr
    assert "===" not in r.stdout
    r = run("--bogus")
    assert r.returncode == 2 and "unrecognized arguments: --bogus" in r.stderr
