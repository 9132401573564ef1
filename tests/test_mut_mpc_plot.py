"""MPCComparison.plot with two cases: one column per case (mutation survivors of issue 13,
momex_opt.mpc.comparison; tests/test_mut_mpc_comparison.py plots one case)."""

import matplotlib
import numpy as np

from momex_opt.mpc.comparison import compare_mpc_pd
from momex_opt.section5 import eq45_case, eq47_case


def test_two_cases_two_columns():
    c = compare_mpc_pd({"eq45": (*eq45_case(), (4.01,)), "eq47": (*eq47_case(), ())},
                       orbits=0.02, horizon=2, j2=False)
    fig = c.plot()
    axes = fig.get_axes()
    assert len(axes) == 4
    assert tuple(fig.get_size_inches()) == (11.0, 7.0)            # 5.5 in per case
    # row-major 2 x 2: (dv eq45, dv eq47, peak eq45, peak eq47)
    assert axes[0].get_title().startswith("eq45: ") and axes[1].get_title().startswith("eq47: ")
    assert axes[2].get_title() == "" and axes[3].get_title() == ""
    for ax, case, key, scale in ((axes[1], "eq47", "delta_v_per_orbit_m_s", 1e3),
                                 (axes[3], "eq47", "peak_inplane_m", 1.0)):
        vals = [r[key] * scale for r in c.rows if r["case"] == case]
        np.testing.assert_allclose([b.get_height() for b in ax.patches], vals, rtol=1e-12)
    matplotlib.pyplot.close(fig)


def test_title_says_j2_and_the_bound():
    from momex_opt.mpc.comparison import MPCComparison
    rows = [{"case": "c", "law": "PD 4 n^2", "kind": "pd", "delta_v_per_orbit_m_s": 2e-3,
             "peak_inplane_m": 0.5},
            {"case": "c", "law": "MPC L1", "kind": "mpc", "delta_v_per_orbit_m_s": 1e-3,
             "peak_inplane_m": 0.25}]
    for j2, word in ((True, "J2"), (False, "no J2")):
        c = MPCComparison(rows=rows, results={}, settings={"orbits": 2.5, "j2": j2,
                                                           "thrust_max_m_s2": 3e-5})
        fig = c.plot()
        ax = fig.get_axes()
        assert ax[0].get_title() == f"c: 2.5 orbit(s), {word}, |u| <= 3e-05 m/s$^2$"
        assert [t.get_text() for t in ax[0].get_xticklabels()] == ["PD 4 $n^2$", "MPC L1"]
        assert [t.get_text() for t in ax[0].texts] == ["2", "1"]          # mm/s
        assert ax[1].get_ylim() == (0.0, 1.15 * 0.5)
        assert fig._suptitle is None
        matplotlib.pyplot.close(fig)
