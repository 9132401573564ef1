"""Provenance of every run the CLI writes, overwrite only with --force, quick verdicts
marked as such, the certify route said out loud, and the -v/-q switches.

References are computed here independently: file hashes with hashlib, seeds read from
the TOML with tomllib, orbit counts from the orbit's period.
"""

import hashlib
import json
import logging
from pathlib import Path
import shutil
import time
import tomllib

import numpy as np
import pytest

from momex_opt import cli, progress as pg, reproduce as rp
from momex_opt.certify import verify_file
from momex_opt.cli import main
from momex_opt.results import MANIFEST_FORMAT, MANIFEST_NAME

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
EQ45 = PROBLEMS / "eq45_two_craft.toml"
EQ47 = PROBLEMS / "eq47_five_craft.toml"
RANDOM = PROBLEMS / "fig2b_random_pairs.toml"


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def only_run(folder):
    runs = [p for p in Path(folder).iterdir() if not p.name.startswith(".")]
    assert len(runs) == 1
    return runs[0]


def check_manifest(m, argv, files, seeds, t_before, t_after):
    assert m["format"] == MANIFEST_FORMAT
    assert m["call"] == ["momex", *argv]
    assert {f["path"]: f["sha256"] for f in m["problem_files"]} == \
        {str(Path(f).resolve()): sha(f) for f in files}
    assert m["seeds"] == seeds
    assert 0 < m["wall_time_s"] <= t_after - t_before
    assert m["versions"]["numpy"] == np.__version__


# ------------------------------------------------------------------ reproduce
@pytest.fixture
def small_problems(tmp_path):
    d = tmp_path / "problems"
    d.mkdir()
    for f in (EQ45, RANDOM):
        shutil.copy(f, d)
    return d


def test_reproduce_manifest_and_default_log(small_problems, tmp_path, capsys):
    out = tmp_path / "res"
    argv = ["reproduce", "--out", str(out), "--problems", str(small_problems),
            "--no-simulation", "--no-optimization"]
    t0 = time.time()
    assert main(argv) == 0
    t1 = time.time()
    run = only_run(out)
    cap = capsys.readouterr()
    assert cap.out == f"wrote {run}\n"                    # the requested output only
    assert "paper checks:" in cap.err and "eq45_two_craft: N = 2" in cap.err   # INFO log
    m = json.loads((run / MANIFEST_NAME).read_text())
    seed = tomllib.loads(RANDOM.read_text())["formation"]["seed"]
    check_manifest(m, argv, sorted(small_problems.glob("*.toml")),
                   {"fig2b_random_pairs.formation.seed": seed}, t0, t1)
    s = json.loads((run / "summary.json").read_text())
    assert m["quick"] is False and s["quick"] is False
    assert m["skipped"] == s["skipped"] == rp.skipped_parts(simulation=False,
                                                            optimization=False)
    assert any("--no-simulation" in x for x in s["skipped"])
    assert any("--no-optimization" in x for x in s["skipped"])


def test_reproduce_quiet_logs_nothing(small_problems, tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["-q", "reproduce", "--out", str(out), "--problems", str(small_problems),
                 "--no-simulation", "--no-optimization"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and cap.out == f"wrote {only_run(out)}\n"


def test_paper_checks_state_their_tolerance():
    from decimal import Decimal
    for r in rp.paper_checks():
        assert {"value", "paper", "tolerance", "tolerance_kind", "tolerance_basis",
                "agrees", "expected_to_agree"} <= set(r)
        v, p = np.atleast_1d(r["value"]), np.atleast_1d(r["paper"])
        err = np.abs(v - p) / (np.abs(p) if r["tolerance_kind"] == "relative" else 1.0)
        assert r["agrees"] == bool(err.max() <= r["tolerance"])
        assert r["tolerance_basis"]
        if r["tolerance_basis"].startswith(rp.PRINTED_PRECISION):
            # half a unit of the last printed digit of the paper's value
            for x in p:
                digits = Decimal(repr(float(x))).normalize().as_tuple().exponent
                assert r["tolerance"] == pytest.approx(0.5 * 10.0 ** digits, rel=1e-12)
    alpha = next(r for r in rp.paper_checks() if r["quantity"].startswith("alpha_12"))
    assert alpha["paper"] == 0.013 and alpha["tolerance"] == pytest.approx(5e-4)
    assert rp.printed_value("5.1e-6") == (5.1e-6, pytest.approx(5e-8, rel=1e-12))


def test_quick_verdict_says_what_it_is_not():
    from momex_opt.section5 import QUICK_ORBITS, section5_case
    case = section5_case("fig8")
    T = case.equilibrium.orbit.period
    quick = rp.section5_verdict("fig8", {"duration_s": QUICK_ORBITS * T,
                                         "unstable_by_growth_criterion": False}, True)
    full = rp.section5_verdict("fig8", {"duration_s": case.orbits * T,
                                        "unstable_by_growth_criterion": True}, False)
    assert quick.startswith("bounded (quick: 8 orbits") and "not a stability verdict" in quick
    assert f"the full run takes {case.orbits:g}" in quick
    assert full == f"unstable (growth criterion, {case.orbits:g} orbits)"
    # Fig. 10 is never shortened: a quick run of it is a full one
    c10 = section5_case("fig10")
    v10 = rp.section5_verdict("fig10", {"duration_s": c10.orbits * c10.equilibrium.orbit.period,
                                        "unstable_by_growth_criterion": False}, True)
    assert "quick" not in v10


def test_quick_reproduce_marks_summary_and_manifest(small_problems, tmp_path, monkeypatch):
    # the Sec. V and MPC runs replaced by stand-ins of the right shape: this checks the
    # bookkeeping of a quick run (test_section5.py runs the simulations themselves)
    from momex_opt.section5 import QUICK_ORBITS, section5_case
    import momex_opt.mpc.comparison as mc

    def fake_section5(outdir, quick, study_inclination, gain_study):
        T = section5_case("fig8").equilibrium.orbit.period
        return {"settings": {"quick": quick},
                "fig8": {"kp_over_n2": 13.01, "j2": True, "duration_s": QUICK_ORBITS * T,
                         "unstable_by_growth_criterion": False}}

    class FakeComparison:
        def to_dict(self):
            return {}

        def plot(self):
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            return plt.figure()

    monkeypatch.setattr(rp, "reproduce_section5", fake_section5)
    monkeypatch.setattr(mc, "compare_mpc_pd", lambda *a, **k: FakeComparison())
    run = rp.reproduce(out=tmp_path / "res", problems_dir=small_problems, quick=True,
                       optimization=False)
    s = json.loads((run / "summary.json").read_text())
    m = json.loads((run / MANIFEST_NAME).read_text())
    assert s["quick"] is True and m["quick"] is True
    assert "not a stability verdict" in s["section5"]["fig8"]["verdict"]
    assert m["skipped"] == s["skipped"] == rp.skipped_parts(quick=True, optimization=False)
    assert any("quick verdicts are not stability verdicts" in x for x in s["skipped"])
    assert m["call"].startswith("reproduce(") and "quick=True" in m["call"]


# ------------------------------------------------------------------ simulate, reconfigure
def test_simulate_manifest(tmp_path, capsys):
    out = tmp_path / "res"
    argv = ["simulate", str(EQ45), "--controller", "none", "--orbits", "0.02", "--no-j2",
            "--out", str(out)]
    t0 = time.time()
    assert main(argv) == 0
    t1 = time.time()
    m = json.loads((only_run(out) / MANIFEST_NAME).read_text())
    check_manifest(m, argv, [EQ45], None, t0, t1)


@pytest.mark.parametrize("quiet", ["top", "verb"])
def test_reconfigure_manifest_and_quiet(tmp_path, capsys, quiet):
    f = PROBLEMS / "reconfiguration" / "reconf_eq45_pair.toml"
    out = tmp_path / "res"
    argv = ["reconfigure", str(f), "--intervals", "10", "--out", str(out)]
    argv = ["-q", *argv] if quiet == "top" else [*argv, "--quiet"]
    t0 = time.time()
    code = main(argv)
    t1 = time.time()
    run = only_run(out)
    lines = capsys.readouterr().out.splitlines()
    # momex -q and the verb's own --quiet: the solution line and the folder only
    assert len(lines) == 2 and lines[-1] == f"wrote {run}"
    m = json.loads((run / MANIFEST_NAME).read_text())
    check_manifest(m, argv, [f], None, t0, t1)
    sol = json.loads((run / "solution.json").read_text())
    assert m["intervals"] == 10 == sol["problem"]["intervals"]
    assert m["status"] == sol["solution"]["status"]
    assert code == (0 if sol["solution"]["success"] else 1)


# ------------------------------------------------------------------ certify
def test_certificate_carries_provenance_and_still_verifies(tmp_path, capsys):
    out = tmp_path / "c.json"
    argv = ["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--out", str(out)]
    t0 = time.time()
    assert main(argv) == 0
    t1 = time.time()
    d = json.loads(out.read_text())
    check_manifest(d["stats"]["provenance"], argv, [EQ45], None, t0, t1)
    verify_file(out)                               # the strict format accepts it
    assert main(["verify", str(out)]) == 0
    text = capsys.readouterr().out
    assert "method modal (auto: uniform kp and kd" in text and "solver numpy" in text


def test_certify_force_replaces_and_default_refuses(tmp_path, capsys):
    out = tmp_path / "c.json"
    base = ["certify", str(EQ45), "--kd", "0.001", "--out", str(out)]
    assert main(base + ["--kp-n2", "4.5"]) == 0
    first = out.read_bytes()
    assert main(base + ["--kp-n2", "6.0"]) == 2
    assert "--force to replace it" in capsys.readouterr().err
    assert out.read_bytes() == first
    assert main(base + ["--kp-n2", "6.0", "--force"]) == 0
    n2 = json.loads(out.read_text())["problem"]["mean_motion_rad_s"] ** 2
    assert json.loads(out.read_text())["gains"]["kp"][0] == pytest.approx(6.0 * n2, rel=1e-12)
    verify_file(out)
    assert [p.name for p in tmp_path.iterdir()] == ["c.json"]     # nothing left over
    d = tmp_path / "folder.json"
    d.mkdir()
    assert main(["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--out", str(d),
                 "--force"]) == 2
    assert "not a regular file" in capsys.readouterr().err


def test_certify_solver_with_modal_is_refused(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--method",
                 "modal", "--solver", "SCS", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--solver SCS with --method modal" in err and not out.exists()


def test_certify_auto_says_the_solver_was_not_used(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--solver", "SCS",
                 "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "method modal" in cap.out
    assert "--solver SCS was not used" in cap.err
    assert json.loads(out.read_text())["form"] == "modal"


def test_certify_lmi_names_its_solver(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--method", "lmi",
                 "--solver", "CLARABEL", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "method lmi; solver CLARABEL" in cap.out and "not used" not in cap.err
    assert json.loads(out.read_text())["solver"] == "CLARABEL"


# ------------------------------------------------------------------ switches, help
def test_verbosity_levels_and_restore(monkeypatch):
    monkeypatch.setenv("MOMEX_PROGRESS", "1")        # bars on unless -q turns them off
    logger = logging.getLogger("momex_opt")
    before = (logger.level, logger.propagate, list(logger.handlers))
    for v, level in ((-1, logging.WARNING), (0, logging.INFO), (1, logging.DEBUG)):
        restore = cli._configure_logging(v)
        assert logger.level == level and len(logger.handlers) == 1
        assert pg.progress_enabled() is (v >= 0)
        restore()
        assert (logger.level, logger.propagate, list(logger.handlers)) == before
        assert pg.progress_enabled() is True
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["-v", "-q", "equilibrium", "x"])   # exclusive


def _actions(parser):
    import argparse
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from ((f"{name} {x}", act) for x, act in _actions(sub))
        elif not isinstance(a, (argparse._HelpAction, argparse._VersionAction)):
            yield "/".join(a.option_strings) or a.dest, a


def test_every_argument_has_help():
    missing = [name for name, a in _actions(cli.build_parser()) if not a.help]
    assert missing == []
