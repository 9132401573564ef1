"""Results are written to new files and folders only."""

import json

import pytest

from momex_opt.results import staged_run_dir, write_json


def test_write_json_refuses_to_overwrite(tmp_path):
    f = tmp_path / "a.json"
    write_json(f, {"x": float("inf")})
    assert json.loads(f.read_text()) == {"x": "inf"}
    with pytest.raises(FileExistsError):
        write_json(f, {"x": 1})
    assert json.loads(f.read_text()) == {"x": "inf"}


def test_staged_dir_is_removed_on_error(tmp_path):
    with pytest.raises(RuntimeError):
        with staged_run_dir(tmp_path, "run") as (tmp, holder):
            (tmp / "partial.txt").write_text("x")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_staged_dir_moves_into_a_new_name(tmp_path):
    names = []
    for _ in range(3):
        with staged_run_dir(tmp_path, "run") as (tmp, holder):
            (tmp / "f.txt").write_text("x")
        names.append(holder["path"])
    assert len(set(names)) == 3 and all((p / "f.txt").exists() for p in names)


def test_results_get_the_usual_permissions_not_private_temp_ones(tmp_path):
    import os
    mask = os.umask(0o022)
    try:
        with staged_run_dir(tmp_path, "run") as (tmp, holder):
            write_json(tmp / "summary.json", {"x": 1})
        assert (holder["path"].stat().st_mode & 0o777) == 0o755
        assert ((holder["path"] / "summary.json").stat().st_mode & 0o777) == 0o644
    finally:
        os.umask(mask)
