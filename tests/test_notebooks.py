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
    if path.stem == "stability_walkthrough":
        # what the story shows: Eq. (38) 13 n^2 and the kd = 0 window (10 - 1/16, 10) n^2
        import momex_opt as mx
        n2 = ns["n2"]
        assert abs(mx.critical_gain(ns["five"]) / n2 - 13.0) < 1e-9
        assert abs(mx.stable_gains(ns["five"])[0][0] / n2 - (10 - 1 / 16)) < 1e-9
    if path.stem == "section5_reproduction":
        # bounded at 4.01 n^2, flipped towards z1 = -10 m at 3.99 n^2 (Sec. V, Fig. 5);
        # simulation vs Eq. (41)/(43) well under a metre (paper: 0.06 m, 0.15 m)
        assert ns["runs"][4.01].hill[-1, 0, 2] > 0
        assert min(abs(ns["runs"][3.99].hill[:, 0, 2] + 10.0)) < 1.0
        assert max(ns["diff"]) < 1.0
