"""Notebooks (jupytext percent scripts) run top to bottom on the public API."""

from pathlib import Path
import runpy

import matplotlib
import pytest

matplotlib.use("Agg")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.py"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ns = runpy.run_path(str(path), run_name="__main__")
    assert ns, "the notebook defined nothing"
