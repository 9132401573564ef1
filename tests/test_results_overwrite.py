"""Overwrite on request only, and the race-safe next free name (momex_opt.results)."""

import os
from concurrent.futures import ThreadPoolExecutor
import json

import pytest

from momex_opt import results


def test_overwrite_replaces_only_when_asked(tmp_path):
    f = tmp_path / "a.json"
    results.write_json(f, {"x": 1})
    with pytest.raises(FileExistsError, match="overwrite=True"):
        results.write_json(f, {"x": 2})
    assert json.loads(f.read_text()) == {"x": 1}
    inode = f.stat().st_ino
    results.write_json(f, {"x": 2}, overwrite=True)
    assert json.loads(f.read_text()) == {"x": 2}
    assert f.stat().st_ino != inode          # a new file renamed in, not rewritten in place
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]   # no temporary left


def test_overwrite_keeps_a_hard_link_to_the_old_file_intact(tmp_path):
    # os.replace swaps the name; another name of the old file still reads the old bytes
    f, other = tmp_path / "a.txt", tmp_path / "b.txt"
    results.write_atomic(f, "old")
    os.link(f, other)
    results.write_atomic(f, "new", overwrite=True)
    assert f.read_text() == "new" and other.read_text() == "old"


def test_overwrite_refuses_a_folder(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    with pytest.raises(IsADirectoryError, match="replaces files only"):
        results.write_atomic(d, b"x", overwrite=True)
    assert d.is_dir() and list(d.iterdir()) == []


def test_a_dangling_symlink_is_not_written_through(tmp_path):
    link = tmp_path / "l.json"
    link.symlink_to(tmp_path / "elsewhere.json")
    with pytest.raises(FileExistsError):
        results.write_json(link, {"x": 1})
    assert not (tmp_path / "elsewhere.json").exists()


def test_save_figure_overwrite(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    f = tmp_path / "fig.png"
    results.save_figure(plt.figure(), f)
    with pytest.raises(FileExistsError):
        results.save_figure(plt.figure(), f)
    results.save_figure(plt.figure(figsize=(2, 1)), f, dpi=50, overwrite=True)
    from matplotlib.image import imread
    assert imread(f).shape[:2] == (50, 100)   # 2 x 1 inch at 50 dpi: the new figure


def test_next_free_path_numbers_after_the_stem(tmp_path):
    f = tmp_path / "fig.png"
    assert results.next_free_path(f, reserve=False) == f
    assert not f.exists()                     # reserve=False only looks
    assert results.next_free_path(f) == f and f.exists() and f.stat().st_size == 0
    assert results.next_free_path(f) == tmp_path / "fig-1.png"
    assert results.next_free_path(f) == tmp_path / "fig-2.png"
    c = tmp_path / "a.certificate.json"
    c.write_text("{}")
    assert results.next_free_path(c).name == "a.certificate-1.json"
    n = tmp_path / "noext"
    n.write_text("")
    assert results.next_free_path(n).name == "noext-1"


def test_next_free_path_fills_a_reserved_name_with_overwrite(tmp_path):
    f = tmp_path / "s.json"
    f.write_text("user's")
    p = results.next_free_path(f)
    results.write_json(p, {"ok": True}, overwrite=True)
    assert f.read_text() == "user's" and json.loads(p.read_text()) == {"ok": True}


def test_next_free_path_is_race_safe(tmp_path):
    f = tmp_path / "r.txt"
    with ThreadPoolExecutor(8) as ex:
        got = list(ex.map(lambda _: results.next_free_path(f), range(40)))
    # 40 concurrent callers, 40 distinct names: r.txt, r-1.txt ... r-39.txt
    assert sorted(p.name for p in got) == sorted(
        ["r.txt"] + [f"r-{k}.txt" for k in range(1, 40)])


def test_next_free_path_gives_up(tmp_path, monkeypatch):
    monkeypatch.setattr(results, "MAX_FREE_NAME_TRIES", 2)
    f = tmp_path / "x.txt"
    for _ in range(3):
        results.next_free_path(f)
    with pytest.raises(FileExistsError, match="2 numbered names"):
        results.next_free_path(f)
