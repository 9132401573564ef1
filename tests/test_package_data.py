"""The paper's problem files ship with the package and are found through
importlib.resources in an editable install and in an installed wheel, from any folder.

The reference is the repository's own problems/ folder, byte for byte.
"""

import hashlib
import json
import os
from pathlib import Path
import subprocess
import sys
import zipfile

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


def repo_files():
    """{path relative to problems/: sha256} of the repository's problem files."""
    return {str(p.relative_to(PROBLEMS)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(PROBLEMS.rglob("*.toml"))}


PROBE = """
import hashlib, json, momex_opt
from momex_opt.problems import default_problems_dir
d = default_problems_dir()
print(json.dumps({"package": momex_opt.__file__, "dir": str(d),
                  "files": {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
                            for p in sorted(d.rglob("*.toml"))}}))
"""


def probe(cwd, pythonpath=None):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if pythonpath:
        env["PYTHONPATH"] = str(pythonpath)
    r = subprocess.run([sys.executable, "-c", PROBE], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_repository_has_files_to_ship():
    names = set(repo_files())
    assert {"eq45_two_craft.toml", "reconfiguration/reconf_eq45_pair.toml"} <= names


def test_editable_install_finds_the_repository_files(tmp_path):
    # from an empty folder nothing but the installed package can be imported
    got = probe(tmp_path)
    if not Path(got["package"]).resolve().is_relative_to(ROOT):
        pytest.skip(f"momex_opt is not an editable install of this checkout "
                    f"({got['package']})")
    assert Path(got["dir"]).resolve() == PROBLEMS.resolve()   # the files users edit
    assert got["files"] == repo_files()


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    import shutil
    out = tmp_path_factory.mktemp("wheel")
    # built from a copy, so the build leaves nothing (build/, *.egg-info) in the checkout;
    # the problem_files link is copied as a link, as git checks it out
    src = tmp_path_factory.mktemp("src") / "momex_opt"
    shutil.copytree(ROOT, src, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "results", "mutants", "__pycache__",
        ".hypothesis", ".pytest_cache"))
    assert (src / "momex_opt" / "problem_files").is_symlink()
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w",
                        str(out), str(src)], capture_output=True, text=True, timeout=600)
    if r.returncode != 0 and "setuptools" in r.stderr and "No matching distribution" \
            in r.stderr:
        pytest.skip("no build backend available to pip (offline)")
    assert r.returncode == 0, r.stderr
    (whl,) = out.glob("momex_opt-*.whl")
    return whl


def test_wheel_holds_the_problem_files(wheel):
    with zipfile.ZipFile(wheel) as z:
        shipped = {n[len("momex_opt/problem_files/"):]: hashlib.sha256(z.read(n)).hexdigest()
                   for n in z.namelist()
                   if n.startswith("momex_opt/problem_files/") and n.endswith(".toml")}
        links = [i.filename for i in z.infolist() if (i.external_attr >> 16) & 0o170000
                 == 0o120000]
    assert shipped == repo_files()
    assert links == []            # real files in the wheel, not the checkout's link


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    target = tmp_path_factory.mktemp("site")
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                        "--target", str(target), str(wheel)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    return target


def test_installed_wheel_finds_its_own_copy(installed, tmp_path):
    got = probe(tmp_path, pythonpath=installed)
    assert Path(got["package"]).resolve().is_relative_to(installed.resolve())
    assert Path(got["dir"]).resolve().is_relative_to(installed.resolve())
    assert got["files"] == repo_files()


def test_reproduce_from_an_empty_folder_uses_the_shipped_files(installed, tmp_path):
    cwd = tmp_path / "empty"
    cwd.mkdir()
    env = {**{k: v for k, v in os.environ.items() if k != "PYTHONPATH"},
           "PYTHONPATH": str(installed), "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, "-m", "momex_opt.cli", "-q", "reproduce",
                        "--no-simulation", "--no-optimization"], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr
    (run,) = (cwd / "results").iterdir()
    m = json.loads((run / "manifest.json").read_text())
    shipped = Path(m["problems_dir"]).resolve()
    assert shipped.is_relative_to(installed.resolve())
    assert {str(Path(f["path"]).relative_to(shipped)): f["sha256"]
            for f in m["problem_files"]} == \
        {k: v for k, v in repo_files().items() if "/" not in k}
