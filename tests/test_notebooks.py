"""Notebooks: jupytext pairs, executed as notebooks on the public API.

Every ``notebooks/*.py`` (percent format, the source of truth) is converted with
jupytext and executed by nbclient in the venv's ``python3`` kernel (ipykernel) with
``MPLBACKEND=Agg`` in the kernel's environment (the notebooks themselves leave the
backend alone, so Jupyter shows their figures inline). A probe cell appended to the
notebook prints, as one JSON line, the values this file checks; the checks run here,
in the test process, against closed forms, the paper and recomputed references.

A new ``.py`` in ``notebooks/`` is picked up automatically: it must have its committed
``.ipynb`` pair and must run; add an entry to ``PROBES`` to check its values.
"""

import json
from pathlib import Path

import jupytext        # the notebooks extra, part of the test extra (pyproject.toml)
import nbclient
import nbformat
import pytest

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.py"))
CELL_TIMEOUT = 300          # s per cell on a loaded 2-core machine (the longest: ~30 s)
MARKER = "MOMEX_NOTEBOOK_PROBE "

#: environment switches that shorten the long notebooks
ENV = {
    "mpc_closed_loop": {"MOMEX_MPC_NOTEBOOK_ORBITS": "1"},         # 10 orbits: ~70 s
    "reconfiguration": {"MOMEX_OCP_NOTEBOOK_INTERVALS": "40",      # 200: ~1 min
                        "MOMEX_OCP_NOTEBOOK_FIG2": "0"},   # ~1 min; test_ocp_problems.py
    "campaign_study": {"MOMEX_CAMPAIGN_NOTEBOOK_ORBITS": "1",      # 2 orbits x 6 runs
                       "MOMEX_CAMPAIGN_NOTEBOOK_RUNS": "3"},       # x gains: ~1 min
}

_PRELUDE = """
import json as _json


def _plain(o):
    return o.tolist() if hasattr(o, "tolist") else str(o)


"""

#: per notebook: the expression (in the notebook's namespace) of the dict to check
PROBES = {
    "campaign_study": """{
    "orbits": ORBITS, "runs": RUNS, "same": bool(same), "rows": len(df),
    "gains": sorted(set(df["sweep_kp_n2"].tolist())),
    "within": [[float(g), int(((df["sweep_kp_n2"] == g) & (df["status"] == "completed")
                             & (df["max_inplane_dev_m"] <= tol)).sum())]
               for g in sorted(set(df["sweep_kp_n2"].tolist()))],
    "summary": [[e["kp_n2"], e["runs"], list(e["p_within_tolerance"])]
                for e in result.summary()],
    "study_sweep": study.sweep,
}""",
    "mpc_closed_loop": """{
    "orbits": ORBITS,
    "table": {f"{case}|{law}": row for (case, law), row in table.items()},
}""",
    "reconfiguration": """{
    "sols": {k: {"success": bool(s.success), "objective": float(s.objective),
                 "terminal_position_m": float(s.violations["terminal_position_m"])}
             for k, s in (("sol0", sol0), ("sol1", sol1), ("sol5", sol5))},
    "paper": {str(k): v for k, v in paper.items()},
    "tracked": tracked.terminal_position_error_m,
    "open_loop": open_loop.terminal_position_error_m,
    "intervals": K,
    "fig2_skipped": sol_fig2 is None,
    "fig2_file_intervals": fig2_file.problem.intervals,
}""",
    "stability_walkthrough": """{
    "n": orbit.n, "n2": n2,
    "five_masses": five.masses, "five_positions": five.positions,
    "critical_gain": mx.critical_gain(five), "stable_gains": mx.stable_gains(five),
    "figures": [len(fig.axes), len(fig2.axes)],
}""",
    "section5_reproduction": """{
    "z1_end_401": runs[4.01].hill[-1, 0, 2],
    "z1_399": runs[3.99].hill[:, 0, 2],
    "diff": diff,
}""",
    "certificate_five_craft": """{
    "n": n, "n2": n2, "kc": kc,
    "five_positions": five.positions, "five_alpha": five.alpha, "five_masses": five.masses,
    "cert": {"success": bool(cert.success), "status": str(cert.status),
             "decay_rate": float(cert.decay_rate)},
    "refused": type(refused).__name__,
    "lmi_bad_success": bool(lmi_bad.success),
    "cert_lmi_decay_rate": float(cert_lmi.decay_rate),
    "path": str(path),
    "forged": forged.to_dict(),
    "rates": rates, "abscissas": abscissas, "v_ratio": v_ratio, "envelope": envelope,
    "figure_path": str(figure_path),
}""",
}


def _execute(path, tmp_path, monkeypatch):
    """Execute the notebook of ``path`` in ``tmp_path``; return (notebook, probe dict)."""
    nb = jupytext.read(path)
    probe = PROBES.get(path.stem)
    if probe is not None:
        nb.cells.append(nbformat.v4.new_code_cell(
            _PRELUDE + f"print({MARKER!r} + _json.dumps({probe}, default=_plain))"))
    monkeypatch.setenv("MPLBACKEND", "Agg")        # read by the kernel at its start
    for key, value in ENV.get(path.stem, {}).items():
        monkeypatch.setenv(key, value)
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    if probe is None:
        return nb, None
    lines = [line for out in nb.cells[-1].outputs if out.get("name") == "stdout"
             for line in out["text"].splitlines() if line.startswith(MARKER)]
    assert len(lines) == 1, nb.cells[-1].outputs
    return nb, json.loads(lines[0][len(MARKER):])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_pair_in_sync(path):
    """The committed .ipynb is jupytext's notebook of the .py, without outputs."""
    ipynb = path.with_suffix(".ipynb")
    assert ipynb.exists(), f"{ipynb.name} missing: run jupytext --sync {path.name}"
    expected = jupytext.read(path)
    actual = nbformat.read(ipynb, as_version=4)
    nbformat.validate(actual)
    assert ([(c.cell_type, c.source) for c in actual.cells]
            == [(c.cell_type, c.source) for c in expected.cells]), (
        f"{ipynb.name} differs from {path.name}: run jupytext --sync {path.name}")
    # pairing comes from jupytext.toml; a formats entry, if any, must agree with it
    assert actual.metadata.get("jupytext", {}).get("formats", "ipynb,py:percent") == (
        "ipynb,py:percent")
    # Jupyter and VS Code open it with the python3 kernel (the venv's ipykernel)
    assert actual.metadata.get("kernelspec", {}).get("name") == "python3", (
        f"{path.name}: no python3 kernelspec; copy the header of another notebook")
    for cell in actual.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, (
                f"{ipynb.name} is committed with outputs: clear them")


def test_notebook_pairs_have_their_py():
    """No orphan .ipynb: each has the .py it is paired with."""
    for ipynb in NB_DIR.glob("*.ipynb"):
        assert ipynb.with_suffix(".py").exists(), ipynb.name


def test_notebooks_leave_the_backend_alone():
    """Figures show inline in Jupyter: no notebook (and not momex_opt.plots) forces one."""
    for path in [*NOTEBOOKS, NB_DIR.parent / "momex_opt" / "plots.py"]:
        text = path.read_text(encoding="utf-8")
        assert "matplotlib.use(" not in text and "switch_backend" not in text, path.name


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path, monkeypatch):
    nb, ns = _execute(path, tmp_path, monkeypatch)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.output_type == "error"]
    assert errors == []
    check = CHECKS.get(path.stem)
    if check is not None:
        check(ns, tmp_path, path)


def test_figures_show_inline(tmp_path, monkeypatch):
    """Without MPLBACKEND the kernel's inline backend embeds the figures as PNGs."""
    path = NB_DIR / "stability_walkthrough.py"
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = jupytext.read(path)
    nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    pngs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
            if o.output_type == "display_data" and "image/png" in o.data]
    assert len(pngs) == 2        # the stable-gain sets and the formation


def check_mpc_closed_loop(ns, tmp_path, path):
    # one orbit of each law, J2: MPC (quadratic) holds each formation with less
    # delta-v than the paper's PD at the same thrust bound, and never fell back
    assert ns["orbits"] == 1.0
    t = ns["table"]
    for case, pd in (("eq45", "PD 4.01 n^2"), ("eq47", "PD 13.01 n^2")):
        assert t[f"{case}|MPC quadratic"]["dv_per_orbit_m_s"] < t[f"{case}|{pd}"]["dv_per_orbit_m_s"]
        assert t[f"{case}|MPC quadratic"]["fallbacks"] == 0


def check_reconfiguration(ns, tmp_path, path):
    # unperturbed: the exchange force alone (no propellant); with the 1 m offset the
    # optimum ends at rest on the target and spends less than Eq. (39) + PD, which
    # ends off the target after one orbit; tracking brings the J2 replay closer
    assert ns["intervals"] == 40
    s0, s1, s5 = (ns["sols"][k] for k in ("sol0", "sol1", "sol5"))
    assert s0["success"] and s1["success"] and s5["success"]
    assert s0["objective"] < 1e-6 and s5["objective"] < 1e-6
    assert set(ns["paper"]) == {"4.01", "8.0"}
    for r in ns["paper"].values():
        assert r["propellant_kg_m_s"] > s1["objective"]
        assert r["terminal_error_m"] > 100 * s1["terminal_position_m"]
    assert max(ns["tracked"]) < max(ns["open_loop"])
    # the Fig. 2 cell loads the shipped file and, as asked by the test env, skips the
    # ~1 min solve (tests/test_ocp_problems.py solves it)
    assert ns["fig2_skipped"] is True and ns["fig2_file_intervals"] == 120


def check_stability_walkthrough(ns, tmp_path, path):
    # what the story shows: Eq. (38) 13 n^2 and the kd = 0 window (10 - 1/16, 10) n^2,
    # on the notebook's own five-craft chain (1000 kg each, 10 m apart)
    import numpy as np

    n2 = ns["n2"]
    assert n2 == ns["n"] ** 2
    np.testing.assert_array_equal(ns["five_masses"], [1000.0] * 5)
    np.testing.assert_allclose(np.diff(np.array(ns["five_positions"])[:, 2]), -10.0,
                               rtol=0, atol=1e-12)
    assert abs(ns["critical_gain"] / n2 - 13.0) < 1e-9
    assert abs(ns["stable_gains"][0][0] / n2 - (10 - 1 / 16)) < 1e-9
    assert abs(ns["stable_gains"][0][1] / n2 - 10.0) < 1e-9
    assert ns["figures"][0] == 2 and ns["figures"][1] >= 1    # N = 3, 5 panels; formation


def check_section5_reproduction(ns, tmp_path, path):
    # bounded at 4.01 n^2, flipped towards z1 = -10 m at 3.99 n^2 (Sec. V, Fig. 5);
    # simulation vs Eq. (41)/(43) well under a metre (paper: 0.06 m, 0.15 m)
    assert ns["z1_end_401"] > 0
    assert min(abs(z + 10.0) for z in ns["z1_399"]) < 1.0
    assert len(ns["diff"]) == 2 and max(ns["diff"]) < 1.0


def check_certificate_five_craft(ns, tmp_path, path):
    # Eq. (38): the critical gain of five equal craft equally spaced is 13 n^2, and the
    # notebook's chain is the formation of problems/eq47_five_craft.toml
    import numpy as np

    import momex_opt as mx
    from momex_opt.problems import load_problem

    n, n2, kc = ns["n"], ns["n2"], ns["kc"]
    assert abs(kc - mx.paper_gain_bound(5, n)) <= 1e-12 * kc
    assert abs(kc / n2 - 13.0) < 1e-9
    ref = load_problem(path.parents[1] / "problems" / "eq47_five_craft.toml").equilibrium
    np.testing.assert_allclose(ns["five_positions"], ref.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ns["five_alpha"], ref.alpha, rtol=1e-12)
    # certified just above, refused just below; references: dense eigvals of the
    # 20-state closed loop (independent of the certificate's modal blocks), built here
    five = mx.chain_equilibrium_from_positions(ns["five_masses"],
                                               np.array(ns["five_positions"])[:, 2],
                                               ref.orbit, y=ns["five_positions"][0][1])
    alpha_good = max(np.linalg.eigvals(mx.inplane_matrices(five, 13.5 * n2, n)[0]).real)
    alpha_bad = max(np.linalg.eigvals(mx.inplane_matrices(five, 12.9 * n2, n)[0]).real)
    assert alpha_good < 0 < alpha_bad
    cert = ns["cert"]
    assert cert["success"] and cert["status"] == "optimal"
    assert 0.9 * -alpha_good < cert["decay_rate"] < -alpha_good
    assert ns["refused"] == "NotCertifiable"
    assert not ns["lmi_bad_success"]
    # the two routes (modal blocks, dense LMI with Clarabel) certify the same rate
    assert abs(ns["cert_lmi_decay_rate"] - cert["decay_rate"]) <= 1e-9 * cert["decay_rate"]
    # the saved file reloads and verifies here; the forged copy does not
    reloaded = mx.Certificate.load(tmp_path / ns["path"])
    assert reloaded.verify() is True
    assert reloaded.decay_rate == cert["decay_rate"]
    with pytest.raises(mx.CertificateError, match="not negative definite"):
        mx.Certificate.from_dict(ns["forged"]).verify()
    # a certified rate never exceeds -spectral abscissa; the trajectory stays under
    # the certified envelope (1e-9: rounding of expm and of V)
    rates, abscissas = np.array(ns["rates"]), np.array(ns["abscissas"])
    assert len(rates) == 60 and np.all(rates < -abscissas) and np.all(rates > 0)
    assert np.all(np.array(ns["v_ratio"]) <= np.array(ns["envelope"]) * (1 + 1e-9))
    assert (tmp_path / ns["figure_path"]).stat().st_size > 10_000


def check_campaign_study(ns, tmp_path, path):
    # the shortened campaign: every gain of the study's sweep flown RUNS times; a run
    # recomputed alone equals its row; the printed probabilities are the fraction of
    # runs within the tolerance with the Wilson 95 % interval (scipy's binomtest)
    from scipy.stats import binomtest
    assert ns["orbits"] == 1.0 and ns["runs"] == 3 and ns["same"] is True
    gains = ns["gains"]
    assert len(gains) == len(next(iter(ns["study_sweep"].values())))
    assert ns["rows"] == ns["runs"] * len(gains)
    within = dict((g, k) for g, k in ns["within"])
    for kp, runs, (p, lo, hi) in ns["summary"]:
        k = within[kp]
        assert runs == ns["runs"] and p == pytest.approx(k / runs, abs=1e-15)
        ci = binomtest(k, runs).proportion_ci(confidence_level=0.95, method="wilson")
        assert (lo, hi) == pytest.approx((ci.low, ci.high), abs=1e-12)


CHECKS = {name[len("check_"):]: f for name, f in dict(globals()).items()
          if name.startswith("check_")}
