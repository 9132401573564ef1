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
    if path.stem == "mpc_closed_loop":
        monkeypatch.setenv("MOMEX_MPC_NOTEBOOK_ORBITS", "1")   # 10 orbits take ~70 s
    if path.stem == "reconfiguration":
        monkeypatch.setenv("MOMEX_OCP_NOTEBOOK_INTERVALS", "40")   # 200 take ~1 min here
    ns = runpy.run_path(str(path), run_name="__main__")
    if path.stem == "mpc_closed_loop":
        # one orbit of each law, J2: MPC (quadratic) holds each formation with less
        # delta-v than the paper's PD at the same thrust bound, and never fell back
        t = ns["table"]
        for case, pd in (("eq45", "PD 4.01 n^2"), ("eq47", "PD 13.01 n^2")):
            assert t[case, "MPC quadratic"]["dv_per_orbit_m_s"] < t[case, pd]["dv_per_orbit_m_s"]
            assert t[case, "MPC quadratic"]["fallbacks"] == 0
    if path.stem == "reconfiguration":
        # unperturbed: the exchange force alone (no propellant); with the 1 m offset the
        # optimum ends at rest on the target and spends less than Eq. (39) + PD, which
        # ends off the target after one orbit; tracking brings the J2 replay closer
        s0, s1 = ns["sol0"], ns["sol1"]
        assert s0.success and s1.success and ns["sol5"].success
        assert s0.objective < 1e-6 and ns["sol5"].objective < 1e-6
        for k, r in ns["paper"].items():
            assert r["propellant_kg_m_s"] > s1.objective
            assert r["terminal_error_m"] > 100 * s1.violations["terminal_position_m"]
        assert (ns["tracked"].terminal_position_error_m.max()
                < ns["open_loop"].terminal_position_error_m.max())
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
    if path.stem == "certificate_five_craft":
        # Eq. (38): the critical gain of five equal craft equally spaced is 13 n^2, and the
        # notebook's chain is the formation of problems/eq47_five_craft.toml
        import numpy as np

        import momex_opt as mx
        from momex_opt.problems import load_problem
        n, n2, five = ns["n"], ns["n2"], ns["five"]
        assert abs(ns["kc"] - mx.paper_gain_bound(5, n)) <= 1e-12 * ns["kc"]
        assert abs(ns["kc"] / n2 - 13.0) < 1e-9
        ref = load_problem(path.parents[1] / "problems" / "eq47_five_craft.toml").equilibrium
        np.testing.assert_allclose(five.positions, ref.positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(five.alpha, ref.alpha, rtol=1e-12)
        # certified just above, refused just below; references: dense eigvals of the
        # 20-state closed loop (independent of the certificate's modal blocks)
        alpha_good = max(np.linalg.eigvals(mx.inplane_matrices(five, 13.5 * n2, n)[0]).real)
        alpha_bad = max(np.linalg.eigvals(mx.inplane_matrices(five, 12.9 * n2, n)[0]).real)
        assert alpha_good < 0 < alpha_bad
        cert = ns["cert"]
        assert cert.success and cert.status == "optimal"
        assert 0.9 * -alpha_good < cert.decay_rate < -alpha_good
        assert isinstance(ns["refused"], mx.NotCertifiable)
        assert not ns["lmi_bad"].success
        # the two routes (modal blocks, dense LMI with Clarabel) certify the same rate
        assert abs(ns["cert_lmi"].decay_rate - cert.decay_rate) <= 1e-9 * cert.decay_rate
        # the saved file reloads and verifies; the forged copy does not
        reloaded = mx.Certificate.load(tmp_path / ns["path"])
        assert reloaded.verify() is True
        assert reloaded.decay_rate == cert.decay_rate
        with pytest.raises(mx.CertificateError, match="not negative definite"):
            ns["forged"].verify()
        # a certified rate never exceeds -spectral abscissa; the trajectory stays under
        # the certified envelope (1e-9: rounding of expm and of V)
        assert np.all(ns["rates"] < -ns["abscissas"]) and np.all(ns["rates"] > 0)
        assert np.all(ns["v_ratio"] <= ns["envelope"] * (1 + 1e-9))
        assert (tmp_path / ns["figure_path"]).stat().st_size > 10_000
