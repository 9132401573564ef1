"""Last mutation survivors of momex_opt.mpc.comparison.plot (issue 13), killed by hand
(MUTANT_UNDER_TEST) after the final scored run: the quick-run note's font size and a
figure drawn without warnings."""

import warnings

import matplotlib

from momex_opt.mpc.comparison import MPCComparison

ROWS = [{"case": "c", "law": "PD 4 n^2", "kind": "pd", "delta_v_per_orbit_m_s": 2e-3,
         "peak_inplane_m": 0.5},
        {"case": "c", "law": "MPC L1", "kind": "mpc", "delta_v_per_orbit_m_s": 1e-3,
         "peak_inplane_m": 0.25}]


def test_quick_note_is_small_print_and_the_figure_draws_without_warnings():
    c = MPCComparison(rows=ROWS, results={}, settings={
        "orbits": 1.0, "j2": True, "thrust_max_m_s2": 3e-5, "quick": True,
        "skipped": "the 10-orbit runs"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")               # e.g. grid(False, alpha=...) warns
        fig = c.plot()
    assert fig._suptitle.get_text() == "quick run: the 10-orbit runs"
    assert fig._suptitle.get_fontsize() == 8
    matplotlib.pyplot.close(fig)
