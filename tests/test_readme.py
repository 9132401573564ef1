"""The README's Python examples run as pasted (in one namespace, in order), and the one
that shows a bad-input error raises exactly that error."""

from pathlib import Path
import re

import pytest

import momex_opt as mx

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.parametrize("runs", [2])
def test_readme_examples_run(tmp_path, monkeypatch, runs):
    # as pasted, twice in a row in the same folder: the files the first run saved are
    # kept, and the second run writes next to them instead of failing on them
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    assert len(blocks) == 4
    for run in range(runs):
        ns = {}
        for code in blocks[:-1]:
            exec(compile(code, str(README), "exec"), ns)
        assert ns["sol"].success and ns["sol"].objective > 0
        assert ns["flown"].terminal_position_error_m.max() < 1.0
        assert set(ns["closed"].controller_logs["mpc"].status) == {"solved"}
        assert ns["cert"].decay_rate < -mx.spectral_abscissa(
            mx.inplane_matrices(ns["five"], 13.5 * ns["n2"], ns["orbit"].n)[0])
        with pytest.raises(mx.InfeasibleEquilibriumError, match=r"positions\[1\] has x = -100 m"):
            exec(compile(blocks[-1], str(README), "exec"), ns)
    names = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    assert names == ["five.certificate-1.json", "five.certificate.json",
                     "pair_pd-1.nc", "pair_pd.nc"]
