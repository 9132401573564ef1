"""Red-team attacks on the run-safety code (results.py, the CLI's output handling, run
manifests, the shipped problem files).

Each test states the correct behaviour; references are computed here (hashlib, git,
tomllib, os calls), never by the code under test.
"""

import hashlib
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import threading
import time

import pytest

from momex_opt import results
from momex_opt.cli import main
from momex_opt.results import (MANIFEST_NAME, next_free_path, save_figure, staged_run_dir,
                               write_atomic, write_json)

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
EQ45 = PROBLEMS / "eq45_two_craft.toml"
RECONF = PROBLEMS / "reconfiguration" / "reconf_eq45_pair.toml"


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def one_line_error(err, *words):
    """stderr is one ``momex: error:`` line (no traceback) holding every word."""
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("momex: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, err)


def listing(folder):
    return sorted(p.name for p in Path(folder).iterdir())


# ================================================================== attacks that hold
# --- write_atomic / write_json / save_figure
def test_no_write_replaces_an_existing_file_or_link(tmp_path):
    f = tmp_path / "a.json"
    f.write_text("user")
    link = tmp_path / "dangling.json"
    link.symlink_to(tmp_path / "nowhere")
    for target in (f, link):
        with pytest.raises(FileExistsError):
            write_atomic(target, "new")
        with pytest.raises(FileExistsError):
            write_json(target, {"a": 1})
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with pytest.raises(FileExistsError):
        save_figure(plt.figure(), f)
    assert f.read_text() == "user" and not (tmp_path / "nowhere").exists()
    assert listing(tmp_path) == ["a.json", "dangling.json"]        # no temporary left


def test_overwrite_refuses_folders_and_never_writes_through_a_link(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    (d / "keep").write_text("k")
    with pytest.raises(IsADirectoryError):
        write_atomic(d, "x", overwrite=True)
    assert listing(d) == ["keep"]
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    link = tmp_path / "link.txt"
    link.symlink_to(victim)
    write_atomic(link, "new", overwrite=True)      # replaces the link, not its target
    assert victim.read_text() == "precious" and not link.is_symlink()
    assert link.read_text() == "new"


def test_overwrite_is_atomic_for_a_concurrent_reader(tmp_path):
    f = tmp_path / "f.bin"
    a, b = b"A" * 400_000, b"B" * 400_000
    write_atomic(f, a)
    seen, stop = set(), threading.Event()

    def reader():
        while not stop.is_set():
            try:
                data = f.read_bytes()
            except FileNotFoundError:
                data = b"gone"
            seen.add(data[:1] + data[-1:] + bytes([len(data) == 400_000]))

    t = threading.Thread(target=reader)
    t.start()
    for k in range(40):
        write_atomic(f, a if k % 2 else b, overwrite=True)
    stop.set()
    t.join()
    assert seen <= {b"AA\x01", b"BB\x01"}        # never missing, never partial, never mixed


# --- next_free_path
@pytest.mark.parametrize("name, first", [("a.certificate.json", "a.certificate-1.json"),
                                         ("noext", "noext-1"), (".hidden", ".hidden-1"),
                                         ("fig.png", "fig-2.png")])
def test_next_free_path_odd_names(tmp_path, name, first):
    (tmp_path / name).write_text("u")
    (tmp_path / "fig-1.png").write_text("u")          # a numbered name already taken
    for reserve in (False, True):
        got = next_free_path(tmp_path / name, reserve=reserve)
        assert got.name == first
        assert got.read_text() == "" if reserve else not got.exists()
        if reserve:
            got.unlink()


def test_next_free_path_skips_dangling_links_and_folders(tmp_path):
    (tmp_path / "x.png").write_text("1")
    (tmp_path / "x-1.png").symlink_to(tmp_path / "nowhere")
    (tmp_path / "x-2.png").mkdir()
    for reserve in (False, True):
        assert next_free_path(tmp_path / "x.png", reserve=reserve).name == "x-3.png"
    assert not (tmp_path / "nowhere").exists()


def test_next_free_path_race_many_threads(tmp_path):
    got, barrier = [], threading.Barrier(16)

    def take():
        barrier.wait()
        for _ in range(10):
            got.append(next_free_path(tmp_path / "r.json"))

    ts = [threading.Thread(target=take) for _ in range(16)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert len(got) == 160 == len(set(got)) == len(listing(tmp_path))


def test_next_free_path_missing_parent_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        next_free_path(tmp_path / "no" / "f.png")


# --- staged_run_dir
@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_staged_run_dir_removes_partial_on_error(tmp_path, exc):
    with pytest.raises(exc):
        with staged_run_dir(tmp_path, "run") as (tmp, holder):
            (tmp / "half.json").write_text("{")
            raise exc()
    assert listing(tmp_path) == [] and holder["path"] is None


def test_staged_run_dir_never_reuses_a_folder(tmp_path, monkeypatch):
    import datetime as dt

    class Frozen(dt.datetime):
        @classmethod
        def now(cls, tz=None):
            return dt.datetime(2026, 1, 2, 3, 4, 5)

    monkeypatch.setattr(results._dt, "datetime", Frozen)
    taken = tmp_path / "run-20260102-030405"
    taken.mkdir()
    (taken / "user.txt").write_text("mine")
    (tmp_path / "run-20260102-030405-1").symlink_to(tmp_path / "nowhere")   # a dangling link
    paths = []
    for _ in range(3):
        with staged_run_dir(tmp_path, "run") as (tmp, holder):
            (tmp / "out.txt").write_text("x")
        paths.append(holder["path"].name)
    assert paths == ["run-20260102-030405-2", "run-20260102-030405-3",
                     "run-20260102-030405-4"]
    assert listing(taken) == ["user.txt"]
    assert not any(n.endswith(".partial") for n in listing(tmp_path))


# --- certify --out
def test_certify_out_refusals(tmp_path, capsys):
    base = ["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--out"]
    existing = tmp_path / "c.json"
    existing.write_text("user")
    assert main(base + [str(existing)]) == 2
    one_line_error(capsys.readouterr().err, "--out", "exists")
    target = tmp_path / "t.json"
    target.write_text("user")
    link = tmp_path / "l.json"
    link.symlink_to(target)
    dangling = tmp_path / "d.json"
    dangling.symlink_to(tmp_path / "nowhere.json")
    folder = tmp_path / "f.json"
    folder.mkdir()
    for bad in (link, dangling, folder, Path(os.devnull)):
        assert main(base + [str(bad), "--force"]) == 2
        one_line_error(capsys.readouterr().err, "--out", "regular files only")
    assert target.read_text() == "user" and existing.read_text() == "user"
    assert not (tmp_path / "nowhere.json").exists()
    assert main(base + [str(tmp_path / "no" / "c.json")]) == 2
    one_line_error(capsys.readouterr().err, "--out", "does not exist")


SETPRIV = shutil.which("setpriv")


def as_nobody(args, cwd):
    env = {**os.environ, "MPLCONFIGDIR": str(cwd / "mpl"), "MPLBACKEND": "Agg"}
    (cwd / "mpl").mkdir(exist_ok=True)
    os.chmod(cwd / "mpl", 0o777)
    return subprocess.run([SETPRIV, "--reuid=65534", "--regid=65534", "--clear-groups",
                           sys.executable, "-m", "momex_opt.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture
def readonly():
    """``base/ro``, a folder an unprivileged user cannot write into (base under /tmp:
    pytest's own folders are private to root)."""
    import tempfile
    if os.geteuid() != 0 or SETPRIV is None:
        pytest.skip("needs root and setpriv to run as an unprivileged user")
    base = Path(tempfile.mkdtemp(prefix="momex-rt-"))
    os.chmod(base, 0o755)
    ro = base / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    yield ro
    shutil.rmtree(base)


def test_out_in_a_read_only_folder_certify_simulate_reproduce(readonly):
    cwd = readonly.parent
    for args in (["certify", str(EQ45), "--kp-n2", "4.5", "--out", "ro/c.json"],
                 ["simulate", str(EQ45), "--orbits", "0.01", "--out", "ro/sub"],
                 ["reproduce", "--no-simulation", "--no-optimization", "--out", "ro"]):
        r = as_nobody(args, cwd)
        assert r.returncode == 2, r.stderr
        one_line_error(r.stderr, "--out", "not writable")
    assert listing(readonly) == []


# --- CLI bad input
@pytest.fixture
def bad_files(tmp_path):
    (tmp_path / "latin1.toml").write_bytes(b"source = \"caf\xe9\"\n")
    (tmp_path / "syntax.toml").write_text("source = \n[orbit\n")
    (tmp_path / "folder.toml").mkdir()
    unknown = EQ45.read_text().replace("[orbit]\n", "[orbit]\nsemimajor = 1.0\n")
    (tmp_path / "unknown.toml").write_text(unknown)
    negkd = EQ45.read_text().replace("kd = 0.0", "kd = -0.5")
    (tmp_path / "negkd.toml").write_text(negkd)
    return tmp_path


@pytest.mark.parametrize("verb", ["equilibrium", "stability", "certify", "simulate",
                                  "reconfigure"])
@pytest.mark.parametrize("which, words", [("missing.toml", ["no such"]),
                                          ("folder.toml", ["folder"]),
                                          ("latin1.toml", ["UTF-8"]),
                                          ("syntax.toml", ["TOML"]),
                                          ("unknown.toml", ["semimajor"]),
                                          ("negkd.toml", ["control.kd"])])
def test_every_verb_bad_file_is_one_line(bad_files, verb, which, words, capsys):
    if verb == "reconfigure" and which in ("unknown.toml", "negkd.toml"):
        words = ["formation"]          # a problem file is not a reconfiguration file
    extra = ["--kp-n2", "4"] if verb == "certify" else []
    assert main([verb, str(bad_files / which), *extra]) == 2
    one_line_error(capsys.readouterr().err, *words)


@pytest.mark.parametrize("argv, words", [
    (["stability", str(EQ45), "--kd", "-1"], ["--kd"]),
    (["stability", str(EQ45), "--kd", "nan"], ["--kd"]),
    (["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "-1"], ["--kd"]),
    (["certify", str(EQ45), "--kp-n2", "nan"], ["kp"]),
    (["certify", str(EQ45), "--kp-n2", "inf"], ["kp"]),
    (["simulate", str(EQ45), "--kp-n2", "nan"], ["--kp-n2"]),
    (["simulate", str(EQ45), "--kp-n2", "inf"], ["--kp-n2"]),
    (["simulate", str(EQ45), "--kd-n", "-1"], ["--kd-n"]),
    (["simulate", str(EQ45), "--orbits", "0"], ["--orbits"]),
    (["simulate", str(EQ45), "--orbits", "-1"], ["--orbits"]),
    (["simulate", str(EQ45), "--orbits", "1e9"], ["--orbits"]),
    (["simulate", str(EQ45), "--orbits", "nan"], ["--orbits"]),
    (["simulate", str(EQ45), "--inclination-deg", "1000"], ["--inclination-deg"]),
    (["reconfigure", str(RECONF), "--intervals", "0"], ["--intervals"]),
    (["reconfigure", str(RECONF), "--intervals", "-1"], ["--intervals"]),
    (["reconfigure", str(RECONF), "--intervals", "1000000000"], ["--intervals"]),
])
def test_bad_numbers_are_one_line(argv, words, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path / "o")] if argv[0] != "stability" else argv) == 2
    one_line_error(capsys.readouterr().err, *words)
    assert not (tmp_path / "o").exists()


def test_verbose_and_quiet_refused_and_help_works(capsys):
    with pytest.raises(SystemExit) as e:
        main(["-v", "-q", "equilibrium", str(EQ45)])
    assert e.value.code == 2
    for verb in ([], ["equilibrium"], ["stability"], ["reproduce"], ["certify"], ["verify"],
                 ["simulate"], ["reconfigure"]):
        with pytest.raises(SystemExit) as e:
            main([*verb, "--help"])
        assert e.value.code == 0
        assert "usage: momex" in capsys.readouterr().out


# --- manifests
def git_head():
    r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else None


def check_manifest(m, argv, files, t0, t1):
    assert m["call"] == ["momex", *argv]
    assert [(f["path"], f["sha256"]) for f in m["problem_files"]] == \
        [(str(Path(f).resolve()), sha(f)) for f in files]
    assert 0 < m["wall_time_s"] <= t1 - t0
    head = git_head()
    assert (m["git"] or {}).get("commit") == head


def test_simulate_manifest_through_a_symlinked_problem(tmp_path, capsys):
    link = tmp_path / "linked.toml"
    link.symlink_to(EQ45)
    argv = ["simulate", str(link), "--orbits", "0.01", "--no-j2", "--controller", "none",
            "--out", str(tmp_path / "res")]
    t0 = time.time()
    assert main(argv) == 0
    t1 = time.time()
    (run,) = (tmp_path / "res").iterdir()
    check_manifest(json.loads((run / MANIFEST_NAME).read_text()), argv, [EQ45], t0, t1)


def test_reconfigure_manifest(tmp_path, capsys):
    argv = ["reconfigure", str(RECONF), "--intervals", "20", "--out", str(tmp_path / "res")]
    t0 = time.time()
    main(argv)
    t1 = time.time()
    (run,) = (tmp_path / "res").iterdir()
    m = json.loads((run / MANIFEST_NAME).read_text())
    check_manifest(m, argv, [RECONF], t0, t1)
    assert m["intervals"] == 20 and m["seeds"] is None


# --- problem files
def test_problems_dir_with_a_bad_file_is_one_line(tmp_path, capsys):
    d = tmp_path / "p"
    d.mkdir()
    shutil.copy(EQ45, d)
    (d / "zz.toml").write_text(EQ45.read_text().replace("[control]", "[control]\nkpp = 1"))
    assert main(["-q", "reproduce", "--no-simulation", "--no-optimization", "--problems",
                 str(d), "--out", str(tmp_path / "res")]) == 2
    one_line_error(capsys.readouterr().err, "zz.toml", "control.kpp")
    assert not (tmp_path / "res").exists() or listing(tmp_path / "res") == []


# ================================================================== findings
# F1: reconfigure did not check --out before the solve, nor turn an OSError into a line
def test_reconfigure_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("user")
    assert main(["reconfigure", str(RECONF), "--intervals", "20", "--out", str(f)]) == 2
    one_line_error(capsys.readouterr().err, "--out")
    assert f.read_text() == "user"


def test_reconfigure_out_in_a_read_only_folder(readonly):
    for out in ("ro", "ro/sub"):
        r = as_nobody(["reconfigure", str(RECONF), "--intervals", "20", "--out", out],
                      readonly.parent)
        assert r.returncode == 2, r.stderr
        one_line_error(r.stderr, "--out", "not writable")
        assert r.stdout == ""          # refused before the solve
    assert listing(readonly) == []


# F2: the temporary name (".NAME.XXXXXXXX.tmp") overflowed NAME_MAX for a long valid name
def name_max(folder):
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def test_write_atomic_takes_any_name_the_file_system_takes(tmp_path):
    name = "a" * (name_max(tmp_path) - 5) + ".json"
    for overwrite in (False, True):
        write_atomic(tmp_path / name, f"{overwrite}", overwrite=overwrite)
        assert (tmp_path / name).read_text() == f"{overwrite}"
    assert listing(tmp_path) == [name]


def test_certify_out_with_a_long_name(tmp_path, capsys):
    out = tmp_path / ("c" * (name_max(tmp_path) - 5) + ".json")
    assert main(["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--out",
                 str(out)]) == 0
    assert json.loads(out.read_text())["kind"]


# F3: two gains printing alike with :g (or a gain listed twice) gave the same certificate
# file name, and reproduce died on FileExistsError with a traceback
def test_reproduce_gains_that_print_alike(tmp_path, capsys):
    d = tmp_path / "p"
    d.mkdir()
    (d / "eq45.toml").write_text(EQ45.read_text().replace(
        "kp_n2 = [4.01, 3.99, 8.0]", "kp_n2 = [4.01, 4.0100001, 8.0, 8.0]"))
    assert main(["-q", "reproduce", "--no-simulation", "--no-optimization", "--problems",
                 str(d), "--out", str(tmp_path / "res")]) == 0
    (run,) = (tmp_path / "res").iterdir()
    s = json.loads((run / "summary.json").read_text())
    files = [c["file"] for c in s["problems"]["eq45"]["certificates"]]
    assert len(files) == 4 == len(set(files))
    for c, f in zip(s["problems"]["eq45"]["certificates"], files):
        d = json.loads((run / "certificates" / f).read_text())
        n2 = d["problem"]["mean_motion_rad_s"] ** 2
        assert d["gains"]["kp"][0] / n2 == pytest.approx(c["kp_n2"], rel=1e-12)


# F4: a Ctrl-C (or an error) while the finished folder was moved into place left the
# whole ".run-*.partial" folder and an empty reserved run folder behind
@pytest.mark.parametrize("where, exc", [("rename", KeyboardInterrupt),
                                        ("rename", OSError), ("chmod", KeyboardInterrupt)])
def test_staged_run_dir_interrupted_while_moving_into_place(tmp_path, monkeypatch, where,
                                                            exc):
    real = getattr(os, where)

    def boom(*a, **k):
        if str(a[0]).endswith(".partial"):
            raise exc()
        return real(*a, **k)

    monkeypatch.setattr(results.os, where, boom)
    with pytest.raises(exc):
        with staged_run_dir(tmp_path, "run") as (tmp, holder):
            (tmp / "out.txt").write_text("x")
    monkeypatch.undo()
    assert listing(tmp_path) == [] and holder["path"] is None


# F5: manifests hashed (and read the seeds of) the problem files when the run ENDED, so a
# file edited during a run was recorded with the edited bytes, not the ones the run used
def edit_during(monkeypatch, module, name, victim):
    real = getattr(module, name)

    def wrapped(*a, **k):
        with open(victim, "a", encoding="utf-8") as f:
            f.write("# edited while the run was going\n")
        return real(*a, **k)

    monkeypatch.setattr(module, name, wrapped)


def test_simulate_manifest_hashes_the_bytes_it_read(tmp_path, monkeypatch, capsys):
    import momex_opt.sim
    f = tmp_path / "eq45.toml"
    shutil.copy(EQ45, f)
    before = sha(f)
    edit_during(monkeypatch, momex_opt.sim, "simulate", f)
    assert main(["simulate", str(f), "--orbits", "0.01", "--no-j2", "--controller", "none",
                 "--out", str(tmp_path / "res")]) == 0
    (run,) = (tmp_path / "res").iterdir()
    m = json.loads((run / MANIFEST_NAME).read_text())
    assert sha(f) != before
    assert m["problem_files"] == [{"path": str(f.resolve()), "sha256": before}]


def test_reconfigure_manifest_hashes_the_bytes_it_read(tmp_path, monkeypatch, capsys):
    import momex_opt.ocp
    f = tmp_path / "r.toml"
    shutil.copy(RECONF, f)
    before = sha(f)
    edit_during(monkeypatch, momex_opt.ocp, "solve_reconfiguration", f)
    main(["reconfigure", str(f), "--intervals", "20", "--out", str(tmp_path / "res")])
    (run,) = (tmp_path / "res").iterdir()
    m = json.loads((run / MANIFEST_NAME).read_text())
    assert sha(f) != before
    assert m["problem_files"] == [{"path": str(f.resolve()), "sha256": before}]


def test_reproduce_manifest_hashes_the_bytes_it_read(tmp_path, monkeypatch, capsys):
    from momex_opt import reproduce as rp
    d = tmp_path / "p"
    d.mkdir()
    shutil.copy(EQ45, d)
    f = d / EQ45.name
    before = sha(f)
    edit_during(monkeypatch, rp.plots, "plot_stable_gain_sets", f)     # after the loads
    assert main(["-q", "reproduce", "--no-simulation", "--no-optimization", "--problems",
                 str(d), "--out", str(tmp_path / "res")]) == 0
    (run,) = (tmp_path / "res").iterdir()
    m = json.loads((run / MANIFEST_NAME).read_text())
    assert sha(f) != before
    assert m["problem_files"] == [{"path": str(f.resolve()), "sha256": before}]


# F6: --problems DIR without the reconfiguration files the run solves: exit 0 and not a
# word (not even a warning with -q); manifest and summary "skipped" did not name them
def test_problems_dir_missing_reconfiguration_files_says_so(tmp_path, capsys):
    from momex_opt.reproduce import RECONFIGURATION_CASES
    d = tmp_path / "p"
    (d / "reconfiguration").mkdir(parents=True)
    shutil.copy(EQ45, d)
    shutil.copy(RECONF, d / "reconfiguration")        # one of the four only
    from momex_opt import reproduce as rp
    rp_cases = dict(RECONFIGURATION_CASES)
    code = main(["-q", "reproduce", "--no-simulation", "--quick", "--problems", str(d),
                 "--out", str(tmp_path / "res")])
    err = capsys.readouterr().err
    assert code == 0
    missing = sorted(n for n, (_, q) in rp_cases.items()     # those a quick run solves
                     if n != RECONF.stem and q is not False)
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("momex: warning:"), err
    assert all(f"{n}.toml" in lines[0] for n in missing)
    assert f"{RECONF.stem}.toml" not in lines[0]
    (run,) = (tmp_path / "res").iterdir()
    for doc in ("manifest.json", "summary.json"):
        skipped = " ".join(json.loads((run / doc).read_text())["skipped"])
        assert all(n in skipped for n in missing), (doc, skipped)


# F7: a file (or folder) appearing at --out while certify works (another run, a user):
# write_atomic rightly refused to replace it, but the CLI died with a traceback
@pytest.mark.parametrize("force", [False, True])
def test_certify_out_taken_while_certifying(tmp_path, monkeypatch, capsys, force):
    import importlib
    mc = importlib.import_module("momex_opt.certify")   # the package, not the function
    out = tmp_path / "c.json"
    real = mc.certify

    def slow(*a, **k):
        if force:
            out.mkdir()
        else:
            out.write_text("user")
        return real(*a, **k)

    monkeypatch.setattr(mc, "certify", slow)
    code = main(["certify", str(EQ45), "--kp-n2", "4.5", "--kd", "0.001", "--out", str(out)]
                + (["--force"] if force else []))
    assert code == 2
    one_line_error(capsys.readouterr().err, "--out", str(out))
    assert (out.is_dir() and listing(out) == []) if force else out.read_text() == "user"
    assert listing(tmp_path) == ["c.json"]


# F8: next_free_path with a long name: once "-k" made it longer than the file system's
# limit it raised a bare ENAMETOOLONG OSError (not a free name, not its documented
# errors); with reserve=False it handed out a name in a folder that does not exist
def test_next_free_path_long_names_get_a_shortened_free_name(tmp_path):
    limit = name_max(tmp_path)
    name = "é" * ((limit - 4) // 2) + ".png"           # multi-byte, at the limit
    assert len(os.fsencode(name)) <= limit
    (tmp_path / name).write_text("user")
    got = []
    for reserve in (True, True, True, False):
        p = next_free_path(tmp_path / name, reserve=reserve)
        assert len(os.fsencode(p.name)) <= limit and p.suffix == ".png"
        assert p.name != name and p not in got
        got.append(p)
    assert (tmp_path / name).read_text() == "user"
    assert len(set(listing(tmp_path))) == 4           # the user's file and three reserved


def test_next_free_path_look_only_missing_parent_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        next_free_path(tmp_path / "no" / "f.png", reserve=False)


# F9: a problem file with a long (valid) name: the results folder "simulate-NAME-stamp"
# (and its ".partial") overflowed NAME_MAX; simulate blamed --out, reconfigure too
def test_long_problem_file_name_still_gets_a_results_folder(tmp_path, capsys):
    limit = name_max(tmp_path)
    f = tmp_path / ("p" * (limit - 5) + ".toml")
    shutil.copy(EQ45, f)
    assert main(["simulate", str(f), "--orbits", "0.01", "--no-j2", "--controller", "none",
                 "--out", str(tmp_path / "res")]) == 0
    (run,) = (tmp_path / "res").iterdir()
    assert run.name.startswith("simulate-ppp") and (run / MANIFEST_NAME).is_file()
    with staged_run_dir(tmp_path / "res2", "x" * limit) as (tmp, holder):
        (tmp / "a").write_text("a")
    assert len(os.fsencode(holder["path"].name)) <= limit and (holder["path"] / "a").exists()


# F10: a problem file whose name is not UTF-8 (bytes on Linux, surrogates in Python): the
# figure titles made of its name crashed matplotlib with a TypeError traceback
# (and the lines printed about it failed on a strict UTF-8 standard output, the usual one
# in an en_US.UTF-8 locale, as pytest's capture is)
@pytest.mark.parametrize("verb", ["simulate", "reconfigure", "certify"])
def test_non_utf8_problem_file_name(tmp_path, capsys, verb):
    f = Path(os.fsdecode(os.path.join(os.fsencode(tmp_path), b"caf\xe9.toml")))
    shutil.copy(RECONF if verb == "reconfigure" else EQ45, f)
    extra = {"simulate": ["--orbits", "0.01", "--no-j2", "--controller", "none"],
             "reconfigure": ["--intervals", "20"], "certify": ["--kp-n2", "4.5"]}[verb]
    out = tmp_path / "res"
    if verb == "certify":
        out.mkdir()
        out = out / os.fsdecode(b"caf\xe9.json")
    assert main([verb, str(f), *extra, "--out", str(out)]) in (0, 1)
    (run,) = (tmp_path / "res").iterdir()
    if verb == "certify":
        m = json.loads(run.read_text())["stats"]["provenance"]
    else:
        m = json.loads((run / MANIFEST_NAME).read_text())
    assert m["problem_files"][0]["sha256"] == sha(f)
    assert "caf\ufffd" in capsys.readouterr().out


# F11: git_commit() honoured GIT_DIR / GIT_WORK_TREE from the caller's environment (set in
# git hooks, "git rebase -x", some CI), so a run from this checkout could be recorded with
# another repository's commit, or with none
def test_git_commit_ignores_the_callers_git_environment(tmp_path, monkeypatch):
    head = git_head()
    if head is None:
        pytest.skip("not a git checkout")
    other = tmp_path / "other"
    other.mkdir()
    env = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
           "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}
    for cmd in (["git", "init", "-q"], ["git", "commit", "-q", "--allow-empty", "-m", "x"]):
        subprocess.run(cmd, cwd=other, check=True, env=env, capture_output=True)
    (other / "__init__.py").write_text("")
    subprocess.run(["git", "add", "__init__.py"], cwd=other, check=True, capture_output=True)
    subprocess.run(["git", "commit", "-q", "-m", "y"], cwd=other, check=True, env=env,
                   capture_output=True)
    monkeypatch.setenv("GIT_DIR", str(other / ".git"))
    monkeypatch.setenv("GIT_WORK_TREE", str(other))
    got = results.git_commit()
    assert got is not None and got["commit"] == head


# F12: a problem "file" that is a pipe hung every verb (open() waits for a writer); a
# device like /dev/zero was read until memory ran out (MemoryError traceback, or the OOM
# killer on a machine without limits)
def run_cli(args, timeout=60):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "momex_opt.cli", *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_problem_file_that_is_a_pipe_or_device(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for target in (fifo, Path("/dev/zero")):
        for verb in (["equilibrium"], ["reconfigure"]):
            r = run_cli([*verb, str(target)], timeout=60)
            assert r.returncode == 2, r.stderr
            one_line_error(r.stderr, str(target), "not a regular file")


def test_huge_problem_file_is_refused_unread(tmp_path, capsys):
    from momex_opt.problems import MAX_PROBLEM_FILE_BYTES
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(MAX_PROBLEM_FILE_BYTES + 1)          # sparse: no disk used
    assert main(["equilibrium", str(big)]) == 2
    one_line_error(capsys.readouterr().err, "big.toml", "larger than")


# F13: standard output closed (momex ... >&-) or on a full disk (> /dev/full): an
# AttributeError / OSError traceback instead of a line on standard error
@pytest.mark.parametrize("how", ["closed", "full"])
def test_stdout_closed_or_full(tmp_path, how):
    if how == "full" and not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    redirect = ">&-" if how == "closed" else ">/dev/full"
    r = subprocess.run(["bash", "-c", f'"$@" {redirect}', "_", sys.executable, "-m",
                        "momex_opt.cli", "equilibrium", str(EQ45)], env=env,
                       stderr=subprocess.PIPE, text=True, timeout=120)
    assert "Traceback" not in r.stderr, r.stderr
    if how == "full":
        assert r.returncode == 1
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("momex: failed: standard output"), \
            r.stderr
    else:                    # nowhere to write: like > /dev/null
        assert r.returncode == 0 and r.stderr == ""


# F14: the disk filling up (or any OSError) while reproduce writes its folder: a traceback,
# where simulate and reconfigure say "--out DIR: No space left on device"
@pytest.mark.parametrize("verb", ["reproduce", "simulate", "reconfigure"])
def test_disk_full_while_writing_results(tmp_path, monkeypatch, capsys, verb):
    import errno
    real = results.write_atomic

    def full(path, data, overwrite=False):
        if Path(path).name in ("summary.json", "solution.json"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, data, overwrite=overwrite)

    monkeypatch.setattr(results, "write_atomic", full)
    argv = {"reproduce": ["-q", "reproduce", "--no-simulation", "--no-optimization"],
            "simulate": ["simulate", str(EQ45), "--orbits", "0.01", "--no-j2",
                         "--controller", "none"],
            "reconfigure": ["reconfigure", str(RECONF), "--intervals", "20"]}[verb]
    assert main([*argv, "--out", str(tmp_path / "res")]) == 2
    one_line_error(capsys.readouterr().err, "--out", "No space left on device")
    assert listing(tmp_path / "res") == []
