"""problems: what the ninth mutation pass found unpinned (issue 13): the folder of the
shipped problem files and the seeds a file uses (for run manifests), against the
checkout's ``problems/`` and files written here."""

import pytest

from momex_opt.exceptions import InputError


def test_default_problems_dir_is_the_checkouts_problems_folder():
    from pathlib import Path
    from momex_opt.problems import default_problems_dir
    here = Path(__file__).resolve().parent.parent / "problems"
    got = default_problems_dir()
    assert isinstance(got, Path) and got.is_dir()
    assert sorted(p.name for p in got.glob("*.toml")) == sorted(
        p.name for p in here.glob("*.toml"))
    assert (got / "reconfiguration").is_dir()


@pytest.mark.parametrize("kind", ["missing", "not a folder", "not a path"])
def test_default_problems_dir_without_the_data(monkeypatch, tmp_path, kind):
    import importlib.resources
    from momex_opt.problems import default_problems_dir
    root = tmp_path / "pkg"
    root.mkdir()
    if kind == "not a folder":
        (root / "problem_files").write_text("x")
    fake = root if kind != "not a path" else importlib.resources.files("json")
    monkeypatch.setattr(importlib.resources, "files", lambda name: (
        fake if name == "momex_opt" else None))
    if kind == "not a path":     # a Traversable that is not a pathlib.Path (zip import)
        class Zipped:
            def __truediv__(self, other):
                return self

            def is_dir(self):
                return True

            def __str__(self):
                return "zip:/momex_opt/problem_files"
        monkeypatch.setattr(importlib.resources, "files", lambda name: Zipped())
    with pytest.raises(InputError) as e:
        default_problems_dir()
    assert e.value.field == "problems_dir"
    where = ("zip:/momex_opt/problem_files" if kind == "not a path"
             else str(root / "problem_files"))
    assert str(e.value) == (f"problems_dir: the installed momex_opt has no problem_files "
                            f"folder ({where}); pass --problems DIR")


def test_problem_seeds_by_table(tmp_path):
    from momex_opt.problems import default_problems_dir, problem_seeds
    d = default_problems_dir()
    assert problem_seeds(d / "fig2b_random_pairs.toml") == {"formation.seed": 2}
    assert problem_seeds(d / "eq45_two_craft.toml") is None
    assert problem_seeds(str(d / "reconfiguration" / "reconf_eq45_pair.toml")) is None
    f = tmp_path / "r.toml"
    f.write_text('[start]\nkind = "pairs_random"\nseed = 5\n[target]\nseed = 9\n'
                 '[maneuver]\nseed = 3\n[formation]\nx = 1\n')
    assert problem_seeds(f) == {"start.seed": 5, "target.seed": 9}
    g = tmp_path / "s.toml"
    g.write_text('formation = 3\n[start]\nseed = 0\n')
    assert problem_seeds(g) == {"start.seed": 0}
